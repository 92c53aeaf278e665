"""The run monitor: checks every cycle that it is still safe to keep moving.

Each cycle the monitor looks at the latest :class:`~hw.drivers.base.ArmState` and the last
joint target sent, and trips (latching) on the first failed check:

- the link reports itself disconnected;
- the controller clock has not advanced for ``max_data_age_s`` (a frozen stream: ur_rtde
  getters keep returning the last values after a disconnect, without raising);
- tracking error (commanded vs measured) above ``tracking_tolerance_rad`` on any joint;
- a protective, safeguard or emergency stop;
- any hardware fault (e.g. Dynamixel hardware error bits);
- tool force above ``force_limit_n`` (default 25 N, well under the ~35 N at which dressing
  studies stop; UR's own force limit is only a backstop behind this one).

Once tripped it stays tripped: :meth:`RunMonitor.reset` needs ``confirm=True``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hw.drivers.base import ArmState

DEFAULT_FORCE_LIMIT_N = 25.0
MAX_FORCE_LIMIT_N = 35.0


@dataclass(frozen=True)
class MonitorConfig:
    """Thresholds of the run monitor.

    Attributes:
        max_data_age_s: longest time the controller clock may stand still.
        tracking_tolerance_rad: largest allowed |commanded - measured| per joint.
        force_limit_n: largest allowed tool force (must stay below 35 N).
        tracking_grace_cycles: cycles at the start before tracking is checked (the first
            targets are still travelling to the controller).
    """

    max_data_age_s: float = 0.05
    tracking_tolerance_rad: float = 0.08
    force_limit_n: float = DEFAULT_FORCE_LIMIT_N
    tracking_grace_cycles: int = 3

    def __post_init__(self) -> None:
        if not 0 < self.force_limit_n < MAX_FORCE_LIMIT_N:
            raise ValueError(
                f"force_limit_n: expected a limit in (0, {MAX_FORCE_LIMIT_N}) N, "
                f"got {self.force_limit_n}"
            )
        if self.max_data_age_s <= 0 or self.tracking_tolerance_rad <= 0:
            raise ValueError("max_data_age_s and tracking_tolerance_rad must be positive")


@dataclass(frozen=True)
class StopReason:
    """Why the monitor tripped.

    Attributes:
        kind: ``"disconnected"``, ``"stale_data"``, ``"tracking_error"``,
            ``"protective_stop"``, ``"hardware_fault"``, ``"force_limit"``,
            ``"driver_error"`` or ``"operator_stop"``; :func:`hw.isolated.play_isolated`
            adds ``"driver_process_died"`` and ``"driver_process_hung"``.
        detail: a sentence for the report.
        cycle: the cycle at which it tripped.
        host_time_s: host ``time.monotonic()`` when it tripped.
    """

    kind: str
    detail: str
    cycle: int
    host_time_s: float


class RunMonitor:
    """Per-cycle safety checks with a latch (see the module docstring)."""

    def __init__(
        self, config: MonitorConfig | None = None, joint_names: tuple[str, ...] = ()
    ) -> None:
        self.config = config or MonitorConfig()
        self.joint_names = tuple(joint_names)
        self._tripped: StopReason | None = None
        self._cycle = 0
        self._last_stamp: float | None = None
        self._last_stamp_host: float | None = None

    @property
    def tripped(self) -> StopReason | None:
        """The reason the monitor tripped, or ``None``."""
        return self._tripped

    def reset(self, *, confirm: bool) -> None:
        """Clear a trip; ``confirm=True`` records that a person checked the arm and the person."""
        if confirm is not True:
            raise ValueError("reset needs confirm=True: a person must decide to move again")
        self._tripped = None
        self._cycle = 0
        self._last_stamp = None
        self._last_stamp_host = None

    def trip(self, kind: str, detail: str, now_s: float) -> StopReason:
        """Trip from outside the checks (e.g. a driver exception); the first trip wins."""
        if self._tripped is None:
            self._tripped = StopReason(kind, detail, self._cycle, now_s)
        return self._tripped

    def check(
        self, state: ArmState, commanded: np.ndarray | None, now_s: float
    ) -> StopReason | None:
        """Run every check on one cycle's state.

        Args:
            state: the latest reading.
            commanded: the last joint target sent (``None`` before the first).
            now_s: host ``time.monotonic()``.

        Returns:
            ``None`` if all checks pass, else the (latched) :class:`StopReason`.
        """
        if self._tripped is not None:
            return self._tripped
        cfg = self.config
        self._cycle += 1
        reason = self._first_failure(state, commanded, now_s, cfg)
        if reason is not None:
            return self.trip(reason[0], reason[1], now_s)
        return None

    def _first_failure(
        self, state: ArmState, commanded: np.ndarray | None, now_s: float, cfg: MonitorConfig
    ) -> tuple[str, str] | None:
        if not state.connected:
            return "disconnected", "the controller link reports disconnected"
        if state.protective_stop:
            return "protective_stop", "the controller is in a protective/safeguard/emergency stop"
        if state.faults:
            return "hardware_fault", "; ".join(state.faults)
        stamp = float(state.timestamp_s)
        if self._last_stamp is None or stamp > self._last_stamp:
            self._last_stamp, self._last_stamp_host = stamp, now_s
        elif stamp < self._last_stamp:
            return (
                "stale_data",
                f"controller clock went backwards ({self._last_stamp} -> {stamp} s)",
            )
        age = now_s - (self._last_stamp_host if self._last_stamp_host is not None else now_s)
        if age > cfg.max_data_age_s:
            return (
                "stale_data",
                f"controller clock frozen at {stamp:.4f} s for {age * 1e3:.0f} ms "
                f"(limit {cfg.max_data_age_s * 1e3:.0f} ms)",
            )
        if state.tool_force_n is not None and state.tool_force_n > cfg.force_limit_n:
            return (
                "force_limit",
                f"tool force {state.tool_force_n:.1f} N above the limit {cfg.force_limit_n:.1f} N",
            )
        if commanded is not None and self._cycle > cfg.tracking_grace_cycles:
            err = np.abs(np.asarray(commanded) - np.asarray(state.q))
            j = int(np.argmax(err))
            if err[j] > cfg.tracking_tolerance_rad:
                name = self.joint_names[j] if j < len(self.joint_names) else str(j)
                return (
                    "tracking_error",
                    f"joint {name!r}: |commanded - measured| = {err[j]:.4f} rad above "
                    f"{cfg.tracking_tolerance_rad:.4f} rad",
                )
        return None
