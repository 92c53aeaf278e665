"""The parametric human: forward kinematics against hand-computed poses, sizes, limits,
collision-free standard poses (per-model tier) and its URDF in PyBullet (sim tier)."""

from __future__ import annotations

import numpy as np
import pytest

from humans import BodyShape, Human
from humans.body import RATIO, ROM_DEG

H = 1.75


@pytest.fixture(scope="module")
def human():
    return Human(BodyShape(height_m=H))


def position(human, q, joint):
    """World position of the frame of ``joint`` (its rotation centre)."""
    return human.tree.fk(q)[human.tree.index(joint), :3, 3]


def upright(human, **angles):
    return human.pose({"pelvis_tz": human.standing_root_height(), **angles})


# -- forward kinematics -------------------------------------------------------------------
def test_zero_pose_arm_hangs_straight_down(human):
    q = upright(human)
    L_u, L_f = RATIO["upper_arm"] * H, RATIO["forearm"] * H
    for s in "lr":
        shoulder = position(human, q, f"{s}_shoulder_flexion")
        elbow = position(human, q, f"{s}_elbow")
        wrist = position(human, q, f"{s}_wrist_flexion")
        np.testing.assert_allclose(elbow, shoulder - [0, 0, L_u], atol=1e-9)
        np.testing.assert_allclose(wrist, shoulder - [0, 0, L_u + L_f], atol=1e-9)
    # Shoulder joint centre just below the acromion height of Drillis and Contini.
    assert shoulder[2] == pytest.approx(RATIO["shoulder_height"] * H, abs=0.03)


def test_zero_pose_leg_and_soles(human):
    q = upright(human)
    hip = position(human, q, "l_hip_flexion")
    assert hip[2] == pytest.approx(RATIO["hip_height"] * H, abs=1e-9)
    np.testing.assert_allclose(
        position(human, q, "l_knee"), hip - [0, 0, RATIO["thigh"] * H], atol=1e-9
    )
    ankle = position(human, q, "l_ankle_flexion")
    assert ankle[2] == pytest.approx(RATIO["ankle_height"] * H, abs=1e-9)
    # The lowest point of the body's geometry touches the floor: soles on z = 0.
    T = human.tree.fk(q)
    lowest = min(
        (T[k, :3, :3] @ np.array(p) + T[k, :3, 3])[2] - c.radius
        for k, link in enumerate(human.tree.links)
        for c in link.capsules
        for p in (c.a, c.b)
    )
    assert lowest == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("side", "lr")
def test_elbow_flexion_90_puts_wrist_forward(human, side):
    q = upright(human, **{f"{side}_elbow": np.pi / 2})
    elbow = position(human, q, f"{side}_elbow")
    wrist = position(human, q, f"{side}_wrist_flexion")
    np.testing.assert_allclose(wrist - elbow, [RATIO["forearm"] * H, 0, 0], atol=1e-9)


@pytest.mark.parametrize("side", "lr")
def test_shoulder_flexion_90_raises_arm_forward(human, side):
    q = upright(human, **{f"{side}_shoulder_flexion": np.pi / 2})
    shoulder = position(human, q, f"{side}_shoulder_flexion")
    wrist = position(human, q, f"{side}_wrist_flexion")
    reach = (RATIO["upper_arm"] + RATIO["forearm"]) * H
    np.testing.assert_allclose(wrist - shoulder, [reach, 0, 0], atol=1e-9)


@pytest.mark.parametrize(("side", "sign"), [("l", 1), ("r", -1)])
def test_shoulder_abduction_90_raises_arm_sideways(human, side, sign):
    q = upright(human, **{f"{side}_shoulder_abduction": np.pi / 2})
    shoulder = position(human, q, f"{side}_shoulder_flexion")
    elbow = position(human, q, f"{side}_elbow")
    np.testing.assert_allclose(elbow - shoulder, [0, sign * RATIO["upper_arm"] * H, 0], atol=1e-9)


