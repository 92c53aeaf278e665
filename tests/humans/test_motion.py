"""Reference motion (pure tier): keyframe splines, clamping, and keyframe tables."""

from __future__ import annotations

import numpy as np
import pytest

from humans import Human, Keyframe, ReferenceMotion, keyframes_from_tables


@pytest.fixture(scope="module")
def human():
    return Human()


@pytest.fixture(scope="module")
def motion(human):
    base = human.standing()
    frames = [
        Keyframe(0.0, {}),
        Keyframe(1.0, {"l_elbow": 1.2, "spine_twist": 0.3}),
        Keyframe(2.5, {"l_elbow": 0.4, "l_shoulder_flexion": 0.8}),
        Keyframe(3.0, {"spine_twist": 0.0}),
    ]
    return ReferenceMotion(human.tree, base, frames)


def test_hits_keyframes_exactly(human, motion):
    tree = human.tree
    base = human.standing()
    expect = {
        0.0: {"l_elbow": base[tree.index("l_elbow")], "spine_twist": 0.0},
        1.0: {"l_elbow": 1.2, "spine_twist": 0.3, "l_shoulder_flexion": 0.0},
        2.5: {"l_elbow": 0.4, "spine_twist": 0.3, "l_shoulder_flexion": 0.8},  # carried over
        3.0: {"l_elbow": 0.4, "spine_twist": 0.0, "l_shoulder_flexion": 0.8},
    }
    for t, joints in expect.items():
        q = motion.at(t)
        for name, value in joints.items():
            assert q[tree.index(name)] == pytest.approx(value, abs=1e-12), (t, name)
    assert motion.duration == 3.0


def test_unnamed_joints_keep_the_base_pose(human, motion):
    base = human.standing()
    moved = human.tree.indices(["l_elbow", "spine_twist", "l_shoulder_flexion"])
    keep = np.setdiff1d(np.arange(human.tree.n), moved)
    for t in np.linspace(-1.0, 4.0, 23):
        np.testing.assert_array_equal(motion.at(t)[keep], base[keep])


def test_zero_velocity_at_the_ends_and_held_outside(motion):
    eps = 1e-4
    assert np.abs(motion.velocity(0.0 + eps)).max() < 1e-2
    assert np.abs(motion.velocity(3.0 - eps)).max() < 1e-2
    np.testing.assert_array_equal(motion.velocity(-1.0), 0.0)
    np.testing.assert_array_equal(motion.velocity(5.0), 0.0)
    np.testing.assert_array_equal(motion.at(-1.0), motion.at(0.0))
    np.testing.assert_array_equal(motion.at(7.0), motion.at(3.0))
    # Finite differences agree: the pose barely moves right after the start.
    d = np.abs(motion.at(0.01) - motion.at(0.0)).max()
    assert d < 1e-3
    # ... while in the middle of a segment it moves at a real speed.
    assert np.abs(motion.velocity(0.5)).max() > 0.5


def test_velocity_is_the_derivative_of_the_pose(motion):
    h = 1e-5
    for t in (0.3, 0.99, 1.7, 2.8):
        fd = (motion.at(t + h) - motion.at(t - h)) / (2 * h)
        np.testing.assert_allclose(motion.velocity(t), fd, atol=1e-5)


def test_smooth_through_interior_keyframes(motion):
    """C2 at the interior keyframes: velocity and acceleration continuous across them."""
    h = 1e-6
    for tk in (1.0, 2.5):
        v_before, v_after = motion.velocity(tk - h), motion.velocity(tk + h)
        np.testing.assert_allclose(v_before, v_after, atol=1e-4)
        a_before = (motion.velocity(tk - h) - motion.velocity(tk - 1e-3)) / (1e-3 - h)
        a_after = (motion.velocity(tk + 1e-3) - motion.velocity(tk + h)) / (1e-3 - h)
        np.testing.assert_allclose(a_before, a_after, atol=0.05)
    # No corner anywhere: second differences of the sampled pose stay small.
    t = np.linspace(0.0, 3.0, 3001)
    q = np.array([motion.at(x) for x in t])
    second = np.abs(np.diff(q, 2, axis=0)).max()
    assert second < 50 * (t[1] - t[0]) ** 2


