"""A pure-numpy arm: first-order tracking of the last target, for unit tests and rehearsals."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from hw.drivers.base import ArmDriver, ArmState, DriverError, StopOutcome


class SimulatedArm(ArmDriver):
    """First-order tracking ``dq/dt = (target - q) / time_constant_s``, velocity-capped.

    Faults for tests: set ``frozen`` (clock stops), ``connected = False``,
    ``protective_stop = True``, ``faults = ("...",)`` or ``tool_force_n``.

    Args:
        joint_names: joint names.
        q0: initial joint positions (rad).
        rate_hz: command rate.
        time_constant_s: tracking time constant.
        max_velocity: per-joint speed cap (rad/s), ``None`` for none.
        clock: host clock (``time.monotonic`` by default).
    """

    def __init__(
        self,
        joint_names: Sequence[str],
        q0: Sequence[float],
        *,
        rate_hz: float = 500.0,
        time_constant_s: float = 0.01,
        max_velocity: Sequence[float] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__()
        self.joint_names = tuple(joint_names)
        self._rate_hz = float(rate_hz)
        self._tau = float(time_constant_s)
        self._vmax = None if max_velocity is None else np.asarray(max_velocity, float)
        self._clock = clock
        self._q = np.asarray(q0, float).copy()
        self._target = self._q.copy()
        self._t_sim = 0.0
        self._last = None
        self._open = False
        self.connected = True
        self.frozen = False
        self.protective_stop = False
        self.faults: tuple[str, ...] = ()
        self.tool_force_n: float | None = 0.0
        self.targets_received: list[tuple[float, np.ndarray]] = []

    @property
    def rate_hz(self) -> float:
        return self._rate_hz

    def connect(self, timeout_s: float = 5.0) -> None:
        self._open = True
        self._last = self._clock()

    def _advance(self) -> None:
        now = self._clock()
        dt = max(0.0, now - (self._last if self._last is not None else now))
        self._last = now
        if self.frozen or self.protective_stop:
            return
        self._t_sim += dt
        step = (self._target - self._q) * (1.0 - np.exp(-dt / self._tau))
        if self._vmax is not None:
            step = np.clip(step, -self._vmax * dt, self._vmax * dt)
        self._q = self._q + step

    def read_state(self) -> ArmState:
        if not self._open:
            raise DriverError("SimulatedArm: call connect() first")
        self._advance()
        return ArmState(
            q=self._q.copy(),
            timestamp_s=self._t_sim,
            received_s=self._clock(),
            connected=self.connected,
            protective_stop=self.protective_stop,
            faults=tuple(self.faults),
            tool_force_n=self.tool_force_n,
        )

    def _send(self, q: np.ndarray) -> None:
        self._advance()
        self._target = q.copy()
        self.targets_received.append((self._clock(), q.copy()))

    def _stop(self, state: ArmState | None) -> StopOutcome:
        t0 = self._clock()
        self._advance()
        self._target = self._q.copy()  # first-order tracking decelerates to rest
        return StopOutcome("hold", True, self._clock() - t0, "target set to the measured pose")

    def close(self) -> None:
        self._open = False
