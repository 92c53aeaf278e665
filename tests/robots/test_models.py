"""Robot models against their data sheets (per-model tier), Jacobians against finite
differences (pure tier), and the URDFs in PyBullet (sim tier)."""

from __future__ import annotations

import numpy as np
import pytest

from humans import Human
from robots import get_robot, robot_names
from robots.kinematics import rot_axis, transform
from robots.models import HANGER_PAD_HALF_LENGTH_M, HANGER_PAD_RADIUS_M, HANGER_WIDTH_M

# Universal Robots' published UR5e DH table (standard DH, m and rad).
UR5E_D = [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996]
UR5E_A = [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0]
UR5E_ALPHA = [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]


def ur5e_flange_dh(q):
    """The flange pose by the textbook product of Rz(q) Tz(d) Tx(a) Rx(alpha)."""
    T = np.eye(4)
    for qi, d, a, al in zip(q, UR5E_D, UR5E_A, UR5E_ALPHA, strict=True):
        T = (
            T
            @ transform(rot_axis(np.array([0.0, 0, 1]), qi))
            @ transform(None, (a, 0, d))
            @ transform(rot_axis(np.array([1.0, 0, 0]), al))
        )
    return T


@pytest.fixture(scope="module")
def ur5e():
    return get_robot("ur5e")


@pytest.fixture(scope="module")
def omx():
    return get_robot("open-manipulator-x")


def test_registry():
    assert set(robot_names()) == {"ur5e", "open-manipulator-x"}
    with pytest.raises(KeyError, match="unknown robot 'ur3'.*ur5e"):
        get_robot("ur3")


# -- UR5e ---------------------------------------------------------------------------------
def test_ur5e_zero_pose_flange_matches_published_values(ur5e):
    tool_length = ur5e.tool_offset[2, 3] - UR5E_D[5]
    assert tool_length == pytest.approx(0.15)
    T = ur5e.tool_pose(np.zeros(6))
    # Flange at (a2 + a3, -(d4 + d6), d1 - d5) = (-0.8172, -0.2329, 0.0628), its z axis
    # along -y; the modelled tool extends the flange by tool_length along that axis.
    np.testing.assert_allclose(T[:3, 2], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [-0.8172, -0.2329 - tool_length, 0.0628], atol=1e-9)
    flange = T @ transform(None, (0, 0, -tool_length))
    np.testing.assert_allclose(flange[:3, 3], [-0.8172, -0.2329, 0.0628], atol=1e-9)


def test_ur5e_home_pose(ur5e):
    np.testing.assert_allclose(ur5e.home, np.radians([0, -90, 90, -90, -90, 0]))
    T = ur5e.tool_pose(ur5e.home) @ transform(None, (0, 0, -0.15))
    # Upper arm straight up, forearm back along -x, tool pointing at the floor.
    expect = [UR5E_A[2] - UR5E_D[4], -UR5E_D[3], UR5E_D[0] - UR5E_A[1] - UR5E_D[5]]
    np.testing.assert_allclose(T[:3, 3], expect, atol=1e-9)
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-12)


def test_ur5e_fk_matches_textbook_dh(ur5e):
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        flange = ur5e.tool_pose(q) @ transform(None, (0, 0, -0.15))
        np.testing.assert_allclose(flange, ur5e_flange_dh(q), atol=1e-9)


def test_ur5e_data_sheet(ur5e):
    assert ur5e.joint_names == (
        "shoulder_pan",
        "shoulder_lift",
        "elbow",
        "wrist_1",
        "wrist_2",
        "wrist_3",
    )
    np.testing.assert_allclose(ur5e.lower, -2 * np.pi)  # +-360 deg on every joint
    np.testing.assert_allclose(ur5e.upper, 2 * np.pi)
    np.testing.assert_allclose(ur5e.max_velocity, np.pi)  # 180 deg/s on every joint
    assert ur5e.reach_m == 0.85 and ur5e.payload_kg == 5.0
    assert ur5e.controller_rate_hz == 500.0
    # The data sheet's 850 mm reach: the stretched-out flange's distance from the base axis.
    flange = ur5e.tool_pose(np.zeros(6)) @ transform(None, (0, 0, -0.15))
    assert np.linalg.norm(flange[:2, 3]) == pytest.approx(0.85, abs=0.001)


