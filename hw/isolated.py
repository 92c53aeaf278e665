"""Play in a process of its own, so that a driver that ends its process ends only the run.

ur_rtde can abort the process it runs in: when the link drops while a ``servoJ`` is in
flight, its reconnect to a controller that has gone kills the host process by a signal
(docs/hw.md). :func:`play_isolated` runs the driver and :func:`hw.play.play` in a spawned
child; the parent keeps the report, and treats the child's death, or a child that stops
answering, as a stop: it sends the emergency stop it was given (for a UR arm the dashboard's
``stop``, :func:`hw.drivers.ur.dashboard_stop`) and returns a report saying what happened.

Ctrl-C in the parent asks the child to stop the arm as any failed check would (decelerate,
latch, report ``"operator_stop"``); on a second Ctrl-C, or when the child has not reported
``stop_grace_s`` later, it is killed and the emergency stop sent.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hw.drivers.base import ArmDriver, ConnectTimeout, DriverError, StopOutcome
from hw.monitor import RunMonitor, StopReason
from hw.play import PlayRefused, PlayReport, play
from hw.safety import SafetyEnvelope, SafetyViolation, check_trajectory
from hw.trajectory import Trajectory

#: Exceptions the child re-raises in the parent under their own class (by name).
_RERAISED = {cls.__name__: cls for cls in (PlayRefused, ConnectTimeout, DriverError, ValueError)}


@dataclass(frozen=True)
class PlayJob:
    """Everything the child needs; all of it is pickled into the child.

    Attributes:
        make_driver: builds the (unconnected) driver in the child: a class or a
            ``functools.partial``, so that it pickles.
        trajectory, monitor, envelope: as :func:`hw.play.play` takes them (the child plays
            with a copy of ``monitor``: a trip latches there, the report says so).
        connect_timeout_s: passed to ``driver.connect``.
        play_options: extra keyword arguments of :func:`hw.play.play` (``approach``, ...).
    """

    make_driver: Callable[[], ArmDriver]
    trajectory: Trajectory
    monitor: RunMonitor
    envelope: SafetyEnvelope
    connect_timeout_s: float = 5.0
    play_options: dict = field(default_factory=dict)


def _child(job: PlayJob, conn, counts, cancel) -> None:  # runs in the spawned process
    # Ctrl-C reaches the whole process group; the parent turns it into ``cancel``.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    driver = job.make_driver()
    try:
        driver.connect(job.connect_timeout_s)
        conn.send(("connected", driver.rate_hz, time.monotonic()))

        def progress(sent: int, planned: int) -> None:
            counts[0], counts[1] = sent, planned

        report = play(
            job.trajectory,
            driver,
            job.monitor,
            job.envelope,
            progress=progress,
            cancel=cancel.is_set,
            **job.play_options,
        )
        conn.send(("report", report))
    except Exception as exc:  # handed to the parent, which raises it there
        conn.send(("error", type(exc).__name__, str(exc)))
    finally:
        driver.close()


def play_isolated(
    job: PlayJob,
    *,
    emergency_stop: Callable[[], StopOutcome] | None = None,
    stop_grace_s: float = 5.0,
    late_s: float = 30.0,
    on_progress: Callable[[int, int], None] | None = None,
) -> PlayReport:
    """Run ``play`` in a spawned child and return its report, also when the child dies.

    Args:
        job: the driver, trajectory, monitor and envelope.
        emergency_stop: called in the parent when the child dies or is killed; its outcome
            is the report's ``stop``. ``None``: nothing is sent (the controller's own
            watchdog must act).
        stop_grace_s: how long a child asked to stop (Ctrl-C) may take to report.
        late_s: how long past its plan's end a child may run without reporting (connecting
            has ``connect_timeout_s`` plus as long).
        on_progress: called about 20 times a second with (samples sent, samples planned)
            once the child has connected.

    Returns:
        The child's report; or, when the child died without one, a report with
        ``stop_reason.kind`` ``"driver_process_died"`` (or ``"driver_process_hung"`` when it
        had to be killed), the samples it had sent, and the emergency stop's outcome.

    Raises:
        PlayRefused, ConnectTimeout, DriverError, ValueError: raised in the child before
            the run (nothing sent), re-raised here; another exception type arrives as
            :class:`DriverError` naming it.
    """
    ctx = mp.get_context("spawn")
    reader, writer = ctx.Pipe(duplex=False)
    counts = ctx.Array("i", 2, lock=False)  # samples sent, samples planned (the child's plan)
    cancel = ctx.Event()
    proc = ctx.Process(target=_child, args=(job, writer, counts, cancel), daemon=True)
    interrupts: list[float] = []
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGINT, lambda *_: interrupts.append(time.monotonic()))
    try:
        proc.start()
        writer.close()  # the child holds the only writer: EOF on the reader means it is gone
        message, rate_hz, started = _wait(
            job, reader, proc, cancel, interrupts, stop_grace_s, late_s, counts, on_progress
        )
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    if message is None or message == "overdue":
        return _died_report(
            job, proc, message == "overdue", counts, rate_hz, started, emergency_stop
        )
    if message[0] == "report":
        proc.join(15.0)  # driver.close() is bounded; a wedged close is not the run's fault
        if proc.is_alive():
            proc.kill()
        return message[1]
    if message[0] == "error":
        proc.join(15.0)
        if proc.is_alive():
            proc.kill()
        name, text = message[1], message[2]
        if name == SafetyViolation.__name__:
            raise PlayRefused(f"the safety envelope refused the run: {text}")
        cls = _RERAISED.get(name)
        raise cls(text) if cls is not None else DriverError(f"{name}: {text}")
    raise AssertionError(f"unexpected message from the driver process: {message[0]!r}")


def _wait(job, reader, proc, cancel, interrupts, stop_grace_s, late_s, counts, on_progress):
    """Wait for the child's report or error: ``None`` if it died, ``"overdue"`` if it is late
    or was interrupted twice. The plan's length comes from the child (``counts[1]``): the
    parent does not resample the trajectory again while the child streams."""
    deadline = time.monotonic() + job.connect_timeout_s + late_s
    rate_hz, started, planned = 0.0, time.monotonic(), 0
    while True:
        if interrupts and not cancel.is_set():
            cancel.set()  # the child decelerates and reports an operator stop
            deadline = min(deadline, interrupts[0] + stop_grace_s)
        if rate_hz and counts[1] != planned:  # the plan is known: its end, then the slack
            planned = counts[1]
            deadline = started + planned / rate_hz + late_s
            if cancel.is_set():
                deadline = min(deadline, interrupts[0] + stop_grace_s)
        if len(interrupts) > 1 or time.monotonic() > deadline:
            return "overdue", rate_hz, started
        if on_progress is not None and planned:
            on_progress(counts[0], planned)
        try:
            if not reader.poll(0.05):
                if not proc.is_alive() and not reader.poll(0.0):
                    return None, rate_hz, started
                continue
            message = reader.recv()
        except (EOFError, OSError):
            return None, rate_hz, started
        if message[0] != "connected":
            return message, rate_hz, started
        rate_hz, started = message[1], message[2]


def _signal_name(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return str(number)


def _died_report(job, proc, overdue: bool, counts, rate_hz, started, emergency_stop) -> PlayReport:
    """Stop the arm from here, end the child if it is still there, and say what happened."""
    detected = time.monotonic()
    if overdue:
        proc.kill()  # before the stop, so that it cannot send anything after it
    if emergency_stop is None:
        outcome = StopOutcome("none", False, 0.0, "no emergency stop was given for this driver")
    else:
        t0 = time.monotonic()
        try:
            outcome = emergency_stop()
        except Exception as exc:  # a stop reports, never raises
            outcome = StopOutcome(
                "failed", False, time.monotonic() - t0, f"{type(exc).__name__}: {exc}"
            )
    stopped = time.monotonic()
    n_sent, planned = counts[0], counts[1]
    # The pipe reads EOF while the kernel is still tearing the child down (an abort writes
    # its core first): give a child that is going a moment before calling it hung.
    proc.join(2.0)
    if proc.is_alive():
        overdue = True
        proc.kill()
        proc.join(5.0)
    code = proc.exitcode
    if overdue:
        kind = "driver_process_hung"
        detail = f"the driver process stopped answering after {n_sent} samples and was killed"
    else:
        how = f"by signal {_signal_name(-code)}" if code and code < 0 else f"with exit code {code}"
        kind = "driver_process_died"
        detail = (
            f"the driver process ended {how} after {n_sent} samples, without a report "
            "(ur_rtde aborts its process when a link drops mid-command; the connect watchdog "
            "ends one stuck in a ur_rtde constructor: docs/hw.md)"
        )
    names = job.trajectory.joint_names
    unmeasured = np.full(len(names), np.nan)  # the per-cycle log died with the child
    return PlayReport(
        robot=job.trajectory.robot,
        joint_names=names,
        completed=False,
        rate_hz=rate_hz,
        samples_planned=planned,
        samples_sent=n_sent,
        margins=check_trajectory(job.trajectory, job.envelope),  # checked before it ran
        stop_reason=StopReason(kind, detail, n_sent, detected),
        stop=outcome,
        stop_latency_s=stopped - detected,
        tracking_max_rad=unmeasured,
        tracking_rms_rad=unmeasured,
        elapsed_s=detected - started,
        log_commanded=np.zeros((0, len(names))),
        log_measured=np.zeros((0, len(names))),
    )
