"""Universal Robots arm driver via ur_rtde (``rtde_receive`` + ``rtde_control``).

Lessons built in (measured against ur_rtde 1.6.5, see docs/hw.md):

- the ur_rtde constructors can block forever, holding the GIL, against a peer that accepts
  but never answers; so :meth:`URDriver.connect` first probes the dashboard and RTDE
  handshakes itself with socket timeouts, and (``hard_watchdog=True``) arms
  ``faulthandler.dump_traceback_later(exit=True)``, which runs without the GIL and ends the
  process rather than let it hang;
- receive getters keep returning the last values after a disconnect, without raising: the
  monitor checks ``timestamp`` freshness every cycle;
- ``servoJ`` keeps returning True during a protective stop: its return value proves
  nothing, so the safety bits are read every cycle;
- control commands block up to seconds when the link is bad: the stop sequence runs them
  in a thread with a bounded wait, after streaming a deceleration ramp itself.
"""

from __future__ import annotations

import faulthandler
import socket
import struct
import sys
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

from hw.drivers.base import ArmDriver, ArmState, ConnectTimeout, DriverError, StopOutcome

DASHBOARD_PORT, RTDE_PORT, SCRIPT_PORT = 29999, 30004, 30003
ROBOT_MODE_RUNNING = 7
UR5E_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")


def probe_controller(host: str, timeout_s: float) -> str:
    """Check that a UR controller answers on its dashboard and RTDE ports.

    Returns:
        The PolyScope version line from the dashboard.

    Raises:
        ConnectTimeout: a port accepts but does not answer within ``timeout_s``.
        DriverError: nothing listens on a port.
    """
    deadline = time.monotonic() + timeout_s

    def left() -> float:
        return max(0.05, deadline - time.monotonic())

    def open_port(port: int) -> socket.socket:
        try:
            return socket.create_connection((host, port), timeout=left())
        except TimeoutError:
            raise ConnectTimeout(
                f"{host}:{port} did not accept a connection in {timeout_s} s"
            ) from None
        except OSError as exc:
            raise DriverError(f"nothing answers on {host}:{port} ({exc.strerror or exc})") from None

    def read_line(s: socket.socket, what: str) -> str:
        buf = b""
        while b"\n" not in buf:
            s.settimeout(left())
            try:
                chunk = s.recv(1024)
            except TimeoutError:
                raise ConnectTimeout(
                    f"{host}:{DASHBOARD_PORT} accepted but sent no {what} within {timeout_s} s"
                ) from None
            if not chunk:
                raise DriverError(f"{host}:{DASHBOARD_PORT} closed the connection before {what}")
            buf += chunk
        return buf.split(b"\n", 1)[0].decode(errors="replace")

    with open_port(DASHBOARD_PORT) as s:
        read_line(s, "welcome line")
        s.sendall(b"PolyscopeVersion\n")
        version = read_line(s, "PolyscopeVersion answer")
    with open_port(RTDE_PORT) as s:
        s.sendall(struct.pack(">HBH", 5, ord("V"), 2))
        reply = b""
        while len(reply) < 4:
            s.settimeout(left())
            try:
                chunk = s.recv(4 - len(reply))
            except TimeoutError:
                raise ConnectTimeout(
                    f"{host}:{RTDE_PORT} accepted but did not answer the RTDE protocol request "
                    f"within {timeout_s} s"
                ) from None
            if not chunk:
                raise DriverError(f"{host}:{RTDE_PORT} closed the connection during the handshake")
            reply += chunk
        if reply[2] != ord("V") or reply[3] != 1:
            raise DriverError(f"{host}:{RTDE_PORT} refused RTDE protocol version 2 ({reply.hex()})")
    open_port(SCRIPT_PORT).close()
    return version


def dashboard_stop(host: str, timeout_s: float = 1.0) -> StopOutcome:
    """Stop the running program through the dashboard server, without ur_rtde.

    For the process that outlives a dead driver process (:mod:`hw.isolated`): a plain
    socket, bounded by ``timeout_s``. The controller answers ``Stopped`` when it stopped the
    program; a controller that cannot be reached is reported, not raised.
    """
    t0 = time.monotonic()
    try:
        with socket.create_connection((host, DASHBOARD_PORT), timeout=timeout_s) as s:
            s.settimeout(timeout_s)
            f = s.makefile("rwb", buffering=0)
            f.readline()  # the welcome line
            s.sendall(b"stop\n")
            answer = f.readline().decode(errors="replace").strip()
    except OSError as exc:
        return StopOutcome(
            "dashboard stop",
            False,
            time.monotonic() - t0,
            f"{host}:{DASHBOARD_PORT} could not be reached ({exc.strerror or exc}); the "
            "controller's RTDE watchdog stops the program when the host falls silent",
        )
    return StopOutcome(
        "dashboard stop",
        answer.lower().startswith("stopped"),
        time.monotonic() - t0,
        f"the dashboard answered {answer!r}",
    )