def test_ur5e_home_is_collision_free(ur5e):
    pairs = ur5e.tree.collision_pairs(ur5e.home)
    assert len(pairs) > 0
    assert ur5e.tree.penetration(ur5e.home, pairs) <= 0.0
    folded = ur5e.home.copy()
    folded[2] = np.radians(170)  # the forearm folded back into the upper arm
    assert ur5e.tree.penetration(folded, pairs) > 0.0


def test_ur5e_hanger_holds_cloth_at_both_ends_of_its_bar(ur5e):
    hanger = get_robot("ur5e", "hanger")
    assert hanger.tool == "hanger" and ur5e.tool == "gripper"
    assert [n for n, _ in hanger.grip_points] == ["tool", "left_clamp", "right_clamp"]
    assert [n for n, _ in ur5e.grip_points] == ["tool"]
    q = ur5e.home + np.radians([10, -20, 30, -10, 20, 45])
    tool, left, right = hanger.grip_point_positions(q)
    T = hanger.tool_pose(q)
    np.testing.assert_allclose(tool, T[:3, 3])
    np.testing.assert_allclose(np.linalg.norm(left - right), HANGER_WIDTH_M)
    np.testing.assert_allclose(left - tool, T[:3, 1] * HANGER_WIDTH_M / 2, atol=1e-12)
    # The same arm, the bar in its collision spheres (cloth and people collide with it).
    np.testing.assert_allclose(hanger.tool_pose(q), ur5e.tool_pose(q))
    assert hanger.tree.sphere_centers(hanger.tree.fk(q)).shape[0] > (
        ur5e.tree.sphere_centers(ur5e.tree.fk(q)).shape[0] + 20
    )
    reach = np.linalg.norm(hanger.tree.sphere_centers(hanger.tree.fk(q)) - right, axis=1).min()
    assert reach < 0.02  # a sphere sits on the clamp
    pairs = hanger.tree.collision_pairs(hanger.home)
    assert hanger.tree.penetration(hanger.home, pairs) <= 0.0


def test_each_hanger_clip_has_a_pad_for_the_cloth_and_for_planning():
    hanger = get_robot("ur5e", "hanger")
    q = hanger.home + np.radians([10, -20, 30, -10, 20, 45])
    T = hanger.tool_pose(q)
    link = hanger.tree.links[hanger.tool_link]
    Tl = hanger.tree.fk(q)[hanger.tool_link]

    def world(p):
        return Tl[:3, :3] @ np.asarray(p) + Tl[:3, 3]

    pads = [c for c in link.capsules if c.radius == HANGER_PAD_RADIUS_M]
    assert len(pads) == 2
    centers = hanger.tree.sphere_centers(hanger.tree.fk(q))
    radii = hanger.tree.sphere_radius
    clamps = hanger.grip_point_positions(q)[1:]  # left (+y), right
    for clamp, pad in zip(clamps, sorted(pads, key=lambda c: -c.a[1]), strict=True):
        a, b = world(pad.a), world(pad.b)
        # centred on the clip's grip point, along the bar
        np.testing.assert_allclose((a + b) / 2, clamp, atol=1e-12)
        np.testing.assert_allclose(np.abs((b - a) @ T[:3, 1]), 2 * HANGER_PAD_HALF_LENGTH_M)
        # and planning sees it: pad-sized spheres cover it from end to end
        on_pad = (radii == HANGER_PAD_RADIUS_M) & (
            np.linalg.norm(np.cross(centers - a, b - a), axis=1) < 1e-9
        )
        ends = np.linalg.norm(centers[on_pad][:, None] - np.stack([a, b]), axis=2).min(axis=0)
        assert on_pad.sum() >= 5 and ends.max() < 1e-9


