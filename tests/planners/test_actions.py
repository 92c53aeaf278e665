"""Primitive actions without a simulator: Track's collision-free blend, Align's goal
direction, Drag's path nodes, Stretch's keyframes and the action registry."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from assistdress.scenario import ACTION_TYPES, ActionSpec
from humans import Human, Keyframe, ReferenceMotion
from planners.action import action_class
from planners.align import goal_direction
from planners.context import Actor, DressingContext, Effector
from planners.drag import path_nodes
from planners.limbs import limb_joints, spine_joints
from planners.track import Track


def _actor(human: Human, q: np.ndarray, motion=None) -> Actor:
    effectors = {}
    for name in ("l_hand", "r_hand"):
        e = human.end_effector(name)
        effectors[name] = Effector(name, e.link, e.center, e.tip, e.parent_joint_link)
    return Actor(
        "human",
        human.tree,
        None,
        np.eye(4),
        q.copy(),
        motion,
        0.0,
        effectors,
        human.collision_pairs,
        human,
    )


def _ctx(actor: Actor) -> DressingContext:
    return DressingContext(None, None, {"human": actor}, 1.0 / 60.0, np.random.default_rng(0))


def _spec(kind: str, **params) -> ActionSpec:
    return ActionSpec(kind, tuple(params.items()), 0)


@pytest.fixture(scope="module")
def human():
    return Human()


def test_every_action_type_is_implemented():
    for kind in ACTION_TYPES:
        assert action_class(kind).__name__.lower() == kind


def _play(action, ctx, actor) -> list[np.ndarray]:
    """Step a started action to its end, the actor following its commands exactly."""
    poses, done = [], False
    while not done:
        done = action.update(ctx)
        actor.q = actor.target
        poses.append(actor.q.copy())
        ctx.time += ctx.control_dt
    return poses


def test_track_blends_a_drifted_pose_back_onto_the_reference_without_collisions(human):
    q0 = human.standing()
    motion = ReferenceMotion(human.tree, q0, [Keyframe(0.0, {}), Keyframe(1.0, {"l_elbow": 1.2})])
    drifted = human.pose({"l_shoulder_flexion": 0.8, "l_elbow": 0.4}, q0)
    actor = _actor(human, drifted, motion)
    ctx = _ctx(actor)
    track = Track(_spec("track", duration_s=1.0, actors=None))
    track.start(ctx)
    poses = _play(track, ctx, actor)
    np.testing.assert_allclose(poses[-1], motion.at(1.0), atol=1e-9)
    assert actor.clock == pytest.approx(1.0)
    steps = np.abs(np.diff(np.array(poses), axis=0)).max(axis=0)
    assert np.all(steps <= human.tree.max_velocity * ctx.control_dt + 1e-9)  # speed limits
    assert max(human.tree.penetration(q, human.collision_pairs) for q in poses) <= 1e-3
    assert track.record.status == "done"


def test_a_track_that_starts_with_a_hand_pressed_into_the_body_first_moves_clear(human):
    # An Align can leave the hand pressed into the person (here the right arm 6 mm into the
    # hip): the Track after it moves out of the overlap first instead of being refused.
    q0 = human.standing()
    motion = ReferenceMotion(human.tree, q0, [Keyframe(0.0, {}), Keyframe(1.0, {"r_elbow": 1.2})])
    pressed = human.pose({"r_shoulder_abduction": 0.17}, q0)
    start_overlap = human.tree.penetration(pressed, human.collision_pairs)
    assert start_overlap > 0.005
    actor = _actor(human, pressed, motion)
    ctx = _ctx(actor)
    track = Track(_spec("track", duration_s=1.0, actors=None))
    track.start(ctx)
    assert track.record.details["transitions"]["human"]["rrt"]
    poses = _play(track, ctx, actor)
    np.testing.assert_allclose(poses[-1], motion.at(1.0), atol=1e-9)
    overlaps = [human.tree.penetration(q, human.collision_pairs) for q in poses]
    assert max(overlaps) <= start_overlap + 1e-9  # never further in
    assert max(overlaps[len(overlaps) // 2 :]) <= 1e-3  # and clear once out
    assert track.record.status == "done"


def _images(directions: np.ndarray, values: np.ndarray):
    """A stand-in for CubeMapImages with the two arrays goal_direction reads."""
    best = int(np.argmin(values))
    return SimpleNamespace(
        values=values,
        directions=directions,
        feedback=lambda: SimpleNamespace(direction=directions[best]),
    )


def test_goal_direction_points_through_a_ring_of_equal_distances():
    # The rim of an opening seen from in front: all rim pixels at distance ~0 around +x.
    t = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    rim = np.stack([np.full_like(t, 1.0), 0.4 * np.cos(t), 0.4 * np.sin(t)], axis=1)
    rim /= np.linalg.norm(rim, axis=1, keepdims=True)
    far = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
    dirs = np.concatenate([rim, far])
    vals = np.concatenate([np.full(16, 0.001), [0.5, np.inf]])
    d, dist = goal_direction(_images(dirs, vals), tie_m=0.02)
    assert d @ np.array([1.0, 0.0, 0.0]) > 0.999  # through the middle, not at the rim
    assert dist == pytest.approx(0.001)


def test_goal_direction_reduces_to_the_best_pixel_when_one_spot_wins():
    dirs = np.eye(3)
    d, dist = goal_direction(_images(dirs, np.array([0.3, 0.05, 0.4])), tie_m=0.02)
    np.testing.assert_allclose(d, [0.0, 1.0, 0.0])
    assert dist == pytest.approx(0.05)
    assert goal_direction(_images(dirs, np.full(3, np.inf)), tie_m=0.02)[0] is None


def test_drag_path_nodes_lie_just_off_the_limb_surface(human):
    q = human.pose({"l_shoulder_abduction": 1.2, "l_elbow": 0.3}, human.standing())
    actor = _actor(human, q)
    offset = 0.05
    nodes = path_nodes(actor, ["l_hand", "l_forearm", "l_upperarm"], offset)
    T = human.tree.fk(q)
    joints = ["l_wrist_flexion", "l_elbow", "l_shoulder_flexion"]
    bodies = ["l_hand", "l_forearm", "l_upperarm"]
    for node, joint, body in zip(nodes, joints, bodies, strict=True):
        radius = human.tree.links[human.tree.body_link(body)].capsules[0].radius
        gap = np.linalg.norm(node - T[human.tree.index(joint), :3, 3])
        assert gap == pytest.approx(radius + offset, abs=1e-9)
        assert node[2] >= T[human.tree.index(joint), 2, 3]  # over the top, not underneath


def _drag(actor: str, effector: str, along: tuple[str, ...], offset_m: float):
    from planners.drag import Drag

    return Drag(
        _spec(
            "drag", actor=actor, effector=effector, along=along, offset_m=offset_m, duration_s=1.0
        )
    )


def test_a_failed_drag_plan_leaves_the_actor_where_it_was(human):
    q = human.standing()
    actor = _actor(human, q)
    ctx = _ctx(actor)
    # The right hand reaches its own hip, then cannot reach down to the left ankle.
    drag = _drag("human", "r_hand", ("r_thigh", "l_foot"), 0.05)
    with pytest.raises(RuntimeError, match="keyframe"):
        drag.start(ctx)
    np.testing.assert_array_equal(actor.q, q)


def test_a_keyframe_solve_that_ends_off_target_is_tried_again_from_nearby_starts(
    human, monkeypatch
):
    from planners import ik as ik_module
    from planners.ik import PositionTarget
    from planners.traversal import solve_keyframe

    q = human.standing()
    actor = _actor(human, q)
    eff = actor.effector("r_hand")
    goal = PositionTarget(eff.link, eff.center, actor.effector_position("r_hand") + [0.15, 0, 0.1])
    real = ik_module.CollisionFreeIK.solve
    starts = []

    def stuck_at_the_actors_pose(self, q_current, *args, **kwargs):
        # SLSQP ending far off from one start (as it did for a Drag keyframe), fine elsewhere.
        res = real(self, q_current, *args, **kwargs)
        starts.append(np.array(q_current))
        if np.array_equal(q_current, q):
            return dataclasses.replace(res, success=False, position_error=0.9)
        return res

    monkeypatch.setattr(ik_module.CollisionFreeIK, "solve", stuck_at_the_actors_pose)
    arm = limb_joints(human.tree, "r_hand")
    key = solve_keyframe(actor, arm, [goal])
    assert np.linalg.norm(actor.effector_position("r_hand", key) - goal.target) < 0.03
    assert len(starts) >= 2 and not np.array_equal(starts[-1], q)  # a nudged start
    assert np.max(np.abs(starts[-1] - q)) <= 0.15 + 1e-12  # near the pose, arm joints only
    moved = set(np.flatnonzero(starts[-1] != q).tolist())
    assert moved and moved <= {human.tree.index(j) for j in arm}
    np.testing.assert_array_equal(solve_keyframe(actor, arm, [goal]), key)  # reproducible
    np.testing.assert_array_equal(actor.q, q)
    # A target out of reach still fails, after the restarts.
    far = PositionTarget(eff.link, eff.center, np.array([2.0, 0.0, 1.0]))
    with pytest.raises(RuntimeError, match="no keyframe pose"):
        solve_keyframe(actor, arm, [far])


def test_a_drag_from_nearest_skips_the_nodes_behind_the_hand():
    from planners.drag import remaining_nodes

    nodes = [np.array([0.0, 0, 0]), np.array([0.3, 0, 0]), np.array([0.6, 0, 0])]
    # Part-way along the second leg: only the last node is ahead.
    ahead = remaining_nodes(nodes, np.array([0.4, 0.05, 0.0]))
    assert len(ahead) == 1 and np.allclose(ahead[0], nodes[2])
    # Before the first node: the whole path is ahead but the first (reached) node.
    ahead = remaining_nodes(nodes, np.array([-0.01, 0.0, 0.0]))
    assert [a[0] for a in ahead] == [0.3, 0.6]
    # Far from the first node, on the first leg: the path continues from its second node.
    ahead = remaining_nodes(nodes, np.array([0.1, 0.0, 0.0]))
    assert [a[0] for a in ahead] == [0.3, 0.6]
    # At the end: the last node is kept so the drag still has a goal.
    assert len(remaining_nodes(nodes, nodes[2])) == 1


def test_robot_paths_become_smooth_rest_to_rest_motions_within_the_limits():
    from planners.limbs import JointPath, smooth_rest_to_rest

    # A fast two-joint polyline with a sharp corner; the point is at (q0, q1, 0) (metres).
    path = JointPath(np.array([0.0, 0.1, 0.2]), np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.5]]))
    vmax, amax, jmax = np.full(2, 2.0), np.full(2, 10.0), np.full(2, 100.0)
    smooth, peaks = smooth_rest_to_rest(
        path, vmax, amax, jmax, point_at=lambda q: np.array([q[0], q[1], 0.0]), max_point_speed=0.2
    )
    np.testing.assert_allclose(smooth.poses[0], [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(smooth.poses[-1], [0.5, 0.5], atol=1e-12)
    dt = smooth.times[1] - smooth.times[0]
    v = np.diff(smooth.poses, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    j = np.diff(a, axis=0) / dt
    assert np.abs(v).max() <= 0.8 * 2.0 + 1e-9 and np.abs(a).max() <= 0.8 * 10.0 + 1e-9
    assert np.abs(j).max() <= 0.8 * 100.0 + 1e-6
    assert np.linalg.norm(v, axis=1).max() <= 0.2 + 1e-9  # the point's speed cap
    assert np.abs(v[0]).max() < 0.05 and np.abs(v[-1]).max() < 0.05  # starts and ends at rest
    assert peaks["point_speed_mps"] <= 0.2 + 1e-9 and smooth.duration > path.duration


def test_reach_stops_short_of_the_feature_toward_the_hand():
    from planners.reach import reach_goal

    ring = np.array([[1.0, 0.1, 0.0], [1.0, -0.1, 0.0], [1.0, 0.0, 0.1], [1.0, 0.0, -0.1]])
    goal = reach_goal(ring, np.array([0.0, 0.0, 0.0]), 0.05)
    np.testing.assert_allclose(goal, [0.95, 0.0, 0.0], atol=1e-12)
    # Closer than the offset: the goal is the hand itself, never past it.
    goal = reach_goal(ring, np.array([0.98, 0.0, 0.0]), 0.05)
    np.testing.assert_allclose(goal, [0.98, 0.0, 0.0], atol=1e-12)


def test_a_grip_out_of_reach_fails_and_glues_nothing(human):
    from planners.grip import Grip
    from sim.garment import Feature

    actor = _actor(human, human.standing())
    hand = actor.effector_position("r_hand")
    glued = []
    cloth = SimpleNamespace(
        positions=lambda: np.array([hand + [0.3, 0.0, 0.0], hand + [0.05, 0.0, 0.0]]),
        grip=lambda v, body, link: glued.append(v) or "grip",
    )
    garment = SimpleNamespace(
        feature=lambda name: {
            "far": Feature("far", "patch", np.array([0])),
            "near": Feature("near", "patch", np.array([1])),
        }[name]
    )
    ctx = DressingContext(
        SimpleNamespace(cloth=cloth), garment, {"human": actor}, 1 / 60, np.random.default_rng(0)
    )
    far = Grip(_spec("grip", actor="human", effector="r_hand", feature="far", max_distance_m=0.12))
    assert far.update(ctx) and far.record.status == "failed" and "0.30 m" in far.record.reason
    assert glued == [] and not ctx.grips
    near = Grip(
        _spec("grip", actor="human", effector="r_hand", feature="near", max_distance_m=0.12)
    )
    assert near.update(ctx) and near.record.status == "done" and len(glued) == 1


def _sleeve_ctx(actor, armhole: np.ndarray, cuff: np.ndarray) -> DressingContext:
    """A context whose cloth is two fixed rings: the left armhole and the left cuff."""
    from sim.garment import Feature

    cloth = SimpleNamespace(positions=lambda: np.vstack([armhole, cuff]))
    features = {
        "left_armhole": Feature("left_armhole", "loop", np.arange(len(armhole))),
        "left_cuff": Feature("left_cuff", "loop", len(armhole) + np.arange(len(cuff))),
    }
    garment = SimpleNamespace(feature=features.__getitem__)
    return DressingContext(
        SimpleNamespace(cloth=cloth), garment, {"human": actor}, 1 / 60, np.random.default_rng(0)
    )


def _guided_track(human, guide, also=None, **params):
    """A 1 s Track of the left elbow (and the joints of ``also``) beside a vertical sleeve
    6 cm off the hand: the Track, its poses, and how far the hand and the wrist end from the
    sleeve's axis."""
    q0 = human.standing()
    goal = {"l_elbow": 0.6, **(also or {})}
    motion = ReferenceMotion(human.tree, q0, [Keyframe(0.0, {}), Keyframe(1.0, goal)])
    actor = _actor(human, q0, motion)
    hand = actor.effector_position("l_hand")
    # a vertical sleeve 6 cm beside the hand: a ring above it, a cuff below
    ring = np.array([[0.03, 0, 0], [-0.03, 0, 0], [0, 0.03, 0], [0, -0.03, 0]])
    top, bottom = hand + [0.0, 0.06, 0.25], hand + [0.0, 0.06, -0.35]
    ctx = _sleeve_ctx(actor, top + ring, bottom + ring)
    track = Track(_spec("track", duration_s=1.0, actors=None, guide=guide, **params))
    track.start(ctx)
    poses = _play(track, ctx, actor)
    wrist = actor.fk()[actor.effector("l_hand").parent_joint_link, :3, 3]
    off = actor.effector_position("l_hand") - top
    return track, poses, float(np.linalg.norm(off[:2])), float(np.linalg.norm((wrist - top)[:2]))


