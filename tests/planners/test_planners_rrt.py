"""RRT-Connect with shortcutting and smoothing: determinism, collision-freeness, timing."""

from __future__ import annotations

import numpy as np
import pytest

from humans.body import Human
from planners.ik import CollisionFreeIK, PositionTarget
from planners.rrt import (
    PlanningError,
    densify,
    path_length,
    plan_path,
    sphere_collision_free,
)

R_ARM = [
    "r_shoulder_flexion",
    "r_shoulder_abduction",
    "r_shoulder_rotation",
    "r_elbow",
    "r_forearm_twist",
    "r_wrist_flexion",
    "r_wrist_deviation",
]


def wall_free(Q, margin=0.0):
    """A 2D point in [0, 1]^2 with a wall x in [0.45, 0.55], y < 0.8, grown by ``margin``."""
    Q = np.atleast_2d(Q)
    return ~((np.abs(Q[:, 0] - 0.5) < 0.05 + margin) & (Q[:, 1] < 0.8 + margin))


def wall_world(Q):
    """What the planner checks (at its 0.02 resolution): the wall with a 5 mm margin."""
    return wall_free(Q, 0.005)


def test_point_robot_goes_around_wall():
    start, goal = np.array([0.1, 0.1]), np.array([0.9, 0.1])
    path = plan_path(wall_world, start, goal, np.zeros(2), np.ones(2), seed=3, max_speed=1.0)
    assert path.method == "rrt"
    np.testing.assert_allclose(path.positions[0], start)
    np.testing.assert_allclose(path.positions[-1], goal)
    assert wall_free(densify(path.positions, 1e-4)).all()
    assert path.positions[:, 1].max() > 0.8  # over the top of the wall
    # Shortcutting leaves it near the shortest route (about 0.7 + 0.7 + 0.1).
    assert path_length(path.positions) < 2.0


def test_point_robot_straight_line_when_free():
    path = plan_path(wall_world, [0.1, 0.9], [0.9, 0.9], np.zeros(2), np.ones(2), seed=0)
    assert path.method == "straight"
    assert path.iterations == 0
    assert len(path.waypoints) == 2


def test_same_seed_same_path_different_seed_differs():
    args = (wall_world, [0.1, 0.1], [0.9, 0.1], np.zeros(2), np.ones(2))
    a = plan_path(*args, seed=7)
    b = plan_path(*args, seed=7)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.times, b.times)
    others = [plan_path(*args, seed=s).positions for s in (8, 9, 10)]
    assert any(o.shape != a.positions.shape or not np.array_equal(o, a.positions) for o in others)


def test_speed_limits_and_ramps():
    vmax = np.array([0.5, 2.0])
    path = plan_path(
        wall_world, [0.1, 0.1], [0.9, 0.1], np.zeros(2), np.ones(2), seed=1, max_speed=vmax
    )
    speed = np.abs(np.diff(path.positions, axis=0)) / np.diff(path.times)[:, None]
    assert np.all(speed <= vmax * (1 + 1e-9))
    assert np.all(np.diff(path.times) > 0) and path.times[0] == 0.0
    ramped = plan_path(
        wall_world,
        [0.1, 0.1],
        [0.9, 0.1],
        np.zeros(2),
        np.ones(2),
        seed=1,
        max_speed=vmax,
        max_accel=2.0,
    )
    assert ramped.duration_s > path.duration_s
    v = np.abs(np.diff(ramped.positions, axis=0)) / np.diff(ramped.times)[:, None]
    assert v[0].max() < 0.5 * v.max(axis=0).max()  # starts slowly
    t, q = ramped.resample(0.01)
    assert t[-1] == pytest.approx(ramped.duration_s)
    np.testing.assert_allclose(q[-1], ramped.positions[-1])


def test_start_in_collision_raises():
    with pytest.raises(PlanningError, match="start"):
        plan_path(wall_world, [0.5, 0.1], [0.9, 0.1], np.zeros(2), np.ones(2))


@pytest.fixture(scope="module")
def arm_case():
    """The right hand moving from out at the side to in front of the left chest."""
    h = Human()
    tree = h.tree
    q = h.standing()
    idx = tree.indices(R_ARM)
    ee = h.end_effector("r_hand")
    ik = CollisionFreeIK(tree, h.collision_pairs, clearance=0.005)
    a = ik.solve(q, idx, [PositionTarget(ee.link, ee.center, np.array([0.0, -0.5, 1.1]))])
    b = ik.solve(q, idx, [PositionTarget(ee.link, ee.center, np.array([0.25, 0.1, 1.15]))])
    assert a.max_penetration < -0.004 and b.max_penetration < -0.004
    planner_check = sphere_collision_free(tree, h.collision_pairs, q, idx, clearance=0.003)
    exact_check = sphere_collision_free(tree, h.collision_pairs, q, idx)
    return h, idx, a.q[idx], b.q[idx], planner_check, exact_check


def test_hand_across_torso_goes_around(arm_case):
    h, idx, a, b, planner_check, exact_check = arm_case
    tree = h.tree
    straight = np.linspace(a, b, 400)
    assert not exact_check(straight).all()  # the direct interpolation hits the body
    path = plan_path(
        planner_check,
        a,
        b,
        tree.lower[idx],
        tree.upper[idx],
        seed=1,
        max_speed=tree.max_velocity[idx],
    )
    assert path.method == "rrt"
    dense = densify(path.positions, 0.002)
    assert exact_check(dense).all()
    full = np.tile(h.standing(), (len(dense[::10]), 1))
    full[:, idx] = dense[::10]
    assert max(tree.penetration(qf, h.collision_pairs) for qf in full) <= 0.0
    assert np.all(path.positions >= tree.lower[idx] - 1e-9)
    assert np.all(path.positions <= tree.upper[idx] + 1e-9)
    # Smoothing keeps the length of the shortcut path (it may only round corners).
    assert path_length(path.positions) <= 1.02 * path_length(densify(path.waypoints, 0.02))
    speed = np.abs(np.diff(path.positions, axis=0)) / np.diff(path.times)[:, None]
    assert np.all(speed <= tree.max_velocity[idx] * (1 + 1e-9))


def test_arm_path_is_deterministic(arm_case):
    h, idx, a, b, planner_check, _ = arm_case
    tree = h.tree
    kw = dict(seed=5, max_speed=tree.max_velocity[idx])
    p1 = plan_path(planner_check, a, b, tree.lower[idx], tree.upper[idx], **kw)
    p2 = plan_path(planner_check, a, b, tree.lower[idx], tree.upper[idx], **kw)
    np.testing.assert_array_equal(p1.positions, p2.positions)
    np.testing.assert_array_equal(p1.times, p2.times)


def test_smoothed_path_has_no_jitter(arm_case):
    """Second differences of the smoothed path are small next to its step size."""
    h, idx, a, b, planner_check, _ = arm_case
    tree = h.tree
    path = plan_path(
        planner_check,
        a,
        b,
        tree.lower[idx],
        tree.upper[idx],
        seed=2,
        max_speed=tree.max_velocity[idx],
    )
    P = path.positions
    step = np.linalg.norm(np.diff(P, axis=0), axis=1)
    turn = np.linalg.norm(np.diff(P, 2, axis=0), axis=1)
    assert np.median(turn) < 0.2 * np.median(step)