def test_unknown_tool():
    with pytest.raises(KeyError, match="unknown tool 'mop' for ur5e.*gripper, hanger"):
        get_robot("ur5e", "mop")
    with pytest.raises(KeyError, match="unknown tool 'bar' for open-manipulator-x"):
        get_robot("open-manipulator-x", "bar")
    assert get_robot("open-manipulator-x", "gripper").tool == "gripper"
    # The small arm's hanger lies along its pitch axes: level whatever the pitch joints do.
    omx = get_robot("open-manipulator-x", "hanger")
    assert omx.tool_mass_kg > 0
    for q in ([0.3, 0.2, -0.4, 0.5], [-0.5, -0.6, 0.8, -0.2]):
        _, left, right = omx.grip_point_positions(np.array(q))
        assert abs(left[2] - right[2]) < 1e-12


# -- OpenMANIPULATOR-X --------------------------------------------------------------------
def test_omx_zero_pose(omx):
    # Offsets along x: 0.012 + 0.024 + 0.124 + 0.126; along z: 0.017 + 0.0595 + 0.128.
    T = omx.tool_pose(np.zeros(4))
    np.testing.assert_allclose(T[:3, 3], [0.286, 0.0, 0.2045], atol=1e-9)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)


def test_omx_reach(omx):
    rng = np.random.default_rng(1)
    q = rng.uniform(omx.lower, omx.upper, (20000, 4))
    tips = np.array([omx.tool_pose(x)[:3, 3] for x in q])
    reach = np.linalg.norm(tips[:, :2], axis=1).max()
    assert omx.reach_m == 0.38
    assert reach == pytest.approx(0.38, abs=0.01)


def test_omx_data_sheet(omx):
    assert omx.joint_names == ("joint1", "joint2", "joint3", "joint4")
    assert omx.servo_ids == (11, 12, 13, 14)
    np.testing.assert_allclose(omx.lower / np.pi, [-0.9, -0.57, -0.3, -0.57])
    np.testing.assert_allclose(omx.upper / np.pi, [0.9, 0.5, 0.44, 0.65])
    # XM430-W350-T: 46 rev/min without load at 12 V, derated to 80%.
    np.testing.assert_allclose(omx.max_velocity, 0.8 * 46 * 2 * np.pi / 60)
    assert omx.payload_kg == 0.5


# -- Jacobians ----------------------------------------------------------------------------
def _trees():
    h = Human()
    ur, omx = get_robot("ur5e"), get_robot("open-manipulator-x")
    q_h = h.pose(
        {
            "pelvis_tx": 0.2,
            "pelvis_tz": 0.9,
            "pelvis_rz": 0.3,
            "spine_twist": 0.2,
            "l_shoulder_flexion": 0.7,
            "l_shoulder_abduction": 0.4,
            "l_elbow": 1.1,
            "l_forearm_twist": 0.5,
            "l_wrist_flexion": 0.3,
            "r_knee": 0.6,
        }
    )
    base = transform(rot_axis(np.array([0, 0, 1.0]), 0.4), (0.3, -0.2, 0.5))
    return [
        (
            "human",
            h.tree,
            q_h,
            None,
            [
                h.tree.index("l_wrist_deviation"),
                h.tree.index("r_ankle_inversion"),
                h.tree.index("head_flexion"),
            ],
        ),
        ("ur5e", ur.tree, np.array([0.3, -1.2, 1.4, -0.6, -1.3, 0.8]), base, [2, 5]),
        ("omx", omx.tree, np.array([0.4, -0.3, 0.5, 0.2]), None, [1, 3]),
    ]