def test_a_guided_track_keeps_the_hand_nearer_its_sleeves_axis(human):
    plain, plain_poses, plain_off, _ = _guided_track(human, None, guide_gain=0.5)
    guided, poses, off, _ = _guided_track(human, ("l_hand",), guide_gain=0.5)
    assert plain_off > 0.05  # the reference alone keeps the hand off the axis
    # guided, it is brought half-way (guide_gain) from the tracked pose's hand to the axis
    assert off == pytest.approx(0.5 * plain_off, rel=0.1), (off, plain_off)
    record = guided.record.details["guide_off_axis_m"]["l_hand"]
    assert record["last"] == pytest.approx(off, abs=1e-3) and record["max"] >= record["last"]
    assert "guide_off_axis_m" not in plain.record.details
    steps = np.abs(np.diff(np.array(poses), axis=0)).max(axis=0)
    assert np.all(steps <= human.tree.max_velocity / 60 + 1e-9)  # speed limits
    assert max(human.tree.penetration(q, human.collision_pairs) for q in poses) <= 1e-3
    # only the guided arm's joints differ from the plain track's
    moved = np.abs(poses[-1] - plain_poses[-1]) > 1e-6
    assert all(n.startswith("l_") for n in np.array(human.tree.joint_names)[moved])


def test_a_guided_track_moves_the_rest_of_the_body_as_the_reference_does(human):
    """Guiding the left hand leaves every other joint to the reference: the trunk bending
    and the right elbow folding in the same second end where the plain Track puts them."""
    also = {"spine_flexion": 0.3, "r_elbow": 1.0}
    _, plain_poses, _, _ = _guided_track(human, None, also)
    _, poses, _, _ = _guided_track(human, ("l_hand",), also, guide_gain=1.0)
    names = np.array(human.tree.joint_names)
    others = ~np.char.startswith(names, "l_")
    np.testing.assert_allclose(poses[-1][others], plain_poses[-1][others], atol=1e-9)
    for j in also:
        k = human.tree.joint_names.index(j)
        assert poses[-1][k] - poses[0][k] > 0.25  # they moved, guided or not