@pytest.mark.parametrize("side", "lr")
def test_hip_flexion_90_puts_knee_forward(human, side):
    q = upright(human, **{f"{side}_hip_flexion": np.pi / 2})
    hip = position(human, q, f"{side}_hip_flexion")
    knee = position(human, q, f"{side}_knee")
    np.testing.assert_allclose(knee - hip, [RATIO["thigh"] * H, 0, 0], atol=1e-9)


def test_knee_flexion_puts_ankle_behind(human):
    q = upright(human, l_knee=np.pi / 2)
    knee = position(human, q, "l_knee")
    ankle = position(human, q, "l_ankle_flexion")
    np.testing.assert_allclose(ankle - knee, [-RATIO["shank"] * H, 0, 0], atol=1e-9)


def test_spine_twist_to_the_left_moves_left_shoulder_back(human):
    q0, q1 = upright(human), upright(human, spine_twist=0.4)
    assert (
        position(human, q1, "l_shoulder_flexion")[0]
        < position(human, q0, "l_shoulder_flexion")[0] - 0.05
    )
    assert (
        position(human, q1, "r_shoulder_flexion")[0]
        > position(human, q0, "r_shoulder_flexion")[0] + 0.05
    )
    q2 = upright(human, spine_lateral=0.3)  # bending to the left lowers the left shoulder
    assert (
        position(human, q2, "l_shoulder_flexion")[2]
        < position(human, q2, "r_shoulder_flexion")[2] - 0.1
    )


def test_left_and_right_limbs_are_mirror_images(human):
    rng = np.random.default_rng(11)
    tree = human.tree
    for _ in range(5):
        q = upright(human)
        for name in tree.joint_names:
            if name.startswith("l_"):
                i, j = tree.index(name), tree.index("r_" + name[2:])
                q[i] = q[j] = rng.uniform(tree.lower[i], tree.upper[i])
        T = tree.fk(q)
        for name in tree.joint_names:
            if name.startswith("l_"):
                pl = T[tree.index(name), :3, 3]
                pr = T[tree.index("r_" + name[2:]), :3, 3]
                np.testing.assert_allclose(pr, pl * [1, -1, 1], atol=1e-9, err_msg=name)


def test_root_translation_and_yaw(human):
    q = human.standing(x=0.5, y=-0.2, yaw=np.pi / 2)
    q0 = human.standing()
    # Turning to face +y: the left hand (at +y when facing +x) goes to -x.
    p0 = position(human, q0, "l_wrist_flexion")
    p1 = position(human, q, "l_wrist_flexion")
    np.testing.assert_allclose(p1, [0.5 - p0[1], -0.2 + p0[0], p0[2]], atol=1e-9)


# -- sizes, limits ------------------------------------------------------------------------
@pytest.mark.parametrize("height", [1.5, 1.75, 1.95])
def test_segment_lengths_scale_with_height(height):
    h = Human(BodyShape(height_m=height))
    q = upright(h)

    def dist(a, b):
        return float(np.linalg.norm(position(h, q, a) - position(h, q, b)))

    assert dist("l_shoulder_flexion", "l_elbow") == pytest.approx(RATIO["upper_arm"] * height)
    assert dist("l_elbow", "l_wrist_flexion") == pytest.approx(RATIO["forearm"] * height)
    assert dist("l_hip_flexion", "l_knee") == pytest.approx(RATIO["thigh"] * height)
    assert dist("l_knee", "l_ankle_flexion") == pytest.approx(RATIO["shank"] * height)
    assert h.standing_root_height() == pytest.approx(RATIO["hip_height"] * height)
    assert h.shape.radius("torso") == pytest.approx(
        0.115 * height / 1.75 * np.sqrt(70.0 / (70.0 * (height / 1.75) ** 2))
    )


def test_radius_grows_with_mass():
    thin = Human(BodyShape(1.75, 55.0)).shape.radius("thigh")
    heavy = Human(BodyShape(1.75, 100.0)).shape.radius("thigh")
    assert heavy / thin == pytest.approx(np.sqrt(100 / 55))


