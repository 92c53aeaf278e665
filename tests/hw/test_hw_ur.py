"""The real ur_rtde clients against the fake UR controller process (fixed ports: serial)."""

from __future__ import annotations

import socket
import threading
import time

import pytest
from hw_helpers import later, once_then, smooth_move

from hw.drivers.base import ConnectTimeout, DriverError
from hw.drivers.ur import URDriver, probe_controller
from hw.emulators.fake_ur import FakeUR
from hw.monitor import MonitorConfig, RunMonitor
from hw.play import play
from hw.safety import SafetyEnvelope

pytestmark = [pytest.mark.hw, pytest.mark.serial]
OFFSETS = [0.3, 0.2, -0.2, 0.1, 0.1, 0.1]


@pytest.fixture
def fake_ur(ur5e):
    ur = FakeUR(ur5e.home)
    try:
        yield ur.start()
    finally:
        ur.close()  # kills the process if it does not stop by itself


@pytest.fixture
def driver(fake_ur, ur5e):
    d = URDriver("127.0.0.1", ur5e.joint_names, hard_watchdog=False)
    try:
        d.connect(3.0)
        yield d
    finally:
        d.close()


def _play(driver, model, duration_s=1.6):
    traj = smooth_move(model, OFFSETS, duration_s=duration_s)
    return play(
        traj, driver, RunMonitor(joint_names=model.joint_names), SafetyEnvelope.from_model(model)
    )


def test_plays_to_completion_through_servoj(fake_ur, driver, ur5e):
    assert driver.rate_hz == 500.0
    report = _play(driver, ur5e)
    assert report.completed, (report.stop_reason, fake_ur.stats()["watchdog_tripped"])
    assert report.tracking_max_rad.max() < 0.02
    assert abs(report.period_mean_s - 0.002) < 2e-4
    stats = fake_ur.stats()
    assert stats["not_found"] == [] and stats["unsupported"] == []
    servoj = [c for _, c in stats["commands"] if c == 11]
    assert len(servoj) >= report.samples_sent
    assert stats["q"] == pytest.approx(list(ur5e.home + OFFSETS), abs=0.01)


def test_movej_runs_to_the_target(fake_ur, driver, ur5e):
    target = list(ur5e.home + [0.2, 0, 0, 0, 0, 0])
    assert driver._rtde_c.moveJ(target, 1.0, 2.0) is True
    assert fake_ur.stats()["q"] == pytest.approx(target, abs=1e-6)


class _CountingControl:
    """Forwards to an RTDEControlInterface and counts the motion commands sent through it."""

    MOTION = frozenset({"servoJ", "moveJ", "moveL", "speedJ", "speedL", "servoL", "servoC"})

    def __init__(self, inner):
        self._inner, self.sent = inner, 0

    def __getattr__(self, name):
        attr = getattr(self._inner, name)
        if name not in self.MOTION:
            return attr

        def counted(*args, **kwargs):
            self.sent += 1
            return attr(*args, **kwargs)

        return counted


def _fault_worker(conn, max_data_age_s: float) -> None:  # runs in a child process
    """Connect, play, report: isolates the test process from ur_rtde's reconnect threads."""
    import numpy as np
    from hw_helpers import smooth_move

    from hw.drivers.ur import URDriver
    from hw.monitor import MonitorConfig, RunMonitor
    from hw.play import play
    from hw.safety import SafetyEnvelope, resample
    from robots import get_robot

    model = get_robot("ur5e")
    traj = smooth_move(model, np.array(OFFSETS), duration_s=1.6)
    envelope = SafetyEnvelope.from_model(model)
    resample(traj, 500.0, envelope)  # warm up the imports so that play starts at once
    d = URDriver("127.0.0.1", model.joint_names, hard_watchdog=False)
    d.connect(3.0)
    d._rtde_c = counting = _CountingControl(d._rtde_c)
    conn.send("connected")
    monitor = RunMonitor(MonitorConfig(max_data_age_s=max_data_age_s), model.joint_names)
    report = play(traj, d, monitor, envelope)
    sent_by_return = counting.sent
    conn.send((report.as_dict(), report.stop_reason.host_time_s if report.stop_reason else None))
    time.sleep(0.3)
    conn.send(counting.sent - sent_by_return)  # motion commands sent after play returned
    d.close()
    conn.send("closed")