def test_a_track_guiding_the_wrist_too_points_the_hand_along_the_sleeve(human):
    _, _, plain_hand, plain_wrist = _guided_track(human, None)
    _, _, hand_only, wrist_free = _guided_track(human, ("l_hand",), guide_gain=1.0)
    _, poses, hand, wrist = _guided_track(human, ("l_hand",), guide_gain=1.0, guide_wrist=True)
    assert plain_hand > 0.05 and plain_wrist > 0.05
    # the hand alone on the axis leaves the wrist (the forearm) off it; with the wrist
    # guided as well both end near the axis, the hand pointing along the sleeve
    assert hand_only < 0.01 and wrist_free > 0.02, (hand_only, wrist_free)
    assert hand < 0.02 and wrist < 0.5 * wrist_free, (hand, wrist, wrist_free)
    steps = np.abs(np.diff(np.array(poses), axis=0)).max(axis=0)
    assert np.all(steps <= human.tree.max_velocity / 60 + 1e-9)  # speed limits
    assert max(human.tree.penetration(q, human.collision_pairs) for q in poses) <= 1e-3


def test_a_grip_of_both_hands_glues_both_in_one_step_or_neither(human):
    from planners.grip import Grip
    from planners.release import Release
    from sim.garment import Feature

    actor = _actor(human, human.standing())
    left, right = actor.effector_position("l_hand"), actor.effector_position("r_hand")
    glued, freed = [], []
    cloth = SimpleNamespace(
        positions=lambda: np.array(
            [left + [0.02, 0, 0], right + [0.02, 0, 0], right + [0.4, 0, 0]]
        ),
        grip=lambda v, body, link: (
            glued.append(int(v[0])) or SimpleNamespace(vertices=v, yields=False)
        ),
        release=lambda g: freed.append(int(g.vertices[0])),
    )
    features = {n: Feature(n, "patch", np.array([i])) for i, n in enumerate(("l", "r", "far"))}
    garment = SimpleNamespace(feature=features.__getitem__)
    ctx = DressingContext(
        SimpleNamespace(cloth=cloth), garment, {"human": actor}, 1 / 60, np.random.default_rng(0)
    )
    both = ("l_hand", "r_hand")
    # one of the two out of reach: neither is glued
    far = Grip(_spec("grip", actor="human", effector=both, feature=("l", "far")))
    assert far.update(ctx) and far.record.status == "failed" and "r_hand" in far.record.reason
    assert glued == [] and not ctx.grips
    grip = Grip(_spec("grip", actor="human", effector=both, feature=("l", "r")))
    assert grip.update(ctx) and grip.record.status == "done"
    assert glued == [0, 1] and set(ctx.grips) == {("human", "l_hand"), ("human", "r_hand")}
    assert grip.record.details["vertices"] == 2
    release = Release(_spec("release", actor="human", effector=both))
    assert release.update(ctx) and release.record.status == "done"
    assert freed == [0, 1] and not ctx.grips
    again = Release(_spec("release", actor="human", effector=both))
    assert again.update(ctx) and again.record.status == "failed" and freed == [0, 1]