@pytest.mark.parametrize("height", [0.3, 2.7])
def test_body_shape_rejects_implausible_height(height):
    with pytest.raises(ValueError, match="height_m"):
        BodyShape(height_m=height)


@pytest.mark.parametrize(
    ("joint", "lo_deg", "hi_deg"),
    [
        ("elbow", 0, 150),
        ("knee", 0, 135),
        ("shoulder_flexion", -60, 180),
        ("shoulder_abduction", -30, 180),
        ("hip_flexion", -30, 120),
        ("wrist_flexion", -70, 80),
        ("ankle_flexion", -50, 20),
    ],
)
def test_limits_come_from_the_rom_table(human, joint, lo_deg, hi_deg):
    assert ROM_DEG[joint] == (lo_deg, hi_deg)
    for side in "lr":
        i = human.tree.index(f"{side}_{joint}")
        assert np.degrees(human.tree.lower[i]) == pytest.approx(lo_deg)
        assert np.degrees(human.tree.upper[i]) == pytest.approx(hi_deg)


def test_every_revolute_joint_has_rom_limits(human):
    for link in human.tree.links:
        key = link.name[2:] if link.name[:2] in ("l_", "r_") else link.name
        if link.kind == "prismatic" or key.startswith("pelvis_r"):
            continue
        lo, hi = np.radians(ROM_DEG[key])
        assert (link.lower, link.upper) == pytest.approx((lo, hi)), link.name


def test_clamp(human):
    tree = human.tree
    q = upright(human, l_elbow=np.radians(170), r_elbow=np.radians(-20), l_knee=1.0)
    c = tree.clamp(q)
    assert c[tree.index("l_elbow")] == pytest.approx(np.radians(150))
    assert c[tree.index("r_elbow")] == 0.0
    assert c[tree.index("l_knee")] == 1.0
    assert np.all((c >= tree.lower) & (c <= tree.upper))


def test_unknown_names(human):
    with pytest.raises(KeyError, match="unknown joint 'l_elbw'.*l_elbow"):
        human.pose({"l_elbw": 1.0})
    with pytest.raises(KeyError, match="unknown end effector"):
        human.end_effector("tail")


# -- collision-free standard poses (Eq. 1) ------------------------------------------------
@pytest.mark.parametrize(
    ("height", "mass"),
    [
        (1.75, 70.0),
        (1.85, 70.0),
        (1.95, 70.0),
        (1.75, 55.0),
        (1.55, 50.0),
        (1.70, 70.0),
        (1.60, 70.0),
        (1.75, 90.0),
    ],
)
def test_standing_and_sitting_are_free_of_sphere_overlaps(height, mass):
    h = Human(BodyShape(height_m=height, mass_kg=mass))
    assert len(h.collision_pairs) > 1000
    for q in (h.standing(), h.sitting(0.45), h.standing(0.3, 0.1, 1.0)):
        # The pairs the IK enforces (Eq. 1), taken at the arms-apart rest pose ...
        assert h.tree.penetration(q, h.collision_pairs) <= 0.0
        # ... and the pairs taken at the zero pose.
        assert h.tree.penetration(q) <= 0.0


def test_crossing_the_arms_through_the_torso_is_detected(human):
    q = upright(human, l_shoulder_abduction=-0.5, l_shoulder_flexion=0.3, l_elbow=1.5)
    assert human.tree.penetration(q, human.collision_pairs) > 0.01


def test_sitting_on_the_seat(human):
    seat = 0.45
    q = human.sitting(seat)
    hip = position(human, q, "l_hip_flexion")
    knee = position(human, q, "l_knee")
    ankle = position(human, q, "l_ankle_flexion")
    r_thigh = human.shape.radius("thigh")
    assert hip[2] == pytest.approx(seat + r_thigh)  # thigh capsule rests on the seat
    np.testing.assert_allclose(knee - hip, [RATIO["thigh"] * H, 0, 0], atol=1e-9)
    np.testing.assert_allclose(ankle - knee, [0, 0, -RATIO["shank"] * H], atol=1e-9)