@pytest.mark.parametrize(
    ("name", "tree", "q", "base", "links"), _trees(), ids=lambda x: x if isinstance(x, str) else ""
)
def test_point_jacobian_matches_finite_differences(name, tree, q, base, links):
    offset = np.array([0.03, -0.02, 0.05])
    T = tree.fk(q, base)
    eps = 1e-6
    for link in links:
        point = T[link, :3, :3] @ offset + T[link, :3, 3]
        J = tree.point_jacobian(T, link, point)
        fd = np.zeros_like(J)
        for j in range(tree.n):
            dq = np.zeros(tree.n)
            dq[j] = eps
            Tp, Tm = tree.fk(q + dq, base), tree.fk(q - dq, base)
            pp = Tp[link, :3, :3] @ offset + Tp[link, :3, 3]
            pm = Tm[link, :3, :3] @ offset + Tm[link, :3, 3]
            fd[:, j] = (pp - pm) / (2 * eps)
        np.testing.assert_allclose(J, fd, atol=1e-7, err_msg=f"{name} link {link}")
        assert np.abs(J).max() > 0.01  # not trivially zero


@pytest.mark.parametrize(
    ("name", "tree", "q", "base", "links"), _trees(), ids=lambda x: x if isinstance(x, str) else ""
)
def test_axis_and_sphere_jacobians_match_finite_differences(name, tree, q, base, links):
    eps = 1e-6
    d_local = np.array([0.0, 0.6, 0.8])
    T = tree.fk(q, base)
    c = tree.sphere_centers(T)
    Js = tree.sphere_jacobians(T, c)
    assert Js.shape == (len(c), 3, tree.n)
    Ja = [tree.axis_jacobian(T, link, d_local) for link in links]
    fd_s = np.zeros_like(Js)
    fd_a = [np.zeros((3, tree.n)) for _ in links]
    for j in range(tree.n):
        dq = np.zeros(tree.n)
        dq[j] = eps
        Tp, Tm = tree.fk(q + dq, base), tree.fk(q - dq, base)
        fd_s[:, :, j] = (tree.sphere_centers(Tp) - tree.sphere_centers(Tm)) / (2 * eps)
        for k, link in enumerate(links):
            fd_a[k][:, j] = (Tp[link, :3, :3] @ d_local - Tm[link, :3, :3] @ d_local) / (2 * eps)
    np.testing.assert_allclose(Js, fd_s, atol=1e-7)
    for J, fd in zip(Ja, fd_a, strict=True):
        np.testing.assert_allclose(J, fd, atol=1e-7)


# -- URDFs in PyBullet (sim tier) ---------------------------------------------------------
@pytest.mark.sim
@pytest.mark.parametrize("robot_name", ["ur5e", "open-manipulator-x"])
def test_urdf_link_frames_match_fk(robot_name):
    import pybullet as pb

    from assistdress.build import capsule_specs
    from sim.world import World

    robot = get_robot(robot_name)
    yaw, pos = 0.7, (0.4, -0.3, 0.75)
    base = transform(rot_axis(np.array([0, 0, 1.0]), yaw), pos)
    rng = np.random.default_rng(2)
    with World() as w:
        body = w.add_kinematic(robot_name, robot.urdf, capsule_specs(robot.tree), pos, yaw)
        assert body.joint_names == robot.joint_names
        for j, link in enumerate(robot.tree.links):
            info = pb.getJointInfo(body.uid, j, physicsClientId=w.client)
            assert info[2] == pb.JOINT_REVOLUTE
            assert (info[8], info[9]) == pytest.approx((link.lower, link.upper), abs=1e-5)
            assert info[11] == pytest.approx(link.max_velocity, abs=1e-3)
        for _ in range(5):
            q = rng.uniform(robot.lower, robot.upper)
            body.set_state(q)
            P, R = body.link_poses()
            T = robot.tree.fk(q, base)
            np.testing.assert_allclose(P[0], pos, atol=1e-9)
            np.testing.assert_allclose(P[1:], T[:, :3, 3], atol=1e-5)
            np.testing.assert_allclose(R[1:], T[:, :3, :3], atol=1e-5)
            # The simulator's capsules sit where the model's link_points say.
            a, b, _ = body.world_capsules()
            ends = np.concatenate([np.stack([a[1:], b[1:]], axis=1).reshape(-1, 3)])
            np.testing.assert_allclose(ends, robot.link_points(q, base)[:-1], atol=1e-5)