def test_a_robot_plans_around_the_person_and_people_plan_without(human):
    from robots import get_robot

    person = _actor(human, human.standing())
    ur = get_robot("ur5e")
    robot = Actor(
        "assistant",
        ur.tree,
        None,
        np.eye(4),
        ur.home.copy(),
        None,
        0.0,
        {},
        ur.tree.collision_pairs(ur.home),
        ur,
    )
    ctx = DressingContext(
        None, None, {"human": person, "assistant": robot}, 1 / 60, np.random.default_rng(0)
    )
    obst = ctx.obstacles_for(robot, margin=0.02)
    assert len(obst.radii) == len(human.tree.sphere_radius)
    np.testing.assert_allclose(obst.radii, human.tree.sphere_radius + 0.02)
    np.testing.assert_allclose(obst.centers, human.tree.sphere_centers(human.tree.fk(person.q)))
    assert ctx.obstacles_for(person) is None


def test_a_robot_gripper_may_stay_where_it_holds_the_cloth(human):
    from robots import get_robot

    person = _actor(human, human.standing())
    ur = get_robot("ur5e")
    robot = Actor("assistant", ur.tree, None, np.eye(4), ur.home.copy(), None, 0.0, {}, [], ur)
    ctx = DressingContext(
        None, None, {"human": person, "assistant": robot}, 1 / 60, np.random.default_rng(0)
    )
    hand = person.effector_position("l_hand")
    everything = ctx.obstacles_for(robot)
    near = ctx.obstacles_for(robot, free_near=hand, free_radius=0.15)
    gaps = np.linalg.norm(everything.centers - hand, axis=1) - everything.radii
    assert len(near.radii) == int((gaps > 0.15).sum()) < len(everything.radii)
    assert np.all(np.linalg.norm(near.centers - hand, axis=1) - near.radii > 0.15)
    # A drag along the left arm may follow that arm closely; the head stays an obstacle.
    along = ("l_hand", "l_forearm", "l_upperarm")
    arm = ctx.obstacles_for(robot, free_bodies=along)
    owner = np.array(human.tree.bodies)[human.tree.sphere_link]
    assert len(arm.radii) == int((~np.isin(owner, along)).sum()) < len(everything.radii)
    head = human.tree.sphere_centers(human.tree.fk(person.q))[owner == "head"]
    assert all(np.min(np.linalg.norm(arm.centers - c, axis=1)) < 1e-9 for c in head)


def test_a_robot_can_keep_clear_of_where_the_person_moves_next(human):
    from robots import get_robot

    # The person's reference raises the left arm forward over the next second.
    start = human.standing()
    motion = ReferenceMotion(
        human.tree, start, [Keyframe(0.0, {}), Keyframe(1.0, {"l_shoulder_flexion": 1.5})]
    )
    person = _actor(human, start, motion)
    ur = get_robot("ur5e")
    robot = Actor("assistant", ur.tree, None, np.eye(4), ur.home.copy(), None, 0.0, {}, [], ur)
    ctx = DressingContext(
        None, None, {"human": person, "assistant": robot}, 1 / 60, np.random.default_rng(0)
    )
    n = len(human.tree.sphere_radius)
    assert len(ctx.obstacles_for(robot).radii) == n  # off by default: where the person is
    ahead = ctx.obstacles_for(robot, lookahead_s=1.0)
    assert len(ahead.radii) == 5 * n  # now, and every 0.25 s of the next second
    raised = human.tree.sphere_centers(human.tree.fk(motion.at(1.0)))
    hand = human.end_effector("l_hand")
    T = human.tree.fk(motion.at(1.0))[hand.link]
    future_hand = T[:3, :3] @ hand.center + T[:3, 3]
    assert np.min(np.linalg.norm(ahead.centers - future_hand, axis=1)) < 0.05
    now = ctx.obstacles_for(robot)
    assert np.min(np.linalg.norm(now.centers - future_hand, axis=1)) > 0.2
    np.testing.assert_allclose(ahead.centers[-n:], raised)
    # The scenario's setting is the default; the clock is where the look starts from.
    ctx.robot_lookahead_s = 0.5
    person.clock = 0.5
    later = ctx.obstacles_for(robot)
    assert len(later.radii) == 3 * n
    np.testing.assert_allclose(later.centers[-n:], raised)


def _helper(human: Human, x: float) -> Actor:
    a = _actor(human, human.standing(x, 0.0, 0.0))
    a.name = "assistant"
    return a