def test_clamped_to_the_joint_limits(human):
    tree = human.tree
    i = tree.index("l_elbow")
    upper = tree.upper[i]
    frames = [
        Keyframe(0.0, {"l_elbow": 0.0}),
        Keyframe(1.0, {"l_elbow": upper}),
        Keyframe(2.0, {"l_elbow": upper}),
        Keyframe(3.0, {"l_elbow": 0.0}),
    ]
    m = ReferenceMotion(tree, human.standing(), frames)
    raw = m._curve(1.5)(1.5)[i]
    assert raw > upper + 1e-3  # the spline itself overshoots the limit ...
    t = np.linspace(0, 3, 301)
    values = np.array([m.at(x)[i] for x in t])
    assert values.max() == pytest.approx(upper)  # ... the reference motion does not
    # A keyframe beyond the limits is clamped too.
    m2 = ReferenceMotion(
        tree, human.standing(), [Keyframe(0.0, {"l_elbow": -0.5}), Keyframe(1.0, {})]
    )
    assert m2.at(0.0)[i] == 0.0 == tree.lower[i]
    assert m2.at(0.5)[i] == 0.0


def test_single_keyframe_beyond_limits_is_clamped(human):
    tree = human.tree
    m = ReferenceMotion(tree, human.standing(), [Keyframe(0.0, {"l_elbow": -0.5})])
    assert m.at(0.0)[tree.index("l_elbow")] == tree.lower[tree.index("l_elbow")]


def test_single_keyframe_is_a_constant_pose(human):
    m = ReferenceMotion(human.tree, human.standing(), [Keyframe(2.0, {"r_knee": 0.5})])
    np.testing.assert_array_equal(m.at(0.0), m.at(10.0))
    assert m.at(5.0)[human.tree.index("r_knee")] == 0.5
    np.testing.assert_array_equal(m.velocity(2.0), 0.0)


def test_motion_errors(human):
    with pytest.raises(ValueError, match="at least one keyframe"):
        ReferenceMotion(human.tree, human.standing(), [])
    with pytest.raises(ValueError, match="increase strictly"):
        ReferenceMotion(human.tree, human.standing(), [Keyframe(1.0, {}), Keyframe(1.0, {})])
    with pytest.raises(KeyError, match="unknown joint 'l_elbo'"):
        ReferenceMotion(human.tree, human.standing(), [Keyframe(0.0, {"l_elbo": 1.0})])


# -- keyframe tables (the scenario file's [motion]) ---------------------------------------
def test_tables_convert_degrees_and_metres(human):
    tables = [
        {"time_s": 0},
        {
            "time_s": 1.5,
            "joints_deg": {"l_elbow": 90, "spine_twist": -30.0},
            "joints_m": {"pelvis_tx": 0.25},
        },
    ]
    frames = keyframes_from_tables(tables, human.tree)
    assert [k.time_s for k in frames] == [0.0, 1.5]
    assert frames[0].joints == {}
    assert frames[1].joints["l_elbow"] == pytest.approx(np.pi / 2)
    assert frames[1].joints["spine_twist"] == pytest.approx(-np.pi / 6)
    assert frames[1].joints["pelvis_tx"] == 0.25


def test_table_unknown_joint(human):
    tables = [{"time_s": 0, "joints_deg": {"l_elbw": 10}}]
    with pytest.raises(KeyError, match=r"walk\.toml: keyframes\[0\]\.joints_deg\.l_elbw: unknown"):
        keyframes_from_tables(tables, human.tree, source="walk.toml")