def _bounded(fn: Callable[[], object], timeout_s: float) -> tuple[bool, object, threading.Thread]:
    """Run ``fn`` in a daemon thread; return (finished, result or exception, the thread)."""
    box: list = []

    def run() -> None:
        try:
            box.append(fn())
        except Exception as exc:  # reported to the caller
            box.append(exc)

    th = threading.Thread(target=run, name="ur-command", daemon=True)
    th.start()
    th.join(timeout_s)
    return (bool(box), box[0] if box else None, th)


class URDriver(ArmDriver):
    """A UR arm streamed with ``servoJ`` at the controller rate.

    Args:
        host: controller address.
        joint_names: joint names (the UR5e model's by default).
        frequency_hz: RTDE frequency; ``-1`` lets ur_rtde pick (500 e-Series, 125 CB).
        lookahead_s, gain: servoJ smoothing (0.03-0.2 s, 100-2000).
        stop_deceleration: rad/s^2 for the deceleration ramp and ``servoStop``.
        watchdog_hz: the controller stops the program if our commands arrive slower than this
            (set when streaming starts). 5 Hz (200 ms) rides out scheduling hiccups of a host
            without a real-time kernel; the monitor's 50 ms freshness check acts first.
        hard_watchdog: end the process if a ur_rtde constructor hangs despite the probe.
    """

    #: ur_rtde interfaces that could not be shut down (a thread still inside them).
    _quarantine: list = []

    def __init__(
        self,
        host: str,
        joint_names: Sequence[str] = UR5E_JOINTS,
        *,
        frequency_hz: float = -1.0,
        lookahead_s: float = 0.1,
        gain: float = 300.0,
        stop_deceleration: float = 4.0,
        watchdog_hz: float = 5.0,
        hard_watchdog: bool = True,
    ) -> None:
        super().__init__()
        self.host = host
        self.joint_names = tuple(joint_names)
        self.frequency_hz = frequency_hz
        self.lookahead_s = lookahead_s
        self.gain = gain
        self.stop_deceleration = stop_deceleration
        self.watchdog_hz = watchdog_hz
        self.hard_watchdog = hard_watchdog
        self._rtde_r = None
        self._rtde_c = None
        self._rate = 500.0
        self._watchdog_set = False
        self._last_targets: list[np.ndarray] = []
        self._pending: threading.Thread | None = None
        self.polyscope_version = ""

    @property
    def rate_hz(self) -> float:
        return self._rate

    def connect(self, timeout_s: float = 5.0) -> None:
        """Probe the controller, then construct the ur_rtde interfaces.

        Raises:
            ConnectTimeout: the controller accepts but does not answer in time.
            DriverError: nothing listens, or ur_rtde refuses to connect.
        """
        self.polyscope_version = probe_controller(self.host, timeout_s)
        import rtde_control
        import rtde_receive

        if self.hard_watchdog:
            # ur_rtde holds the GIL while connecting: only a C-level timer can still act.
            # (faulthandler has a single timer: this replaces any other dump_traceback_later.)
            faulthandler.dump_traceback_later(timeout_s + 10.0, exit=True, file=sys.__stderr__)
        try:
            self._rtde_r = rtde_receive.RTDEReceiveInterface(self.host, self.frequency_hz)
            self._rtde_c = rtde_control.RTDEControlInterface(self.host, self.frequency_hz)
        except RuntimeError as exc:
            self.close()
            raise DriverError(f"ur_rtde could not connect to {self.host}: {exc}") from exc
        finally:
            if self.hard_watchdog:
                faulthandler.cancel_dump_traceback_later()
        major = (
            int(self.polyscope_version.split(".")[0].split()[-1]) if self.polyscope_version else 5
        )
        if self.frequency_hz > 0:
            self._rate = float(self.frequency_hz)
        else:
            self._rate = 500.0 if major >= 5 else 125.0

    def read_state(self) -> ArmState:
        """Receive-side state plus the control script's health.

        The getters return stale values after a disconnect; ``connected`` and the timestamp
        are what the monitor relies on.
        """
        r, c = self._rtde_r, self._rtde_c
        if r is None or c is None:
            raise DriverError("URDriver: call connect() first")
        received = time.monotonic()
        connected = bool(r.isConnected()) and bool(c.isConnected())
        q = np.asarray(r.getActualQ(), float)
        stamp = float(r.getTimestamp())
        force = np.asarray(r.getActualTCPForce(), float)
        protective = bool(r.isProtectiveStopped() or r.isEmergencyStopped())
        faults = []
        mode = int(r.getRobotMode())
        if mode != ROBOT_MODE_RUNNING:
            faults.append(f"robot mode {mode} (expected {ROBOT_MODE_RUNNING}: running)")
        if connected and not c.isProgramRunning():
            faults.append("the ur_rtde control script is not running on the controller")
        return ArmState(
            q=q,
            timestamp_s=stamp,
            received_s=received,
            connected=connected,
            protective_stop=protective,
            faults=tuple(faults),
            tool_force_n=float(np.linalg.norm(force[:3])) if force.size >= 3 else None,
        )

    def _send(self, q: np.ndarray) -> None:
        c = self._rtde_c
        if c is None:
            raise DriverError("URDriver: call connect() first")
        if not self._watchdog_set and self.watchdog_hz > 0:
            if not c.setWatchdog(self.watchdog_hz):
                raise DriverError("the controller refused setWatchdog")
            self._watchdog_set = True
        try:
            ok = c.servoJ(
                list(map(float, q)), 0.0, 0.0, 1.0 / self._rate, self.lookahead_s, self.gain
            )
        except RuntimeError as exc:
            link = "link lost" if not c.isConnected() else "controller error"
            raise DriverError(f"servoJ failed ({link}): {exc}") from exc
        # True proves nothing (it stays True during a protective stop); False is a failure.
        if not ok:
            raise DriverError("servoJ was refused by the controller")
        self._last_targets = (self._last_targets + [q.copy()])[-2:]

    def _decelerate(self) -> int:
        """Stream servoJ targets that bring the last commanded velocity to rest."""
        if len(self._last_targets) < 2:
            return 0
        dt = 1.0 / self._rate
        q = self._last_targets[-1].copy()
        v = (self._last_targets[-1] - self._last_targets[-2]) / dt
        peak = float(np.max(np.abs(v)))
        steps = int(np.ceil(peak / (self.stop_deceleration * dt)))
        c = self._rtde_c
        for k in range(steps):
            t0 = time.monotonic()
            scale = 1.0 - (k + 1) / steps
            q = q + v * scale * dt
            c.servoJ(list(map(float, q)), 0.0, 0.0, dt, self.lookahead_s, self.gain)
            while time.monotonic() - t0 < dt:
                pass
        return steps

    def _stop(self, state: ArmState | None) -> StopOutcome:
        t0 = time.monotonic()
        r, c = self._rtde_r, self._rtde_c
        if r is None or c is None:
            return StopOutcome("none", False, 0.0, "not connected")
        if not (r.isConnected() and c.isConnected()):
            return StopOutcome(
                "none",
                False,
                time.monotonic() - t0,
                f"link lost: no command can reach the controller; its RTDE watchdog "
                f"({self.watchdog_hz:g} Hz) stops the program",
            )
        if state is not None and state.protective_stop:
            return StopOutcome(
                "controller",
                True,
                time.monotonic() - t0,
                "the controller is already in a protective stop",
            )
        steps = self._decelerate()
        finished, result, thread = _bounded(lambda: c.servoStop(self.stop_deceleration), 0.5)
        if not finished:
            self._pending = thread
            return StopOutcome(
                "ramp",
                False,
                time.monotonic() - t0,
                f"decelerated over {steps} cycles; servoStop did not return within 0.5 s "
                "(stream frozen?)",
            )
        ok = result is True
        return StopOutcome(
            "ramp+servoStop",
            ok,
            time.monotonic() - t0,
            f"decelerated over {steps} cycles; servoStop returned {result!r}",
        )

    def close(self) -> None:
        """Stop the control script and disconnect, each within a bounded time."""
        r, c = self._rtde_r, self._rtde_c
        self._rtde_r = self._rtde_c = None
        if self._pending is not None:
            # A stop command is still blocked inside ur_rtde; ur_rtde gives up on a frozen
            # stream by itself within a few seconds.
            self._pending.join(5.0)
        wedged = self._pending is not None and self._pending.is_alive()
        self._pending = None
        if c is not None and not wedged:
            if c.isConnected():
                _bounded(c.stopScript, 1.0)
            wedged = not _bounded(c.disconnect, 2.0)[0]
        if c is not None and wedged:
            # Destroying an interface that a ur_rtde thread still uses crashes the process;
            # keep it for the life of the process instead.
            URDriver._quarantine.append(c)
        if r is not None and not _bounded(r.disconnect, 2.0)[0]:
            URDriver._quarantine.append(r)