def _drag_holding(person, assistant, held, effector, offset, holding: bool):
    """The assistant's drag of ``effector`` along the person's left forearm and upper arm,
    with ``held`` gripping cloth or not; the drag, its path and where ``held`` started."""
    ctx = DressingContext(
        None, None, {"human": person, "assistant": assistant}, 1 / 60, np.random.default_rng(0)
    )
    if holding:
        ctx.grips[("assistant", held)] = object()
    r0 = assistant.effector_position(held)
    drag = _drag("assistant", effector, ("l_forearm", "l_upperarm"), offset)
    drag.record = SimpleNamespace(details={})
    _, path = drag.plan(ctx)
    return drag, path, r0


def _drag_spine_and_held_hand(human, holding: bool):
    person = _actor(human, human.pose({"l_shoulder_abduction": 0.5}, human.standing()))
    helper = _helper(human, -0.7)
    drag, path, r0 = _drag_holding(person, helper, "r_hand", "l_hand", 0.02, holding)
    spine = [human.tree.index(j) for j in ("spine_flexion", "spine_twist")]
    lean = np.abs(path.poses[:, spine] - path.poses[0, spine]).max()
    drift = max(np.linalg.norm(helper.effector_position("r_hand", q) - r0) for q in path.poses)
    return lean, drift, drag.record.details


def test_a_helper_leaning_into_a_drag_keeps_its_other_holding_hand_still(human):
    lean, drift, details = _drag_spine_and_held_hand(human, holding=True)
    assert lean > np.radians(5)  # the helper leans in to reach over the shoulder ...
    assert drift < 0.01  # ... and the hand that holds the other side stays put
    assert details["held_drift_m"] == pytest.approx(drift, abs=1e-3)
    # Without a hold the other hand is free to swing with the lean.
    lean, drift, details = _drag_spine_and_held_hand(human, holding=False)
    assert lean > np.radians(5) and drift > 0.05
    assert details["holding_still"] == []


def test_a_hanger_robot_turns_its_bar_about_the_clamp_that_still_holds(human):
    from assistdress.build import effectors_for
    from robots import get_robot
    from robots.models import HANGER_WIDTH_M

    person = _actor(human, human.pose({"l_shoulder_abduction": 0.5}, human.standing()))
    hanger = get_robot("ur5e", "hanger")
    base = np.array([[1.0, 0, 0, -0.6], [0, 1, 0, 0], [0, 0, 1, 1.85], [0, 0, 0, 1]])
    q0 = np.radians([162.6, -8.4, 111.2, -177.8, -94.5, 73.2])  # clamps behind the shoulders
    pairs = hanger.tree.collision_pairs(hanger.home)

    def plan(holding: bool):
        robot = Actor(
            "assistant", hanger.tree, None, base, q0.copy(), None, 0.0,
            effectors_for(hanger), pairs, hanger,
        )  # fmt: skip
        # 10 cm off the arm: the clamp's pad (3 cm, 2 cm clear of the person) and the bar
        # swinging about the held clamp need that room at the shoulder; 5 cm off, the hold
        # gives way at the last two nodes (holds_dropped_at_nodes) and the clamp drifts.
        drag, path, r0 = _drag_holding(person, robot, "right_clamp", "left_clamp", 0.1, holding)
        end = path.poses[-1]
        node = drag.record.details["nodes"][-1]
        assert np.linalg.norm(robot.effector_position("left_clamp", end) - node) < 0.03
        # The bar is rigid: the held clamp must move at least this far.
        least = max(np.linalg.norm(np.asarray(node) - r0) - HANGER_WIDTH_M, 0.0)
        return np.linalg.norm(robot.effector_position("right_clamp", end) - r0), least, drag

    held, least, drag = plan(holding=True)
    free, _, _ = plan(holding=False)
    assert len(drag.record.details["holding_still"]) == 1
    assert least <= held < free - 0.02  # the held clamp stays nearer its place than a free one


def test_a_robot_drag_stops_clear_of_where_the_persons_reference_takes_the_head(human):
    from assistdress.build import effectors_for
    from humans.motion import Keyframe, ReferenceMotion
    from planners.context import ROBOT_CLEARANCE_M
    from robots import get_robot

    q = human.pose({"l_shoulder_abduction": 0.5}, human.standing())
    # over the next 1.5 s the person leans left, toward where the drag ends at the shoulder
    lean = ReferenceMotion(
        human.tree,
        q,
        [Keyframe(0.0, {}), Keyframe(1.5, {"spine_lateral": 0.3, "neck_lateral": 0.4})],
    )
    ur = get_robot("ur5e")
    base = np.array([[1.0, 0, 0, -0.6], [0, 1, 0, 0], [0, 0, 1, 1.85], [0, 0, 0, 1]])
    q0 = np.radians([162.6, -8.4, 111.2, -177.8, -94.5, 73.2])
    head = np.isin(np.array(human.tree.bodies)[human.tree.sphere_link], ["head", "neck"])

    def drag_then_lean(motion):
        person = _actor(human, q, motion)
        robot = Actor(
            "assistant", ur.tree, None, base, q0.copy(), None, 0.0,
            effectors_for(ur), ur.tree.collision_pairs(ur.home), ur,
        )  # fmt: skip
        ctx = DressingContext(
            None, None, {"human": person, "assistant": robot}, 1 / 60, np.random.default_rng(0)
        )
        drag = _drag("assistant", "tool", ("l_forearm", "l_upperarm"), 0.05)
        drag.record = SimpleNamespace(details={})
        _, path = drag.plan(ctx)
        rc = ur.tree.sphere_centers(robot.fk(path.poses[-1]))
        gaps = []
        for t in np.linspace(0.0, 3.0, 13):  # the robot waits there; the person leans
            hc = human.tree.sphere_centers(human.tree.fk(lean.at(t)))[head]
            d = np.linalg.norm(rc[:, None] - hc[None], axis=2)
            gaps.append((d - ur.tree.sphere_radius[:, None] - human.tree.sphere_radius[head]).min())
        return min(gaps), drag.record.details["stopped_short_of_last_node_m"]

    blind, reached = drag_then_lean(None)  # the planner cannot see the lean coming
    assert reached < 0.01 and blind < 0.0  # it parks at the shoulder; the person leans into it
    gap, short = drag_then_lean(lean)
    assert gap >= ROBOT_CLEARANCE_M - 2e-3  # it parks clear of the lean
    assert 0.0 < short < 0.15  # as near the shoulder node as that allows