@pytest.mark.parametrize(
    ("fault", "value", "kinds"),
    [
        ("protective_stop", None, ("protective_stop",)),
        ("force", 30.0, ("force_limit",)),
        ("freeze", None, ("stale_data",)),
        # A dropped link shows up as "disconnected" or as the servoJ that failed.
        ("drop", None, ("disconnected", "driver_error")),
    ],
)
def test_injected_fault_ends_in_a_safe_stop(fake_ur, fault, value, kinds):
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe()
    # The freeze case checks the default 50 ms staleness limit. The others check their own
    # fault with a 250 ms limit: on a loaded 2-core CI host the emulator process once
    # stalled 101 ms before any fault was injected, and the run stopped as stale instead.
    age = MonitorConfig().max_data_age_s if fault == "freeze" else 0.25
    proc = ctx.Process(target=_fault_worker, args=(child, age), daemon=True)
    proc.start()
    try:
        assert parent.poll(30.0) and parent.recv() == "connected"
        trigger = later(0.5, lambda: fake_ur.inject(fault, value))
        deadline = time.monotonic() + 30.0
        while not parent.poll(0.05) and proc.is_alive() and time.monotonic() < deadline:
            pass
        if not parent.poll(0.0) and not proc.is_alive():
            # A servoJ in flight when the link drops makes ur_rtde reconnect, and its
            # reconnect to a controller that has gone aborts the process (1 run in 6-14
            # here; docs/hw.md): the host dies, it does not hang, and the controller, with
            # every link dropped (and, on a real arm, the RTDE watchdog), moves nothing.
            assert fault == "drop", f"the worker died ({proc.exitcode}) on {fault!r}"
            assert proc.exitcode is not None and proc.exitcode < 0  # a signal: ur_rtde's abort
            assert time.monotonic() - trigger.fired_at < 5.0
            return
        assert parent.poll(0.0), "no report within 30 s"
        report, tripped_at = parent.recv()
        assert not report["completed"]
        assert report["stop_reason"]["kind"] in kinds, report["stop_reason"]
        assert tripped_at - trigger.fired_at < 0.25
        assert report["stop_latency_s"] < 1.0
        assert report["samples_sent"] < report["samples_planned"]
        if fault != "drop":
            # Nothing moves after the stop: the host sends no motion command once play has
            # returned (counted where it is sent: the emulator stamps a command when it gets
            # round to it, which on a loaded host can be after play returned), and the arm
            # the emulator models stands still.
            assert parent.poll(5.0)
            assert parent.recv() == 0
            q0 = fake_ur.stats()["q"]
            time.sleep(0.2)
            assert fake_ur.stats()["q"] == q0
        parent.poll(15.0)
    finally:
        proc.join(5.0)
        if proc.is_alive():
            proc.kill()
            proc.join(2.0)


@pytest.mark.parametrize("fault", ["drop", "protective_stop"])
def test_the_cli_path_reports_a_fault_whatever_ur_rtde_does(fake_ur, ur5e, fault):
    """The driver in its own process (hw.isolated): a report comes back, also on ur_rtde's abort."""
    from functools import partial

    from hw.drivers.ur import dashboard_stop
    from hw.isolated import PlayJob, play_isolated

    traj = smooth_move(ur5e, OFFSETS, duration_s=1.6)
    job = PlayJob(
        partial(URDriver, "127.0.0.1", ur5e.joint_names),
        traj,
        RunMonitor(MonitorConfig(max_data_age_s=0.25), ur5e.joint_names),
        SafetyEnvelope.from_model(ur5e),
    )
    streaming = lambda: any(c == 11 for _, c in fake_ur.stats()["commands"])  # noqa: E731
    trigger = once_then(streaming, 0.3, lambda: fake_ur.inject(fault))
    report = play_isolated(job, emergency_stop=partial(dashboard_stop, "127.0.0.1", 0.5))
    assert trigger.fired_at is not None
    assert not report.completed
    assert 0 < report.samples_sent < report.samples_planned
    kind = report.stop_reason.kind
    if fault == "drop":
        assert kind in ("disconnected", "driver_error", "driver_process_died"), kind
        assert report.stop_reason.host_time_s - trigger.fired_at < 5.0
        if kind == "driver_process_died":  # the dashboard has gone with the links
            assert report.stop.method == "dashboard stop" and not report.stop.confirmed
    else:
        assert kind == "protective_stop"


def test_nothing_listening_fails_fast(ur5e):
    t0 = time.monotonic()
    with pytest.raises(DriverError, match="nothing answers"):
        URDriver("127.0.0.1", ur5e.joint_names, hard_watchdog=False).connect(1.0)
    assert time.monotonic() - t0 < 1.0


def test_a_peer_that_accepts_but_never_answers_times_out():
    """ur_rtde would block forever here, holding the GIL; the probe gives up in time."""
    servers, stop = [], threading.Event()
    for port in (29999, 30004, 30003):
        s = socket.socket()
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))
        s.listen(4)
        servers.append(s)
    try:
        t0 = time.monotonic()
        with pytest.raises(ConnectTimeout, match="sent no welcome line"):
            probe_controller("127.0.0.1", 0.5)
        assert time.monotonic() - t0 < 1.5
    finally:
        stop.set()
        for s in servers:
            s.close()