# -- the URDF in PyBullet (sim tier) ------------------------------------------------------
def _load(world, human, name="human"):
    from assistdress.build import capsule_specs

    return world.add_kinematic(
        name, human.urdf(name), capsule_specs(human.tree), joint_order=human.tree.joint_names
    )


def _random_pose(human, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(human.tree.lower, human.tree.upper)
    q[:3] = rng.uniform(-0.5, 0.5, 3) + [0, 0, 1.0]
    return q


@pytest.mark.sim
def test_urdf_loads_with_every_joint_and_its_limits(human):
    import pybullet as pb

    from sim.world import World

    with World() as w:
        body = _load(w, human)
        assert body.n_joints == human.tree.n == 43
        assert set(body.joint_names) == set(human.tree.joint_names)
        for j in range(body.n_joints):
            info = pb.getJointInfo(body.uid, j, physicsClientId=w.client)
            link = human.tree.links[human.tree.index(info[1].decode())]
            kind = pb.JOINT_PRISMATIC if link.kind == "prismatic" else pb.JOINT_REVOLUTE
            assert info[2] == kind, link.name
            assert (info[8], info[9]) == pytest.approx((link.lower, link.upper), abs=1e-5)
            assert info[11] == pytest.approx(link.max_velocity, abs=1e-3)


@pytest.mark.sim
def test_urdf_geometry_matches_fk_when_joints_are_set_by_name(human):
    """The URDF's origins and axes are right: set by joint *name*, PyBullet agrees with fk."""
    import pybullet as pb

    from sim.world import World

    with World() as w:
        body = _load(w, human)
        bullet = [
            pb.getJointInfo(body.uid, j, physicsClientId=w.client)[1].decode()
            for j in range(body.n_joints)
        ]
        assert bullet != list(human.tree.joint_names)  # PyBullet's own (depth-first) order
        order = human.tree.indices(bullet)  # bullet joint j is tree link order[j]
        for seed in range(3):
            q = _random_pose(human, seed)
            for j, k in enumerate(order):
                pb.resetJointState(body.uid, j, q[k], physicsClientId=w.client)
            states = pb.getLinkStates(
                body.uid,
                list(range(body.n_joints)),
                computeForwardKinematics=1,
                physicsClientId=w.client,
            )
            T = human.tree.fk(q)
            np.testing.assert_allclose([s[4] for s in states], T[order, :3, 3], atol=1e-5)
            R = np.array([pb.getMatrixFromQuaternion(s[5]) for s in states]).reshape(-1, 3, 3)
            np.testing.assert_allclose(R, T[order, :3, :3], atol=1e-5)


@pytest.mark.sim
def test_urdf_link_frames_match_fk(human):
    """Through the World API (joint vectors in tree order), PyBullet's link frames are fk's.

    PyBullet numbers the joints depth-first (pelvis, spine, neck, head, left arm, right arm,
    left leg, right leg), not in the tree's order, so the body maps them by name.
    """
    from sim.world import World

    with World() as w:
        body = _load(w, human)
        assert body.joint_names == human.tree.joint_names
        for seed in range(3):
            q = _random_pose(human, seed)
            body.set_state(q)
            P, R = body.link_poses()
            T = human.tree.fk(q)
            np.testing.assert_allclose(P[1:], T[:, :3, 3], atol=1e-5)
            np.testing.assert_allclose(R[1:], T[:, :3, :3], atol=1e-5)
            k = human.tree.index("r_wrist_deviation")  # a link PyBullet numbers differently
            pos, orn, _, _ = body.link_state(k)
            np.testing.assert_allclose(pos, T[k, :3, 3], atol=1e-5)


@pytest.mark.sim
def test_joint_order_must_name_the_urdf_joints(human):
    from assistdress.build import capsule_specs
    from sim.world import World

    with World() as w:
        names = list(human.tree.joint_names)
        names[18] = "l_elbo"
        with pytest.raises(ValueError, match="l_elbo"):
            w.add_kinematic("h", human.urdf(), capsule_specs(human.tree), joint_order=names)
