"""The interface every arm driver shares, and the state it reports."""

from __future__ import annotations

import abc
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


class DriverError(RuntimeError):
    """A driver could not do what was asked (connect, read, command)."""


class ConnectTimeout(DriverError):
    """The controller did not answer within the connect timeout."""


class DriverStopped(DriverError):
    """A motion command after a stop; only an explicit ``rearm`` allows motion again."""


@dataclass(frozen=True)
class ArmState:
    """One reading of the arm.

    Attributes:
        q: measured joint positions (rad).
        timestamp_s: the controller's own clock (UR ``timestamp``, Dynamixel realtime tick);
            it must advance while the data is fresh.
        received_s: host ``time.monotonic()`` when the reading was taken.
        connected: whether the link reports itself connected (not proof of freshness).
        protective_stop: the controller is in a protective, safeguard or emergency stop.
        faults: hardware faults, one readable string each (``"servo 12: overload"``).
        tool_force_n: magnitude of the tool force (N), ``None`` where not reported.
    """

    q: np.ndarray
    timestamp_s: float
    received_s: float
    connected: bool = True
    protective_stop: bool = False
    faults: tuple[str, ...] = ()
    tool_force_n: float | None = None


@dataclass(frozen=True)
class StopOutcome:
    """What ``stop`` did: the method used and whether the controller confirmed it."""

    method: str
    confirmed: bool
    duration_s: float
    detail: str = ""


class ArmDriver(abc.ABC):
    """One arm behind one controller.

    Drivers latch after ``stop``: every later ``send_joint_target`` raises
    :class:`DriverStopped` until ``rearm(confirm=True)`` is called by a person's decision.
    """

    #: Joint names, in command order.
    joint_names: tuple[str, ...]

    def __init__(self) -> None:
        self._stopped = False
        self._commands_sent = 0

    @property
    @abc.abstractmethod
    def rate_hz(self) -> float:
        """The rate at which this controller expects joint targets."""

    @abc.abstractmethod
    def connect(self, timeout_s: float = 5.0) -> None:
        """Connect, or raise :class:`ConnectTimeout` / :class:`DriverError` within ``timeout_s``."""

    @abc.abstractmethod
    def read_state(self) -> ArmState:
        """Read the arm's current state (never trust it without a freshness check)."""

    @abc.abstractmethod
    def _send(self, q: np.ndarray) -> None:
        """Send one joint target to the controller."""

    @abc.abstractmethod
    def _stop(self, state: ArmState | None) -> StopOutcome:
        """Bring the arm to a safe stop (decelerating), as the device needs."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the connection (idempotent)."""

    @property
    def stopped(self) -> bool:
        return self._stopped

    @property
    def commands_sent(self) -> int:
        """Joint targets sent since construction (stop commands not counted)."""
        return self._commands_sent

    def send_joint_target(self, q: Sequence[float]) -> None:
        """Send one joint target (rad).

        Raises:
            DriverStopped: after ``stop`` and before ``rearm(confirm=True)``.
        """
        if self._stopped:
            raise DriverStopped(
                "the arm was stopped; a person must confirm with rearm(confirm=True) "
                "before any new motion command"
            )
        q = np.asarray(q, float)
        if q.shape != (len(self.joint_names),) or not np.all(np.isfinite(q)):
            raise ValueError(
                f"joint target: expected {len(self.joint_names)} finite numbers, got {q!r}"
            )
        self._send(q)
        self._commands_sent += 1

    def stop(self, state: ArmState | None = None) -> StopOutcome:
        """Stop safely and latch: no motion command goes out until ``rearm(confirm=True)``.

        Args:
            state: the latest state, if known (drivers use it to decelerate).
        """
        self._stopped = True
        t0 = time.monotonic()
        try:
            return self._stop(state)
        except Exception as exc:  # a stop must report, never raise past the caller
            return StopOutcome(
                "failed", False, time.monotonic() - t0, f"{type(exc).__name__}: {exc}"
            )

    def rearm(self, *, confirm: bool) -> None:
        """Allow motion commands again after a stop; ``confirm=True`` is a person's decision."""
        if confirm is not True:
            raise ValueError("rearm needs confirm=True: a person must decide to move again")
        self._stopped = False

    def __enter__(self) -> ArmDriver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
