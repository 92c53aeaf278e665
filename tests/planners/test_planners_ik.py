"""Collision-free IK (Eq. 1-6) on the human and the UR5e: pure numpy, no simulator."""

from __future__ import annotations

import numpy as np
import pytest

from humans.body import Human
from planners.chain import as_indices
from planners.ik import (
    Anchor,
    CollisionFreeIK,
    PositionTarget,
    orientation_goal,
    stretch_goals,
)
from robots.models import get_robot

L_ARM = [
    "l_clavicle_elevation",
    "l_clavicle_protraction",
    "l_shoulder_flexion",
    "l_shoulder_abduction",
    "l_shoulder_rotation",
    "l_elbow",
    "l_forearm_twist",
    "l_wrist_flexion",
    "l_wrist_deviation",
]
R_ARM = [n.replace("l_", "r_", 1) for n in L_ARM]
L_LEG = [
    "l_hip_flexion",
    "l_hip_abduction",
    "l_hip_rotation",
    "l_knee",
    "l_ankle_flexion",
    "l_ankle_inversion",
]


@pytest.fixture(scope="module")
def human():
    return Human()


@pytest.fixture(scope="module")
def ik(human):
    return CollisionFreeIK(human.tree, human.collision_pairs)


def world(tree, q, link, point):
    T = tree.fk(q)
    return T[link, :3, :3] @ point + T[link, :3, 3]


def check_valid(tree, q, pairs, q_start, active):
    assert np.all(q >= tree.lower - 1e-9) and np.all(q <= tree.upper + 1e-9)
    assert tree.penetration(q, pairs) <= 0.0
    frozen = np.setdiff1d(np.arange(tree.n), as_indices(tree, active))
    np.testing.assert_array_equal(q[frozen], q_start[frozen])


@pytest.mark.parametrize(
    "effector, active, offset",
    [
        ("l_hand", L_ARM, (0.25, 0.05, 0.3)),
        ("l_hand", L_ARM, (0.3, -0.15, 0.15)),
        ("r_hand", R_ARM, (0.2, 0.1, 0.25)),
        ("r_hand", R_ARM, (-0.1, -0.15, 0.1)),
        ("l_foot", L_LEG, (0.2, 0.0, 0.15)),
    ],
)
def test_human_reaches_reachable_targets(human, ik, effector, active, offset):
    tree = human.tree
    q0 = human.standing()
    ee = human.end_effector(effector)
    goal = world(tree, q0, ee.link, ee.center) + np.array(offset)
    res = ik.solve(q0, active, [PositionTarget(ee.link, ee.center, goal)])
    assert res.success, res.message
    assert np.linalg.norm(world(tree, res.q, ee.link, ee.center) - goal) < 1e-3
    assert res.position_error < 1e-3
    check_valid(tree, res.q, human.collision_pairs, q0, active)


def test_hand_target_inside_torso_stays_outside(human, ik):
    """A target inside the body is infeasible: the hand stops at the surface."""
    tree = human.tree
    q0 = human.standing()
    ee = human.end_effector("r_hand")
    goal = np.array([0.05, 0.0, 1.1])  # inside the torso
    res = ik.solve(q0, R_ARM, [PositionTarget(ee.link, ee.center, goal)])
    assert not res.success
    check_valid(tree, res.q, human.collision_pairs, q0, R_ARM)


def test_infeasible_target_returns_best_feasible(human, ik):
    tree = human.tree
    q0 = human.standing()
    ee = human.end_effector("l_hand")
    start = world(tree, q0, ee.link, ee.center)
    goal = start + np.array([2.0, 0.0, 0.0])
    res = ik.solve(q0, L_ARM, [PositionTarget(ee.link, ee.center, goal)])
    assert not res.success
    assert "best feasible" in res.message
    reached = world(tree, res.q, ee.link, ee.center)
    assert res.position_error == pytest.approx(np.linalg.norm(reached - goal), abs=1e-9)
    # The arm reaches out as far as it can: far closer than the start, about one arm away.
    assert np.linalg.norm(reached - goal) < np.linalg.norm(start - goal) - 0.4
    check_valid(tree, res.q, human.collision_pairs, q0, L_ARM)