def test_densify_splits_long_gaps_and_keeps_the_nodes():
    from planners.limbs import densify

    nodes = [np.array([0.2, 0.0, 0.0]), np.array([0.2, 0.1, 0.0])]
    pts = densify(nodes, np.zeros(3), 0.08)
    gaps = np.linalg.norm(np.diff(np.vstack([np.zeros(3), *pts]), axis=0), axis=1)
    assert gaps.max() <= 0.08 + 1e-12 and len(pts) == 3 + 2
    assert np.allclose(pts[2], nodes[0]) and np.allclose(pts[-1], nodes[1])


def test_an_align_crossing_counts_only_with_the_hand_inside_the_tube_behind_the_opening():
    from planners.align import Align, _Hand
    from planners.geometry import segment_crosses_loop, tube_faces
    from sim.garments import sleeve

    g = sleeve(radius=0.08, length=0.5, target_triangles=300)  # along +x from the origin
    opening = g.vertices[g.features["left_armhole"].vertices]
    align = Align(_spec("align", effector="l_hand", feature="left_armhole", inside="left_sleeve"))
    sleeve_faces = tube_faces(g.faces, g.region("left_sleeve"))
    arm = _Hand(None, g.feature("left_armhole"), None, sleeve_faces)
    # Into the tube through its opening: wrist just outside, hand 6 cm in.
    wrist, hand = np.array([-0.03, 0.0, 0.0]), np.array([0.06, 0.0, 0.0])
    assert segment_crosses_loop(wrist, hand, opening)
    assert align._inside(arm, wrist, hand, g.vertices)
    # An opening loop whose best-fit polygon lies away from the tube's way in (as a rim
    # folded back over the hand's path can): crossed 30 cm from the tube, no sleeve
    # around the hand.
    folded = opening + np.array([-0.4, 0.0, 0.0])
    wrist, hand = np.array([-0.43, 0.0, 0.0]), np.array([-0.34, 0.0, 0.0])
    assert segment_crosses_loop(wrist, hand, folded)
    assert not align._inside(arm, wrist, hand, g.vertices)
    # Going in, the hand itself must be in: a wrist 3 cm inside the opening with the hand
    # gone out through the side of the sleeve (as at the 3.3k robe's right armhole) is not.
    wrist, out = np.array([0.03, 0.0, 0.0]), np.array([0.06, 0.14, 0.0])
    from planners.geometry import surrounded

    assert surrounded(wrist[None], [[1.0, 0.0, 0.0]], g.vertices, sleeve_faces)[0]
    assert not align._inside(arm, wrist, out, g.vertices, prev=np.array([0.0, 0.07, 0.0]))
    # Coming out of the far end (a foot through a leg opening): the foot is past the
    # tube, the ankle still in it, and that counts.
    cuff = _Hand(None, g.feature("left_cuff"), None, sleeve_faces)
    ankle, foot = np.array([0.45, 0.0, 0.0]), np.array([0.56, 0.0, 0.0])
    assert align._inside(cuff, ankle, foot, g.vertices, prev=np.array([0.53, 0.0, 0.0]))
    assert not align._inside(arm, ankle, foot, g.vertices, prev=np.array([0.53, 0.0, 0.0]))
    # Without an `inside` region every crossing counts, as before.
    plain = _Hand(None, g.feature("left_armhole"), None, None)
    assert align._inside(plain, wrist, hand, g.vertices)


def test_an_align_told_the_way_through_tests_the_hand_or_the_wrist_whatever_its_path():
    from planners.align import Align, _Hand
    from planners.geometry import tube_faces
    from sim.garments import sleeve

    g = sleeve(radius=0.08, length=0.5, target_triangles=300)  # along +x from the origin
    arm = _Hand(None, g.feature("left_armhole"), None, tube_faces(g.faces, g.region("left_sleeve")))
    # The hand backs out through the opening, away from the tube, its wrist still held in
    # the tube's first few cm: read from its path that is a way out, and the wrist counts.
    wrist, hand, prev = (
        np.array([0.03, 0.0, 0.0]),
        np.array([-0.06, 0.0, 0.0]),
        np.array([-0.04, 0.0, 0.0]),
    )
    spec = dict(effector="l_hand", feature="left_armhole", inside="left_sleeve")
    assert Align(_spec("align", **spec))._inside(arm, wrist, hand, g.vertices, prev=prev)
    # Told that the way through is in, only the hand itself counts: it is outside.
    told_in = Align(_spec("align", through="in", **spec))
    assert not told_in._inside(arm, wrist, hand, g.vertices, prev=prev)
    assert told_in._inside(arm, hand, wrist, g.vertices, prev=hand)  # hand in: counts
    told_out = Align(_spec("align", through="out", **spec))
    assert told_out._inside(arm, wrist, hand, g.vertices, prev=prev)
    assert not told_out._inside(arm, hand, wrist, g.vertices, prev=hand)


def test_an_align_near_its_opening_aims_through_the_middle_of_it():
    from planners.align import Align, _Hand
    from planners.geometry import tube_faces
    from sim.garments import sleeve

    g = sleeve(radius=0.08, length=0.5, target_triangles=300)  # along +x from the origin
    loop = g.vertices[g.features["left_armhole"].vertices]
    c = loop.mean(axis=0)
    r = float(np.linalg.norm(loop - c, axis=1).mean())
    arm = _Hand(None, g.feature("left_armhole"), None, tube_faces(g.faces, g.region("left_sleeve")))
    spec = dict(effector="l_hand", feature="left_armhole", inside="left_sleeve")
    align = Align(_spec("align", centre_within=1.0, **spec))
    align.centre_within, align.side_ids = 1.0, None  # as start() sets them
    # A hand at the rim, just outside the opening: it is sent through the middle, into
    # the tube (+x), not along the rim.
    at_rim = c + np.array([-0.03, 0.0, 0.9 * r])
    d = align._middle(arm, at_rim, g.vertices)
    goal = c + np.array([r, 0.0, 0.0])
    assert np.allclose(d, (goal - at_rim) / np.linalg.norm(goal - at_rim))
    assert d[0] > 0 and d[2] < 0  # in, and toward the axis
    # Farther than one radius away the feedback steers (no override), and so it does
    # for a hand near the opening's axis ...
    assert align._middle(arm, c + np.array([-1.5 * r, 0.0, 0.0]), g.vertices) is None
    assert align._middle(arm, c + np.array([-0.03, 0.0, 0.5 * r]), g.vertices) is None
    # ... and without the option it never overrides.
    plain = Align(_spec("align", **spec))
    plain.centre_within, plain.side_ids = 0.0, None
    assert plain._middle(arm, at_rim, g.vertices) is None