@pytest.mark.parametrize(
    ("key", "joint", "belongs"),
    [("joints_m", "l_elbow", "joints_deg"), ("joints_deg", "pelvis_tz", "joints_m")],
)
def test_table_degrees_metres_mix_up(human, key, joint, belongs):
    tables = [{"time_s": 0}, {"time_s": 1, key: {joint: 0.5}}]
    with pytest.raises(
        ValueError, match=rf"keyframes\[1\]\.{key}\.{joint}: .* belongs in {belongs}"
    ):
        keyframes_from_tables(tables, human.tree, source="m")


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"joints_deg": {}}, r"keyframes\[0\]\.time_s: expected a number"),
        ({"time_s": "soon"}, r"keyframes\[0\]\.time_s: expected a number"),
        ({"time_s": 0, "joint_deg": {}}, r"unknown key\(s\) \['joint_deg'\]"),
        ({"time_s": 0, "joints_deg": {"l_elbow": "bent"}}, r"l_elbow: expected a number"),
        ({"time_s": 0, "joints_deg": {"l_elbow": True}}, r"l_elbow: expected a number"),
    ],
)
def test_table_malformed(human, table, match):
    with pytest.raises(ValueError, match=match):
        keyframes_from_tables([table], human.tree)


def test_rest_to_rest_stops_at_every_keyframe_and_each_move_is_its_own(human):
    """A robot's keyframes: a minimum-jerk move between each pair, at rest at every
    keyframe, so changing a later keyframe leaves the earlier moves as they were."""
    base = human.standing()
    frames = [
        Keyframe(0.0, {}),
        Keyframe(1.0, {"l_elbow": 1.2}),
        Keyframe(3.0, {"l_elbow": 0.4}),
    ]
    m = ReferenceMotion(human.tree, base, frames, rest_to_rest=True)
    e = human.tree.index("l_elbow")
    for t, want in ((0.0, base[e]), (1.0, 1.2), (3.0, 0.4)):
        assert m.at(t)[e] == pytest.approx(want, abs=1e-12)
    for t in (1e-6, 1.0 - 1e-6, 1.0 + 1e-6, 3.0 - 1e-6):
        assert abs(m.velocity(t)[e]) < 1e-3, t  # stopped at each keyframe
    h = 1e-5
    for t in (0.3, 1.5, 2.9):  # the velocity is the pose's derivative
        fd = (m.at(t + h)[e] - m.at(t - h)[e]) / (2 * h)
        assert m.velocity(t)[e] == pytest.approx(fd, abs=1e-5)
    assert m.at(0.5)[e] == pytest.approx((base[e] + 1.2) / 2)  # half way at half time
    assert base[e] <= m.at(0.8)[e] <= 1.2  # no overshoot
    later = ReferenceMotion(
        human.tree, base, [*frames[:2], Keyframe(3.0, {"l_elbow": 2.0})], rest_to_rest=True
    )
    for t in np.linspace(0.0, 1.0, 11):
        np.testing.assert_array_equal(later.at(t), m.at(t))
    spline = ReferenceMotion(human.tree, base, frames)
    spline_later = ReferenceMotion(human.tree, base, [*frames[:2], Keyframe(3.0, {"l_elbow": 2.0})])
    assert not np.allclose(spline.at(0.5), spline_later.at(0.5))  # where a spline couples