def test_soft_target_gets_close(human, ik):
    tree = human.tree
    q0 = human.standing()
    ee = human.end_effector("l_hand")
    goal = world(tree, q0, ee.link, ee.center) + np.array([0.2, 0.0, 0.2])
    res = ik.solve(q0, L_ARM, [PositionTarget(ee.link, ee.center, goal, weight=1e4)])
    assert res.success
    assert res.position_error < 5e-3


def test_anchor_holds(human, ik):
    """Eq. 5: with the spine active, the anchor (left shoulder) stays put."""
    tree = human.tree
    q0 = human.standing()
    active = ["spine_flexion", "spine_lateral", "spine_twist"] + R_ARM
    ee = human.end_effector("r_hand")
    anchor_link = tree.body_link("l_upperarm")
    anchor_point = np.zeros(3)  # the shoulder joint
    goal = world(tree, q0, ee.link, ee.center) + np.array([0.3, -0.1, 0.3])
    target = [PositionTarget(ee.link, ee.center, goal)]
    free = ik.solve(q0, active, target)
    held = ik.solve(q0, active, target, anchors=[Anchor(anchor_link, anchor_point)])
    a0 = world(tree, q0, anchor_link, anchor_point)
    assert held.success, held.message
    assert np.linalg.norm(world(tree, held.q, anchor_link, anchor_point) - a0) < 1e-3
    check_valid(tree, held.q, human.collision_pairs, q0, active)
    # Without the anchor a heavier-weighted arm makes the spine help, moving the shoulder.
    w = np.ones(tree.n)
    w[tree.indices(R_ARM)] = 20.0
    lean = CollisionFreeIK(tree, human.collision_pairs, weights=w).solve(q0, active, target)
    assert np.linalg.norm(world(tree, lean.q, anchor_link, anchor_point) - a0) > 5e-3
    assert free.success


def test_orientation_term_turns_hand_toward_direction(human, ik):
    """Eq. 3: 1 - d.r(q) falls when the term is added (no position target)."""
    tree = human.tree
    q0 = human.pose({"l_elbow": 1.2, "l_shoulder_abduction": 0.3}, human.standing())
    ee = human.end_effector("l_hand")
    d = np.array([0.0, 1.0, 0.0])

    def alignment(q):
        T = tree.fk(q)
        r = T[ee.link, :3, :3] @ (ee.tip - ee.center)
        return float(d @ r / np.linalg.norm(r))

    goal = orientation_goal(ee.link, ee.center, ee.tip, d, weight=5.0)
    res = ik.solve(q0, L_ARM, directions=[goal])
    assert res.success, res.message
    assert alignment(res.q) > alignment(q0) + 0.2
    assert alignment(res.q) > 0.95
    check_valid(tree, res.q, human.collision_pairs, q0, L_ARM)


def test_stretch_term_straightens_limb_toward_direction(human, ik):
    """Eq. 6: the upper arm and forearm axes both turn toward d_stretch."""
    tree = human.tree
    q0 = human.pose({"l_elbow": 1.5}, human.standing())
    d = np.array([0.0, 1.0, 0.0])  # out to the left
    segments = [human.segment_axis(b) for b in ("l_upperarm", "l_forearm")]

    def dots(q):
        T = tree.fk(q)
        out = []
        for link, a, b in segments:
            r = T[link, :3, :3] @ (b - a)
            out.append(float(d @ r / np.linalg.norm(r)))
        return np.array(out)

    res = ik.solve(q0, L_ARM, directions=stretch_goals(segments, d, weight=5.0))
    assert res.success, res.message
    assert np.all(dots(res.q) > dots(q0) + 0.3)
    assert np.all(dots(res.q) > 0.85)


def test_speed_limits_bound_the_step(human, ik):
    """Eq. 4: |q - q^n| / dt <= qdot_max for every joint."""
    tree = human.tree
    q0 = human.standing()
    ee = human.end_effector("l_hand")
    goal = world(tree, q0, ee.link, ee.center) + np.array([0.3, 0.0, 0.3])
    dt = 0.02
    res = ik.solve(q0, L_ARM, [PositionTarget(ee.link, ee.center, goal)], dt=dt)
    assert not res.success  # too far for one step
    assert np.all(np.abs(res.q - q0) <= dt * tree.max_velocity + 1e-9)
    # Stepping repeatedly gets there.
    q = q0
    for _ in range(200):
        res = ik.solve(q, L_ARM, [PositionTarget(ee.link, ee.center, goal)], q_ref=q0, dt=dt)
        assert np.all(np.abs(res.q - q) <= dt * tree.max_velocity + 1e-9)
        q = res.q
        if res.success:
            break
    assert res.success
    check_valid(tree, q, human.collision_pairs, q0, L_ARM)