def test_an_outward_align_counts_a_crossing_only_going_out_of_the_side_region():
    from planners.align import Align, _Hand
    from sim.garments import make_garment

    g = make_garment("vest", target_triangles=600)
    loop = g.vertices[g.features["left_armhole"].vertices]
    c = loop.mean(axis=0)  # the left armhole, at +y: out of the vest is toward +y
    align = Align(_spec("align", effector="l_hand", feature="left_armhole", side="torso"))
    arm = _Hand(None, g.feature("left_armhole"), None, None)
    align.side_ids = np.flatnonzero(g.region("torso"))
    inner, outer = c - [0.0, 0.05, 0.0], c + [0.0, 0.05, 0.0]
    align.outward = True
    assert align._going_out(arm, inner, outer, g.vertices, prev=inner)  # hand out through it
    assert not align._going_out(arm, outer, inner, g.vertices, prev=outer)  # into the vest
    assert not align._going_out(arm, inner, outer, g.vertices, prev=outer + [0.0, 0.02, 0.0])
    assert align._going_out(arm, inner, outer, g.vertices, prev=None)  # no path yet: its axis
    align.outward = False  # off (the default): either way counts
    assert align._going_out(arm, outer, inner, g.vertices, prev=outer)


def test_a_flat_foot_pushed_down_through_a_waistband_passes_through_it():
    from planners.align import passes_through

    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    band = np.stack([0.15 * np.cos(t), 0.2 * np.sin(t), np.full(24, 0.4)], axis=1)
    ankle, foot = np.array([-0.08, 0.0, 0.39]), np.array([0.0, 0.0, 0.38])  # both below
    above = foot + [0.0, 0.0, 0.03]
    assert not passes_through(ankle, foot, None, band)  # the foot's own segment: no
    assert passes_through(ankle, foot, above, band)  # its path down through the band
    beside = np.array([0.4, 0.0, 0.41])  # moving down outside the band
    assert not passes_through(beside + [-0.08, 0, 0], beside - [0, 0, 0.03], beside, band)


def test_a_robot_the_person_moved_into_first_backs_out_then_plans_its_motion():
    from planners.ik import SphereObstacles
    from planners.limbs import plan_through
    from planners.rrt import PlanningError, plan_path, sphere_collision_free
    from robots import get_robot

    ur = get_robot("ur5e")
    pairs = ur.tree.collision_pairs(ur.home)
    robot = Actor("assistant", ur.tree, None, np.eye(4), ur.home.copy(), None, 0.0, {}, pairs, ur)
    tool = ur.tool_pose(ur.home)[:3, 3]
    head = SphereObstacles(np.array([tool + [0.0, 0.0, -0.1]]), np.array([0.1]))  # on the tool
    idx = list(range(6))
    free = sphere_collision_free(ur.tree, pairs, ur.home, idx, obstacles=(head.centers, head.radii))
    assert not free(ur.home[None])[0]
    goal = ur.home + np.radians([40.0, -20.0, 0.0, 0.0, 0.0, 0.0])
    assert free(goal[None])[0]
    with pytest.raises(PlanningError, match="start configuration is in collision"):
        plan_path(free, ur.home, goal, ur.tree.lower, ur.tree.upper)
    path, methods = plan_through(
        robot, [goal], ur.joint_names, np.random.default_rng(0), 1.0, obstacles=head
    )
    assert methods[0] == "escape" and len(methods) == 2
    np.testing.assert_allclose(path.poses[-1], goal)
    out = int(np.argmax(free(path.poses)))  # the first clear pose: where the escape ends
    assert out > 0 and free(path.poses[out:]).all()  # clear from there on
    # the escape is short: out of the overlap, not a detour
    assert np.abs(path.poses[out] - ur.home).max() < np.radians(30)


def test_the_persons_head_keeps_clear_of_a_robot_while_the_hands_reach_into_it(human):
    from assistdress.build import effectors_for
    from planners.ik import CollisionFreeIK, PositionTarget
    from robots import get_robot

    q = human.standing()
    person = _actor(human, q)
    ur = get_robot("ur5e")
    base = np.array([[1.0, 0, 0, -0.6], [0, 1, 0, 0], [0, 0, 1, 1.85], [0, 0, 0, 1]])
    robot = Actor(
        "assistant", ur.tree, None, base, ur.home.copy(), None, 0.0, effectors_for(ur),
        ur.tree.collision_pairs(ur.home), ur,
    )  # fmt: skip
    ctx = DressingContext(
        None, None, {"human": person, "assistant": robot}, 1 / 60, np.random.default_rng(0)
    )
    keepout = ctx.keepout_for(person)
    owner = np.array(human.tree.bodies)[human.tree.sphere_link]
    assert set(owner[keepout.movers]) == {"head", "neck"}
    assert len(keepout.radii) == len(ur.tree.sphere_radius)
    assert ctx.keepout_for(robot) is None  # the robot plans with obstacles_for instead
    helper = _helper(human, -0.7)
    assert DressingContext(None, None, {"human": person, "assistant": helper}, 1 / 60,
                           np.random.default_rng(0)).keepout_for(person) is None  # fmt: skip

    # A robot sphere at the hand's target, and one 5 cm behind the head.
    e = person.effector("l_hand")
    hand = person.effector_position("l_hand")
    T = person.fk()
    head = T[human.tree.body_link("head"), :3, 3]
    goal = hand + np.array([0.0, 0.0, 0.25])
    obst = type(keepout)(np.array([goal, head + [-0.05, 0, 0]]), np.array([0.05, 0.05]))
    active = human.tree.indices(limb_joints(human.tree, "l_hand") + spine_joints(human.tree))
    ik = CollisionFreeIK(human.tree, person.pairs)

    def solve(movers):
        o = type(keepout)(obst.centers, obst.radii, movers=movers)
        return ik.solve(q, active, [PositionTarget(e.link, e.center, goal)], obstacles=o)

    heads = solve(keepout.movers)
    assert heads.success and heads.max_penetration <= 1e-3  # the hand reaches into it ...
    c = human.tree.sphere_centers(human.tree.fk(heads.q))[keepout.movers]
    gap = (
        np.linalg.norm(c[:, None] - obst.centers[None], axis=2)
        - human.tree.sphere_radius[keepout.movers][:, None]
        - obst.radii[None]
    )
    assert gap.min() >= -1e-3  # ... while the head moves out of the sphere behind it
    assert not solve(None).success  # with every sphere kept clear the hand cannot get there


