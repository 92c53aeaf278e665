"""Play a trajectory on an arm at the controller's rate, under the run monitor."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hw.drivers.base import ArmDriver, ArmState, StopOutcome
from hw.monitor import RunMonitor, StopReason
from hw.safety import LimitMargins, SafetyEnvelope, check_trajectory, min_jerk_segment, resample
from hw.trajectory import Trajectory


class PlayRefused(RuntimeError):
    """Play refused to start; nothing was sent to the arm."""


@dataclass
class PlayReport:
    """What happened during one :func:`play`.

    Attributes:
        completed: every sample was sent and the monitor never tripped.
        stop_reason: why the run stopped early (``None`` if it completed).
        stop: what the driver's stop did (``None`` if no stop was needed).
        stop_latency_s: from the failed check to the end of ``stop()``.
        samples_planned, samples_sent: resampled samples, and those sent.
        rate_hz: the controller rate used.
        tracking_max_rad, tracking_rms_rad: per-joint |commanded - measured| statistics.
        period_mean_s, period_jitter_s, late_cycles: loop timing (jitter = standard deviation
            of the cycle period; late = a cycle that started more than half a period late).
        margins: peak fractions of each limit used (from the envelope check).
        log_t, log_commanded, log_measured: per-cycle log for plots.
    """

    robot: str
    joint_names: tuple[str, ...]
    completed: bool
    rate_hz: float
    samples_planned: int
    samples_sent: int
    margins: LimitMargins | None
    stop_reason: StopReason | None = None
    stop: StopOutcome | None = None
    stop_latency_s: float | None = None
    tracking_max_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tracking_rms_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    period_mean_s: float = 0.0
    period_jitter_s: float = 0.0
    late_cycles: int = 0
    elapsed_s: float = 0.0
    log_t: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    log_commanded: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    log_measured: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)

    def as_dict(self) -> dict:
        """JSON-ready summary (without the per-cycle log)."""
        reason = self.stop_reason
        return {
            "robot": self.robot,
            "joint_names": list(self.joint_names),
            "completed": self.completed,
            "rate_hz": self.rate_hz,
            "samples_planned": self.samples_planned,
            "samples_sent": self.samples_sent,
            "elapsed_s": self.elapsed_s,
            "stop_reason": None
            if reason is None
            else {"kind": reason.kind, "detail": reason.detail, "cycle": reason.cycle},
            "stop": None
            if self.stop is None
            else {
                "method": self.stop.method,
                "confirmed": self.stop.confirmed,
                "duration_s": self.stop.duration_s,
                "detail": self.stop.detail,
            },
            "stop_latency_s": self.stop_latency_s,
            # None where not measured (a driver process that died took its log with it)
            "tracking_max_rad": [_number(v) for v in self.tracking_max_rad],
            "tracking_rms_rad": [_number(v) for v in self.tracking_rms_rad],
            "period_mean_s": self.period_mean_s,
            "period_jitter_s": self.period_jitter_s,
            "late_cycles": self.late_cycles,
            "margins": None if self.margins is None else self.margins.as_dict(),
        }


def _number(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def _wait_until(deadline: float, clock: Callable[[], float]) -> None:
    """Sleep until ``deadline``, spinning the last half millisecond for timing accuracy."""
    while True:
        left = deadline - clock()
        if left <= 0:
            return
        time.sleep(left - 5e-4) if left > 1e-3 else None


def play(
    trajectory: Trajectory,
    driver: ArmDriver,
    monitor: RunMonitor,
    envelope: SafetyEnvelope,
    *,
    start_tolerance_rad: float = 0.02,
    approach: bool = False,
    settle_s: float = 0.2,
    clock: Callable[[], float] = time.monotonic,
    progress: Callable[[int, int], None] | None = None,
    cancel: Callable[[], bool] | None = None,
) -> PlayReport:
    """Play ``trajectory`` on a connected ``driver`` at its rate, stopping on any failed check.

    Before anything moves: the trajectory is checked against the envelope, resampled to the
    driver's rate and checked again, and the arm must stand within ``start_tolerance_rad``
    of the first sample (or, with ``approach=True``, a slow minimum-jerk move to it is
    prepended and checked too). Each cycle: read the state, run the monitor, send the next
    target, wait for the next period. On a failed check the driver stops at once and the run
    ends; the driver and the monitor stay latched.

    ``progress(samples_sent, samples_planned)`` is called after each sent sample; ``cancel()``, checked each
    cycle, stops the run as a failed check would (``"operator_stop"``: decelerate, latch).

    Raises:
        SafetyViolation: the trajectory breaks the envelope (nothing was sent).
        PlayRefused: the monitor or the driver is latched from an earlier stop, or the arm
            is not at the start pose (nothing was sent).
    """
    if monitor.tripped is not None:
        raise PlayRefused(
            f"the monitor is still tripped ({monitor.tripped.kind}: {monitor.tripped.detail}); "
            "a person must confirm with monitor.reset(confirm=True)"
        )
    if driver.stopped:
        raise PlayRefused("the driver was stopped; a person must confirm with rearm(confirm=True)")
    rate = driver.rate_hz
    check_trajectory(trajectory, envelope)
    plan = resample(trajectory, rate, envelope)
    state = driver.read_state()
    first = monitor.check(state, None, clock())
    if first is not None:
        driver.stop(state)
        raise PlayRefused(f"not starting: {first.kind}: {first.detail}")
    gap = np.abs(state.q - plan.positions[0])
    if gap.max() > start_tolerance_rad:
        if not approach:
            j = int(np.argmax(gap))
            raise PlayRefused(
                f"the arm is {gap[j]:.4f} rad from the first sample at joint "
                f"{plan.joint_names[j]!r} (tolerance {start_tolerance_rad} rad); move it there "
                "first or pass approach=True"
            )
        t_app, q_app = min_jerk_segment(state.q, plan.positions[0], envelope, rate)
        times = np.concatenate([t_app, plan.times[1:] - plan.times[0] + t_app[-1] + 1.0 / rate])
        pos = np.vstack([q_app, plan.positions[1:]])
        plan = Trajectory(plan.robot, plan.joint_names, times, pos, plan.source + " (+approach)")
    margins = check_trajectory(plan, envelope, note="with the approach move")

    n = plan.n_samples
    settle_cycles = int(round(settle_s * rate))
    total = n + settle_cycles
    log_t = np.zeros(total)
    log_cmd = np.zeros((total, len(plan.joint_names)))
    log_meas = np.zeros_like(log_cmd)
    period = 1.0 / rate
    commanded: np.ndarray | None = None
    reason: StopReason | None = None
    outcome: StopOutcome | None = None
    latency: float | None = None
    sent = 0
    rows = 0
    t_start = clock()
    cycle_starts = np.zeros(total)
    last_state: ArmState | None = state
    for k in range(total):
        _wait_until(t_start + k * period, clock)
        now = clock()
        cycle_starts[k] = now
        try:
            last_state = driver.read_state()
            reason = monitor.check(last_state, commanded, clock())
            if reason is None and cancel is not None and cancel():
                reason = monitor.trip("operator_stop", "a stop was asked for (Ctrl-C)", clock())
        except Exception as exc:  # a driver that cannot read is a reason to stop
            reason = monitor.trip("driver_error", f"{type(exc).__name__}: {exc}", clock())
        if reason is not None:
            outcome = driver.stop(last_state)
            latency = clock() - reason.host_time_s
            break
        log_t[rows] = now - t_start
        log_meas[rows] = last_state.q
        target = plan.positions[min(k, n - 1)]
        log_cmd[rows] = target if commanded is None else commanded
        rows += 1
        try:
            # During the settle cycles the final target is held (streamed again), so that
            # controller-side watchdogs keep seeing a live host.
            driver.send_joint_target(target)
        except Exception as exc:
            reason = monitor.trip("driver_error", f"{type(exc).__name__}: {exc}", clock())
            outcome = driver.stop(last_state)
            latency = clock() - reason.host_time_s
            break
        commanded = target
        sent += int(k < n)
        if progress is not None:
            progress(sent, n)
    elapsed = clock() - t_start
    # Pair each measurement with the target sent in the previous cycle.
    err = np.abs(log_cmd[:rows] - log_meas[:rows])
    periods = np.diff(cycle_starts[: max(rows, 1)])
    return PlayReport(
        robot=plan.robot,
        joint_names=plan.joint_names,
        completed=reason is None,
        rate_hz=rate,
        samples_planned=n,
        samples_sent=sent,
        margins=margins,
        stop_reason=reason,
        stop=outcome,
        stop_latency_s=latency,
        tracking_max_rad=err.max(axis=0) if rows else np.zeros(len(plan.joint_names)),
        tracking_rms_rad=np.sqrt((err**2).mean(axis=0))
        if rows
        else np.zeros(len(plan.joint_names)),
        period_mean_s=float(periods.mean()) if periods.size else 0.0,
        period_jitter_s=float(periods.std()) if periods.size else 0.0,
        late_cycles=int(
            np.sum(cycle_starts[:rows] - (t_start + np.arange(rows) * period) > period / 2)
        ),
        elapsed_s=elapsed,
        log_t=log_t[:rows],
        log_commanded=log_cmd[:rows],
        log_measured=log_meas[:rows],
    )
