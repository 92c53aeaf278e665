"""The safety envelope: each limit broken in turn is refused; resampling keeps the limits."""

from __future__ import annotations

import numpy as np
import pytest
from hw_helpers import smooth_move

from hw.safety import (
    CartesianLimits,
    KeepOutBox,
    KeepOutSphere,
    SafetyEnvelope,
    SafetyViolation,
    check_trajectory,
    finite_differences,
    resample,
)
from hw.samples import demo_trajectory
from hw.trajectory import Trajectory

pytestmark = pytest.mark.hw


def _traj(model, t, q):
    return Trajectory.from_arrays(model.name, model.joint_names, t, q, source="test.json")


def test_a_gentle_trajectory_passes_with_margins(omx):
    env = SafetyEnvelope.from_model(omx, cartesian=CartesianLimits())
    margins = check_trajectory(demo_trajectory(omx), env)
    assert 0 < margins.velocity < 1 and 0 < margins.acceleration < 1 and 0 < margins.jerk < 1
    assert 0 < margins.tool_speed < 1


def test_finite_differences_of_a_cubic_are_exact():
    t = np.linspace(0, 1, 101)
    q = (t**3)[:, None]
    v, a, j = finite_differences(t, q)
    np.testing.assert_allclose(j, 6.0, rtol=1e-6)


@pytest.mark.parametrize(
    ("quantity", "scale_attr"),
    [("velocity", "max_velocity"), ("acceleration", "max_acceleration"), ("jerk", "max_jerk")],
)
def test_each_dynamic_limit_broken_in_turn(omx, quantity, scale_attr):
    traj = smooth_move(omx, [0.4, 0.25, -0.25, 0.2], duration_s=2.0)
    env = SafetyEnvelope.from_model(omx)
    v, a, j = finite_differences(traj.times, traj.positions)
    peak = {"velocity": v, "acceleration": a, "jerk": j}[quantity][:, 2]
    # Tighten only joint3's limit of this quantity to just under the trajectory's peak.
    limits = {k: getattr(env, k).copy() for k in ("max_velocity", "max_acceleration", "max_jerk")}
    limits[scale_attr][2] = 0.9 * np.abs(peak).max()
    tight = SafetyEnvelope(env.lower, env.upper, joint_names=env.joint_names, **limits)
    with pytest.raises(SafetyViolation) as err:
        check_trajectory(traj, tight)
    e = err.value
    assert e.quantity == quantity and e.joint == "joint3"
    assert e.limit == pytest.approx(limits[scale_attr][2])
    assert f"sample {e.sample}" in str(e) and "'joint3'" in str(e) and quantity in str(e)


def test_position_limit(omx):
    q = np.zeros((3, 4))
    q[1, 3] = omx.upper[3] + 0.01
    traj = Trajectory(omx.name, omx.joint_names, np.array([0.0, 1.0, 2.0]), q, "p.json")
    with pytest.raises(SafetyViolation, match=r"p.json: sample 1 .*joint 'joint4': position"):
        check_trajectory(traj, SafetyEnvelope.from_model(omx))


def test_tool_speed_cap(omx):
    traj = smooth_move(omx, [1.0, 0.0, 0.0, 0.0], duration_s=1.0)  # the tool sweeps fast
    env = SafetyEnvelope.from_model(omx, cartesian=CartesianLimits(tool_speed_max_m_s=0.25))
    with pytest.raises(SafetyViolation) as err:
        check_trajectory(traj, env)
    assert err.value.quantity == "tool_speed" and err.value.limit == 0.25
    # Outside the speed zone the cap does not apply.
    far = KeepOutSphere("person", (5.0, 5.0, 5.0), 0.5)
    check_trajectory(
        traj, SafetyEnvelope.from_model(omx, cartesian=CartesianLimits(speed_zone=far))
    )


def test_tool_speed_cap_applies_to_each_clamp_of_a_hanger(ur5e):
    from robots import get_robot

    hanger = get_robot("ur5e", "hanger")
    # wrist_3 turns 2 rad in 2 s: the tool's centre stays put, the bar's ends (0.25 m out)
    # peak near 0.4 m/s.
    traj = smooth_move(ur5e, [0, 0, 0, 0, 0, 2.0], duration_s=2.0)
    check_trajectory(traj, SafetyEnvelope.from_model(ur5e, cartesian=CartesianLimits()))
    with pytest.raises(SafetyViolation) as err:
        check_trajectory(traj, SafetyEnvelope.from_model(hanger, cartesian=CartesianLimits()))
    assert err.value.quantity == "tool_speed"


@pytest.mark.parametrize("shape", ["sphere", "box"])
def test_keep_out_volume(omx, shape):
    traj = smooth_move(omx, [0.0, 0.4, 0.0, 0.0], duration_s=3.0)
    tool_end = omx.tool_pose(traj.positions[-1])[:3, 3]
    if shape == "sphere":
        vol = KeepOutSphere("head", tuple(tool_end), 0.05)
    else:
        vol = KeepOutBox("head", tuple(tool_end - 0.03), tuple(tool_end + 0.03))
    env = SafetyEnvelope.from_model(omx, cartesian=CartesianLimits(keep_out=(vol,)))
    with pytest.raises(SafetyViolation, match="keep-out volume 'head'") as err:
        check_trajectory(traj, env)
    assert err.value.quantity == "keep_out" and err.value.sample > 0


@pytest.mark.parametrize("rate", [500.0, 125.0, 100.0])
def test_resampling_keeps_limits_and_path(omx, ur5e, rate):
    for model in (omx, ur5e):
        traj = demo_trajectory(model)
        env = SafetyEnvelope.from_model(model, cartesian=CartesianLimits())
        before = check_trajectory(traj, env)
        out = resample(traj, rate, env)
        assert np.allclose(np.diff(out.times), 1.0 / rate)
        assert out.times[-1] == pytest.approx(traj.times[-1])
        np.testing.assert_allclose(out.positions[0], traj.positions[0])
        np.testing.assert_allclose(out.positions[-1], traj.positions[-1], atol=1e-12)
        # The interpolant passes through the original samples.
        idx = np.searchsorted(out.times, traj.times[::10] - 1e-9)
        np.testing.assert_allclose(out.positions[idx], traj.positions[::10], atol=1e-9)
        after = check_trajectory(out, env)
        assert after.velocity <= 1.05 * before.velocity + 1e-9


def test_resampling_that_would_break_a_limit_is_refused(omx):
    # Limits met at the coarse samples; the spline between them accelerates harder.
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    q = np.zeros((5, 4))
    q[:, 0] = [0.0, 0.0, 1.0, 1.0, 1.0]
    traj = _traj(omx, t, q)
    v, a, j = finite_differences(t, q)
    env = SafetyEnvelope.from_model(omx)
    limits = dict(
        max_velocity=np.full(4, np.abs(v).max() * 1.01),
        max_acceleration=np.full(4, np.abs(a).max() * 1.01),
        max_jerk=np.full(4, np.abs(j).max() * 1.01),
    )
    tight = SafetyEnvelope(env.lower, env.upper, joint_names=env.joint_names, **limits)
    check_trajectory(traj, tight)
    with pytest.raises(SafetyViolation, match="after resampling to 100 Hz"):
        resample(traj, 100.0, tight)
