"""Playing from a process of its own: a driver that kills its process ends only the run."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from functools import partial

import numpy as np
import pytest
from hw_helpers import smooth_move

from hw.drivers.base import ConnectTimeout, StopOutcome
from hw.drivers.simulated import SimulatedArm
from hw.drivers.ur import dashboard_stop
from hw.isolated import PlayJob, play_isolated
from hw.monitor import RunMonitor
from hw.play import play
from hw.safety import SafetyEnvelope

OFFSETS = [0.3, 0.2, -0.2, 0.1, 0.1, 0.1]


def _die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def _wedge() -> None:
    threading.Event().wait()


class MisbehavingArm(SimulatedArm):
    """On its ``after``-th command, ends its own process by ``SIGKILL`` (as ur_rtde can:
    ``how="die"``) or blocks inside the command forever (``how="wedge"``)."""

    def __init__(self, *args, after: int, how: str, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.after, self.misbehave = after, {"die": _die, "wedge": _wedge}[how]

    def _send(self, q: np.ndarray) -> None:
        if self.commands_sent + 1 >= self.after:
            self.misbehave()
        super()._send(q)


class UnreachableArm(SimulatedArm):
    def connect(self, timeout_s: float = 5.0) -> None:
        raise ConnectTimeout(f"nobody answered in {timeout_s} s")


def _job(ur5e, cls, duration_s=1.0, **kwargs) -> PlayJob:
    traj = smooth_move(ur5e, OFFSETS, duration_s=duration_s)
    make = partial(cls, ur5e.joint_names, ur5e.home, rate_hz=125.0, **kwargs)
    return PlayJob(
        make, traj, RunMonitor(joint_names=ur5e.joint_names), SafetyEnvelope.from_model(ur5e)
    )


class Recorder:
    def __init__(self) -> None:
        self.calls = 0

    def __call__(self) -> StopOutcome:
        self.calls += 1
        return StopOutcome("test stop", True, 0.0, "recorded")


def test_the_childs_report_comes_back(ur5e):
    stop = Recorder()
    seen = []
    report = play_isolated(
        _job(ur5e, SimulatedArm), emergency_stop=stop, on_progress=lambda *a: seen.append(a)
    )
    assert report.completed, report.stop_reason
    assert report.samples_sent == report.samples_planned == 126
    assert report.tracking_max_rad.max() < 0.05
    assert stop.calls == 0
    # progress while it played: (sent, planned), sent never going back
    assert len(seen) > 5 and {p for _, p in seen} == {126}
    sent = [n for n, _ in seen]
    assert sent == sorted(sent) and 0 <= sent[0] < 126 and sent[-1] <= 126


def test_a_driver_that_kills_its_process_ends_in_a_reported_stop(ur5e, tmp_path):
    from hw.report import format_table, write_report

    stop = Recorder()
    report = play_isolated(_job(ur5e, MisbehavingArm, after=40, how="die"), emergency_stop=stop)
    assert not report.completed
    assert report.stop_reason.kind == "driver_process_died"
    assert "SIGKILL" in report.stop_reason.detail
    assert report.samples_sent == 39  # the 40th command never went out
    assert report.samples_planned == 126
    assert stop.calls == 1 and report.stop.method == "test stop"
    assert report.stop_latency_s < 1.0
    # what the CLI writes and prints: the tracking is unknown (null, not NaN, in the JSON)
    paths = write_report(report, tmp_path)
    data = json.loads(open(paths["json"]).read())
    assert data["tracking_max_rad"] == [None] * 6
    assert data["stop_reason"]["kind"] == "driver_process_died"
    assert data["samples_sent"] == 39
    assert os.path.getsize(paths["plot"]) > 1000
    assert "STOPPED: driver_process_died" in format_table(report)


def test_a_wedged_driver_is_killed_after_the_plan_and_its_slack(ur5e):
    stop = Recorder()
    t0 = time.monotonic()
    report = play_isolated(
        _job(ur5e, MisbehavingArm, after=20, how="wedge"), emergency_stop=stop, late_s=1.0
    )
    took = time.monotonic() - t0
    assert report.stop_reason.kind == "driver_process_hung"
    assert report.samples_sent == 19
    assert stop.calls == 1
    assert took < 1.0 + 1.0 + 15.0  # plan + slack + a spawned child's start on a busy host


def test_a_failed_connect_is_raised_in_the_parent(ur5e):
    with pytest.raises(ConnectTimeout, match="nobody answered"):
        play_isolated(_job(ur5e, UnreachableArm))


def test_ctrl_c_stops_the_child_as_a_failed_check_would(ur5e):
    job = _job(ur5e, SimulatedArm, duration_s=6.0)
    stop = Recorder()
    timer = threading.Timer(3.0, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        report = play_isolated(job, emergency_stop=stop)
    finally:
        timer.cancel()
    assert report.stop_reason.kind == "operator_stop"
    assert report.samples_sent < report.samples_planned
    assert report.stop is not None and report.stop.confirmed  # the child's own stop
    assert stop.calls == 0  # no emergency stop: the child stopped the arm itself


def test_cancel_stops_play_and_latches(ur5e):
    arm = SimulatedArm(ur5e.joint_names, ur5e.home, rate_hz=125.0)
    arm.connect()
    traj = smooth_move(ur5e, OFFSETS, duration_s=1.0)
    seen = []
    report = play(
        traj,
        arm,
        RunMonitor(joint_names=ur5e.joint_names),
        SafetyEnvelope.from_model(ur5e),
        progress=lambda sent, planned: seen.append(sent),
        cancel=lambda: len(seen) >= 30,
    )
    assert report.stop_reason.kind == "operator_stop"
    assert report.samples_sent == 30 and seen == list(range(1, 31))
    assert arm.stopped


@pytest.mark.hw
@pytest.mark.serial
def test_dashboard_stop_against_the_fake_controller_and_against_nothing(ur5e):
    from hw.emulators.fake_ur import FakeUR

    with FakeUR(ur5e.home) as _fake:
        outcome = dashboard_stop("127.0.0.1")
    assert outcome.confirmed, outcome
    t0 = time.monotonic()
    outcome = dashboard_stop("127.0.0.1", timeout_s=0.5)  # the fake has gone
    assert not outcome.confirmed and "could not be reached" in outcome.detail
    assert time.monotonic() - t0 < 1.0
