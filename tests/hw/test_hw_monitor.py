"""The run monitor's checks and latches, and the play loop, on the pure-numpy SimulatedArm."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hw_helpers import later, smooth_move

from hw.drivers.base import ArmState, DriverStopped
from hw.drivers.simulated import SimulatedArm
from hw.monitor import MonitorConfig, RunMonitor
from hw.play import PlayRefused, play
from hw.safety import SafetyEnvelope, SafetyViolation

pytestmark = pytest.mark.hw


def _state(**kw):
    base = dict(q=np.zeros(4), timestamp_s=1.0, received_s=0.0)
    base.update(kw)
    return ArmState(**base)


@pytest.mark.parametrize(
    ("state", "commanded", "kind"),
    [
        (_state(connected=False), None, "disconnected"),
        (_state(protective_stop=True), None, "protective_stop"),
        (_state(faults=("servo 12: overload",)), None, "hardware_fault"),
        (_state(tool_force_n=26.0), None, "force_limit"),
        (_state(), np.array([0, 0, 0.2, 0]), "tracking_error"),
    ],
)
def test_each_check_trips_and_latches(state, commanded, kind):
    mon = RunMonitor(MonitorConfig(tracking_grace_cycles=0), joint_names=("a", "b", "c", "d"))
    assert mon.check(_state(), None, 0.0) is None
    reason = mon.check(state, commanded, 0.001)
    assert reason is not None and reason.kind == kind
    # Latched: a good state does not clear it.
    assert mon.check(_state(timestamp_s=2.0), None, 0.002) is reason
    with pytest.raises(ValueError):
        mon.reset(confirm=False)
    mon.reset(confirm=True)
    assert mon.tripped is None


def test_frozen_clock_trips_stale_data():
    mon = RunMonitor(MonitorConfig(max_data_age_s=0.05))
    assert mon.check(_state(timestamp_s=5.0), None, 0.0) is None
    assert mon.check(_state(timestamp_s=5.0), None, 0.04) is None
    reason = mon.check(_state(timestamp_s=5.0), None, 0.06)
    assert reason.kind == "stale_data" and "frozen" in reason.detail


def test_force_limit_must_stay_below_35_newtons():
    with pytest.raises(ValueError, match="force_limit_n"):
        MonitorConfig(force_limit_n=40.0)


def _arm(model, **kw):
    arm = SimulatedArm(model.joint_names, model.home, rate_hz=100.0, **kw)
    arm.connect()
    return arm


def test_play_completes_on_simulated_arm(omx):
    arm = _arm(omx)
    traj = smooth_move(omx, [0.3, 0.2, -0.2, 0.1], duration_s=1.0)
    report = play(traj, arm, RunMonitor(), SafetyEnvelope.from_model(omx), settle_s=0.1)
    assert report.completed and report.stop_reason is None
    assert report.samples_sent == report.samples_planned == 101
    assert report.tracking_max_rad.max() < 0.02
    assert abs(report.period_mean_s - 0.01) < 0.002


@pytest.mark.parametrize(
    ("fault", "kind"),
    [
        ("frozen", "stale_data"),
        ("connected", "disconnected"),
        ("protective_stop", "protective_stop"),
        ("faults", "hardware_fault"),
        ("tool_force_n", "force_limit"),
    ],
)
def test_injected_fault_stops_and_nothing_moves_after(omx, fault, kind):
    arm = _arm(omx)
    value = {
        "frozen": True,
        "connected": False,
        "protective_stop": True,
        "faults": ("servo 13: overload",),
        "tool_force_n": 30.0,
    }[fault]
    trigger = later(0.4, lambda: setattr(arm, fault, value))
    traj = smooth_move(omx, [0.3, 0.2, -0.2, 0.1], duration_s=1.5)
    report = play(traj, arm, RunMonitor(), SafetyEnvelope.from_model(omx))
    done = time.monotonic()
    assert not report.completed and report.stop_reason.kind == kind
    assert report.stop_reason.host_time_s - trigger.fired_at < 0.1
    assert report.samples_sent < report.samples_planned
    assert not [t for t, _ in arm.targets_received if t > report.stop_reason.host_time_s]
    with pytest.raises(DriverStopped):
        arm.send_joint_target(omx.home)
    assert not [t for t, _ in arm.targets_received if t > done]


def test_nothing_resumes_without_explicit_rearm(omx):
    arm = _arm(omx)
    mon = RunMonitor()
    arm.tool_force_n = 30.0
    traj = smooth_move(omx, [0.1, 0.0, 0.0, 0.0], duration_s=0.5)
    env = SafetyEnvelope.from_model(omx)
    with pytest.raises(PlayRefused, match="force_limit"):
        play(traj, arm, mon, env)
    arm.tool_force_n = 0.0
    with pytest.raises(PlayRefused, match="monitor is still tripped"):
        play(traj, arm, mon, env)
    mon.reset(confirm=True)
    with pytest.raises(PlayRefused, match="driver was stopped"):
        play(traj, arm, mon, env)
    arm.rearm(confirm=True)
    assert play(traj, arm, mon, env, settle_s=0.0).completed


def test_refused_before_anything_moves(omx):
    arm = _arm(omx)
    env = SafetyEnvelope.from_model(omx, dynamic_scale=0.01)
    with pytest.raises(SafetyViolation):
        play(smooth_move(omx, [0.3, 0.2, -0.2, 0.1], duration_s=1.0), arm, RunMonitor(), env)
    assert arm.targets_received == []


def test_start_pose_must_match_or_approach(omx):
    arm = SimulatedArm(omx.joint_names, omx.home + 0.2, rate_hz=100.0)
    arm.connect()
    traj = smooth_move(omx, [0.1, 0.0, 0.0, 0.0], duration_s=0.5)
    env = SafetyEnvelope.from_model(omx)
    with pytest.raises(PlayRefused, match="from the first sample"):
        play(traj, arm, RunMonitor(), env)
    assert arm.targets_received == []
    report = play(traj, arm, RunMonitor(), env, approach=True, settle_s=0.05)
    assert report.completed and report.samples_planned > traj.n_samples