def test_a_drag_can_end_where_the_limb_will_be_once_the_person_straightens(human):
    from humans.motion import Keyframe, ReferenceMotion
    from planners.drag import path_nodes

    lean = human.pose({"l_shoulder_abduction": 0.5, "spine_lateral": -0.3}, human.standing())
    # the person's reference straightens the spine over the next 1.5 s
    up = ReferenceMotion(
        human.tree, lean, [Keyframe(0.0, {}), Keyframe(1.5, {"spine_lateral": 0.0})]
    )
    person = _actor(human, lean, up)
    helper = _helper(human, -0.7)
    ctx = DressingContext(
        None, None, {"human": person, "assistant": helper}, 1 / 60, np.random.default_rng(0)
    )
    along = ("l_forearm", "l_upperarm")
    spec = _spec(
        "drag", actor="assistant", effector="l_hand", along=along, offset_m=0.05,
        duration_s=1.0, end_ahead_s=1.5,
    )  # fmt: skip
    drag = action_class("drag")(spec)
    drag.record = SimpleNamespace(details={})
    _, path = drag.plan(ctx)
    now, later = path_nodes(person, along, 0.05), path_nodes(person, along, 0.05, q=up.at(1.5))
    nodes = np.array(drag.record.details["nodes"])
    np.testing.assert_allclose(nodes[0], now[0], atol=1e-3)  # the elbow where it is now
    np.testing.assert_allclose(nodes[-1], later[-1], atol=1e-3)  # the shoulder upright
    assert np.linalg.norm(later[-1] - now[-1]) > 0.05  # which is elsewhere
    end = helper.effector_position("l_hand", path.poses[-1])
    assert np.linalg.norm(end - later[-1]) < 0.03


def test_a_stretch_with_the_spine_held_moves_the_limb_alone(human):
    from planners.stretch import Stretch

    reach_back = {"l_shoulder_flexion": -1.0, "l_shoulder_rotation": 1.2, "l_elbow": 1.6}
    q = human.pose(reach_back, human.standing())
    spine = human.tree.indices(spine_joints(human.tree))
    moved = {}
    for held in (False, True):
        actor = _actor(human, q)
        stretch = Stretch(
            _spec("stretch", actor="human", effector="l_hand", anchor="r_clavicle", reach_m=0.25,
                  duration_s=1.0, spine=not held)
        )  # fmt: skip
        _, path = stretch.plan(_ctx(actor))
        np.testing.assert_array_equal(actor.q, q)  # planning never moves the actor
        d = np.array(stretch.record.details["stretch_direction"])
        hand = [actor.effector_position("l_hand", p) for p in (path.poses[0], path.poses[-1])]
        assert (hand[1] - hand[0]) @ d > 0.1  # the arm still straightens along d
        moved[held] = np.abs(path.poses[:, spine] - q[spine]).max()
    assert moved[True] == 0.0  # the trunk stays exactly where it was
    assert moved[False] > np.radians(2)  # free, the spine helps the reach


def _guided_stretch(human, guide, **params):
    """A Stretch of the left arm reaching back (along the line from the right shoulder to
    the hand) in a straight sleeve along that line whose axis runs 6 cm beside the hand:
    the Stretch, its poses, how far the hand and the wrist end from the sleeve's axis, and
    how far the hand went along it."""
    from planners.guide import radial_of
    from planners.stretch import Stretch

    reach_back = {"l_shoulder_flexion": -1.0, "l_shoulder_rotation": 1.2, "l_elbow": 1.6}
    q = human.pose(reach_back, human.standing())
    actor = _actor(human, q)
    hand = actor.effector_position("l_hand")
    anchor = actor.fk()[human.tree.body_link("r_clavicle"), :3, 3]
    along = (hand - anchor) / np.linalg.norm(hand - anchor)
    side = np.cross(along, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    a, b = hand - 0.1 * along + 0.06 * side, hand + 0.4 * along + 0.06 * side
    u = np.cross(along, side)
    ring = 0.05 * np.array([side, -side, u, -u])
    ctx = _sleeve_ctx(actor, a + ring, b + ring)
    stretch = Stretch(
        _spec("stretch", actor="human", effector="l_hand", anchor="r_clavicle", reach_m=0.25, duration_s=1.0, guide=guide, **params)
    )  # fmt: skip
    stretch.start(ctx)
    poses = _play(stretch, ctx, actor)
    wrist = actor.fk()[actor.effector("l_hand").parent_joint_link, :3, 3]
    n = np.linalg.norm(b - a)
    off = [
        float(np.linalg.norm(radial_of(p, a, (b - a) / n, n)))
        for p in (actor.effector_position("l_hand"), wrist)
    ]
    return stretch, poses, off[0], off[1], (actor.effector_position("l_hand") - hand) @ along


def test_a_guided_stretch_straightens_the_arm_along_its_sleeves_axis(human):
    plain, _, plain_hand, plain_wrist, plain_reach = _guided_stretch(human, None)
    guided, poses, hand, wrist, reach = _guided_stretch(
        human, ("l_hand",), guide_gain=1.0, guide_wrist=True
    )
    assert plain_hand > 0.03 and plain_wrist > 0.03, (plain_hand, plain_wrist)
    assert "guide_off_axis_m" not in plain.record.details
    # guided, the hand and wrist end near the axis, and the arm still reaches along it
    assert hand < 0.01 and wrist < 0.01, (hand, wrist)
    assert reach > 0.5 * plain_reach > 0.05, (reach, plain_reach)
    record = guided.record.details["guide_off_axis_m"]["l_hand"]
    assert record["last"] == pytest.approx(hand, abs=1e-3)
    steps = np.abs(np.diff(np.array(poses), axis=0)).max(axis=0)
    assert np.all(steps <= human.tree.max_velocity / 60 + 1e-9)  # speed limits
    assert max(human.tree.penetration(q, human.collision_pairs) for q in poses) <= 1e-3


def test_a_guide_is_for_the_person_only(human):
    from planners.action import ActionFailed
    from planners.guide import guide_for

    helper = dataclasses.replace(_actor(human, human.standing()), name="assistant")
    stretch = action_class("stretch")(_spec("stretch", effector="l_hand", guide=["l_hand"]))
    with pytest.raises(ActionFailed, match="needs the person"):
        guide_for(stretch, _ctx(helper), helper)
    assert guide_for(action_class("stretch")(_spec("stretch")), _ctx(helper), helper) is None