def test_local_interpolation_moves_through_keyframes_and_each_stretch_is_its_own(human):
    """``local``: through every keyframe, stopping only where a joint turns back (so no
    overshoot), at rest at the ends, and a later keyframe leaves the stretches two
    keyframes before it as they were (one spline through all of them moves them all)."""
    base = human.standing()
    e = human.tree.index("l_elbow")
    values = [0.2, 1.2, 0.6, 0.5, 0.3]
    frames = [Keyframe(float(i), {"l_elbow": v}) for i, v in enumerate(values)]
    m = ReferenceMotion(human.tree, base, frames, local=True)
    for i, v in enumerate(values):
        assert m.at(float(i))[e] == pytest.approx(v, abs=1e-12)
    assert m.velocity(0.0)[e] == 0.0 and abs(m.velocity(1e-6)[e]) < 1e-4  # at rest at the start
    assert abs(m.velocity(4.0 - 1e-6)[e]) < 1e-4  # and at the end
    assert abs(m.velocity(3.0)[e]) > 0.1  # it moves on through a keyframe on the way down
    assert m.velocity(1.0)[e] == 0.0  # and stops where the joint turns back (no overshoot)
    h = 1e-5
    for t in (0.3, 1.5, 2.9, 3.6):
        fd = (m.at(t + h)[e] - m.at(t - h)[e]) / (2 * h)
        assert m.velocity(t)[e] == pytest.approx(fd, abs=1e-5)
    for k in range(4):  # shape-preserving: between two keyframes, within their values
        seg = [m.at(t)[e] for t in np.linspace(k, k + 1, 21)]
        lo, hi = sorted(values[k : k + 2])
        assert lo - 1e-12 <= min(seg) and max(seg) <= hi + 1e-12
    later = ReferenceMotion(
        human.tree, base, [*frames[:4], Keyframe(4.0, {"l_elbow": 1.4})], local=True
    )
    for t in np.linspace(0.0, 2.0, 21):
        np.testing.assert_array_equal(later.at(t), m.at(t))
    assert not np.allclose(later.at(3.5), m.at(3.5))
    spline = ReferenceMotion(human.tree, base, frames)
    spline_later = ReferenceMotion(human.tree, base, [*frames[:4], Keyframe(4.0, {"l_elbow": 1.4})])
    assert not np.allclose(spline.at(0.5), spline_later.at(0.5))  # one spline couples them


@pytest.mark.parametrize("local", [False, True])
def test_a_rest_keyframe_stops_the_motion_and_cuts_it_from_what_follows(human, local):
    """``rest``: every joint at rest there, and the motion up to it the same whatever the
    keyframes after it, for one spline as for the local cubic; without it they couple."""
    base = human.standing()
    e = human.tree.index("l_elbow")
    frames = [Keyframe(float(i), {"l_elbow": v}) for i, v in enumerate([0.2, 1.2, 0.6])]
    rest = [*frames[:2], Keyframe(2.0, {"l_elbow": 0.6}, rest=True)]
    alone = ReferenceMotion(human.tree, base, rest, local=local)
    for later in (1.4, 0.1):
        longer = ReferenceMotion(
            human.tree, base, [*rest, Keyframe(3.0, {"l_elbow": later})], local=local
        )
        for t in np.linspace(0.0, 2.0, 21):
            np.testing.assert_array_equal(longer.at(t), alone.at(t))
        assert longer.at(3.0)[e] == pytest.approx(later)
        assert abs(longer.velocity(2.0 - 1e-6)[e]) < 1e-4  # stopped at the rest keyframe
        assert abs(longer.velocity(2.0 + 1e-6)[e]) < 1e-4
        assert abs(longer.velocity(2.5)[e]) > 0.1  # and on to the next
        h = 1e-5
        for t in (0.5, 1.7, 2.3):
            fd = (longer.at(t + h)[e] - longer.at(t - h)[e]) / (2 * h)
            assert longer.velocity(t)[e] == pytest.approx(fd, abs=1e-5)
    coupled = [
        ReferenceMotion(human.tree, base, [*frames, Keyframe(3.0, {"l_elbow": v})], local=local)
        for v in (1.4, 0.1)
    ]
    assert not np.allclose(coupled[0].at(1.5), coupled[1].at(1.5))


def test_keyframe_tables_take_rest(human):
    tables = [{"time_s": 0.0}, {"time_s": 1.0, "joints_deg": {"l_elbow": 30}, "rest": True}]
    frames = keyframes_from_tables(tables, human.tree)
    assert [k.rest for k in frames] == [False, True]
    with pytest.raises(ValueError, match=r"keyframes\[1\].rest: expected true or false"):
        keyframes_from_tables([{"time_s": 0.0}, {"time_s": 1.0, "rest": "yes"}], human.tree)