def test_targets_accept_tuples(human, ik):
    tree = human.tree
    q0 = human.standing()
    ee = human.end_effector("l_hand")
    goal = world(tree, q0, ee.link, ee.center) + np.array([0.1, 0.0, 0.1])
    res = ik.solve(q0, tree.indices(L_ARM), [(ee.link, ee.center, goal)])
    assert res.success


@pytest.fixture(scope="module")
def ur5e():
    return get_robot("ur5e")


def test_ur5e_home_is_free(ur5e):
    assert ur5e.tree.penetration(ur5e.home, ur5e.tree.collision_pairs()) <= 0.0


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_ur5e_reaches_tool_targets(ur5e, seed):
    tree = ur5e.tree
    pairs = tree.collision_pairs()
    base = np.eye(4)
    base[:3, 3] = (0.5, -0.3, 0.7)
    rng = np.random.default_rng(seed)
    # A reachable, collision-free target: the tool position at a nearby random pose.
    for _ in range(100):
        q_goal = ur5e.home + rng.uniform(-0.6, 0.6, tree.n)
        if tree.penetration(q_goal, pairs) < -0.01:
            break
    goal = ur5e.tool_pose(q_goal, base)[:3, 3]
    ik = CollisionFreeIK(tree, pairs, base=base)
    point = ur5e.tool_offset[:3, 3]
    res = ik.solve(ur5e.home, range(tree.n), [PositionTarget(ur5e.tool_link, point, goal)])
    assert res.success, res.message
    assert np.linalg.norm(ur5e.tool_pose(res.q, base)[:3, 3] - goal) < 1e-3
    check_valid(tree, res.q, pairs, ur5e.home, list(range(tree.n)))


def test_ur5e_avoids_obstacle_spheres(ur5e):
    """World-fixed spheres (e.g. the person) are kept clear of as well."""
    from planners.ik import SphereObstacles

    tree = ur5e.tree
    pairs = tree.collision_pairs()
    ik = CollisionFreeIK(tree, pairs)
    point = ur5e.tool_offset[:3, 3]
    start = ur5e.tool_pose(ur5e.home)[:3, 3]
    goal = start + np.array([0.0, 0.0, -0.2])
    obst = SphereObstacles(np.array([start + np.array([0.0, 0.0, -0.1])]), np.array([0.05]))
    res = ik.solve(
        ur5e.home, range(6), [PositionTarget(ur5e.tool_link, point, goal)], obstacles=obst
    )
    c = tree.sphere_centers(tree.fk(res.q))
    gap = np.linalg.norm(c - obst.centers[0], axis=1) - tree.sphere_radius - 0.05
    assert gap.min() >= -1e-4


def test_nearest_turn_keeps_the_pose_without_spinning_a_joint_round():
    from planners.ik import nearest_turn
    from robots import get_robot

    ur = get_robot("ur5e")
    tree = ur.tree
    current = ur.home.copy()
    current[0] = np.radians(29)
    q = current.copy()
    q[0] = np.radians(-321)  # the same base angle, a turn away
    q[1] = current[1] + 0.3
    out = nearest_turn(tree, q, current)
    assert out[0] == pytest.approx(np.radians(39))
    assert out[1] == q[1]  # an ordinary difference is left alone
    np.testing.assert_allclose(tree.fk(out)[-1], tree.fk(q)[-1], atol=1e-9)  # same pose
    # Near a limit the nearest equivalent angle may be out of range: the next one is taken.
    q[0] = np.radians(-300)
    current[0] = np.radians(359)
    out = nearest_turn(tree, q, current)
    lo, hi = tree.links[0].lower, tree.links[0].upper
    assert lo <= out[0] <= hi and out[0] == pytest.approx(np.radians(60))
    # A human's joints span less than a turn: untouched.
    from humans import Human

    h = Human()
    qh = h.standing()
    assert np.array_equal(nearest_turn(h.tree, qh + 0.1, qh), qh + 0.1)
