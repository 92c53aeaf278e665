"""A fake UR e-Series controller in a separate process, on 127.0.0.1 (tests and dry runs only).

It speaks enough of three UR interfaces for the unmodified ``rtde_receive`` and
``rtde_control`` clients of ur_rtde 1.6.5:

- RTDE (30004): protocol version, controller version (5.11), output and input recipe setup
  (any known variable, ``NOT_FOUND`` otherwise), start/pause, data packages both ways;
- dashboard (29999): welcome line, ``PolyscopeVersion``, ``get serial number``, a few
  others answered generically;
- script port (30003): accepts the uploaded control script (its text is not interpreted)
  and then behaves like that script's main loop: the command id in
  ``input_int_register_0``, parameters in input double/int registers, the answer in
  ``output_int_register_0`` (1 ready, 2 done). Implemented commands: moveJ (1), speedJ (9),
  servoJ (11), speedStop (15), servoStop (16), triggerProtectiveStop (31), stopJ (34),
  setWatchdog (35), stopScript (255). Any other id is recorded as unsupported and answered
  "done" without motion.

Motion: servoJ follows its target first-order (velocity-capped at 3.14 rad/s); moveJ runs a
trapezoidal profile with the given speed and acceleration; stops decelerate at the given
rate. Faults (:meth:`FakeUR.inject`): ``"drop"`` (close every connection and stop
listening), ``"freeze"`` (stop the output stream, sockets stay open), ``"protective_stop"``,
``"force"`` (set the reported tool force). ur_rtde hard-codes these ports: run one at a time.
"""

from __future__ import annotations

import multiprocessing as mp
import select
import socket
import struct
import time
from dataclasses import dataclass, field

import numpy as np

from hw.emulators import rtde_wire as rw

RTDE_PORT, DASHBOARD_PORT, SCRIPT_PORT = 30004, 29999, 30003
REALTIME_COMMANDS = {24, 11, 9, 10, 6, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71}
MOVEJ, SPEEDJ, SERVOJ, SPEED_STOP, SERVO_STOP = 1, 9, 11, 15, 16
PROTECTIVE_STOP, STOPJ, SET_WATCHDOG, STOP_SCRIPT = 31, 34, 35, 255
RUNTIME_STOPPED, RUNTIME_PLAYING = 1, 2
SAFETY_NORMAL, SAFETY_PROTECTIVE_STOP = 1, 3
ROBOT_MODE_RUNNING = 7
MAX_JOINT_SPEED = 3.14


@dataclass
class _RtdeClient:
    sock: socket.socket
    reader: rw.PacketReader = field(default_factory=rw.PacketReader)
    out_names: list[str] = field(default_factory=list)
    out_types: list[str] = field(default_factory=list)
    every: int = 1
    started: bool = False
    inputs: dict[int, tuple[list[str], list[str]]] = field(default_factory=dict)
    outbox: bytearray = field(default_factory=bytearray)
    sends_commands: bool = False


class _Controller:
    """The emulated controller state and the emulated control script (child process)."""

    def __init__(self, q0: np.ndarray, rate_hz: float, servo_tau_s: float) -> None:
        self.rate = rate_hz
        self.tau = servo_tau_s
        self.q = q0.astype(float).copy()
        self.qd = np.zeros(6)
        self.timestamp = 1000.0
        self.in_int = [0] * 48
        self.in_double = [0.0] * 48
        self.out_int = [0] * 48
        self.out_double = [0.0] * 48
        self.program_running = False
        self.runtime_state = RUNTIME_STOPPED
        self.executing = False
        self.mode = "idle"
        self.servo_target = self.q.copy()
        self.speed_target = np.zeros(6)
        self.move: tuple | None = None
        self.decel = 10.0
        self.done_when_still = False
        self.protective = False
        self.protective_since = 0.0
        self.force = 0.0
        self.watchdog_hz = 0.0
        self.last_control_input = time.monotonic()
        self.stats: dict = {
            "commands": [],
            "unsupported": [],
            "not_found": [],
            "watchdog_tripped": False,
            "scripts_received": 0,
        }

    # -- the control script ----------------------------------------------------------
    def script_step(self, now: float) -> None:
        if not self.program_running:
            return
        if self.protective:
            # A protective stop halts motion; the program itself ends about a second later.
            if now - self.protective_since > 1.0:
                self.end_program()
            return
        if self.watchdog_hz > 0 and now - self.last_control_input > 1.0 / self.watchdog_hz:
            self.stats["watchdog_tripped"] = round(now - self.last_control_input, 4)
            self.begin_stop(10.0)
            self.end_program()
            return
        cmd = self.in_int[0]
        if cmd in REALTIME_COMMANDS:
            self.realtime(cmd)
            self.out_int[0] = 1
        elif cmd == 0:
            self.executing = False
            self.out_int[0] = 1
        elif not self.executing:
            self.executing = True
            self.start(cmd)
        if self.done_when_still and self.mode == "idle":
            self.done_when_still = False
            self.out_int[0] = 2

    def end_program(self) -> None:
        self.program_running = False
        self.runtime_state = RUNTIME_STOPPED
        self.watchdog_hz = 0.0

    def realtime(self, cmd: int) -> None:
        if cmd == SERVOJ:
            self.servo_target = np.array(self.in_double[0:6])
            self.mode = "servo"
        elif cmd == SPEEDJ:
            self.speed_target = np.array(self.in_double[0:6])
            self.decel = max(self.in_double[6], 1e-3)
            self.mode = "speed"
        else:
            self.stats["unsupported"].append(cmd)

    def start(self, cmd: int) -> None:
        if cmd == MOVEJ:
            target = np.array(self.in_double[0:6])
            v, a = max(self.in_double[6], 1e-3), max(self.in_double[7], 1e-3)
            self.plan_move(target, v, a)
            if self.in_int[1]:
                self.out_int[0] = 2  # asynchronous: done at once, motion continues
            else:
                self.done_when_still = True
        elif cmd in (SPEED_STOP, SERVO_STOP, STOPJ):
            a = self.in_double[0] if self.in_double[0] > 0 else 10.0
            self.begin_stop(a)
            if cmd == STOPJ and self.in_int[1]:
                self.out_int[0] = 2
            else:
                self.done_when_still = True
        elif cmd == PROTECTIVE_STOP:
            self.protective_stop(time.monotonic())
        elif cmd == SET_WATCHDOG:
            self.watchdog_hz = self.in_double[0]
            self.out_int[0] = 2
        elif cmd == STOP_SCRIPT:
            self.begin_stop(10.0)
            self.end_program()
        else:
            self.stats["unsupported"].append(cmd)
            self.out_int[0] = 2

    def plan_move(self, target: np.ndarray, v: float, a: float) -> None:
        dist = float(np.max(np.abs(target - self.q)))
        if dist < 1e-9:
            self.mode = "idle"
            return
        t_acc = v / a
        if a * t_acc**2 >= dist:  # triangular profile
            t_acc = (dist / a) ** 0.5
            v = a * t_acc
            total = 2 * t_acc
        else:
            total = dist / v + t_acc
        self.move = (self.q.copy(), target, dist, v, a, t_acc, total, 0.0)
        self.mode = "movej"

    def begin_stop(self, decel: float) -> None:
        self.decel = decel
        self.mode = "stopping" if np.any(np.abs(self.qd) > 1e-9) else "idle"
        self.move = None

    def protective_stop(self, now: float) -> None:
        self.protective = True
        self.protective_since = now
        self.mode = "idle"
        self.qd = np.zeros(6)

    # -- physics ---------------------------------------------------------------------
    def physics(self, dt: float) -> None:
        self.timestamp += dt
        q_old = self.q.copy()
        if self.protective or self.mode == "idle":
            self.qd = np.zeros(6)
            return
        if self.mode == "servo":
            step = (self.servo_target - self.q) * (1 - np.exp(-dt / self.tau))
            self.q = self.q + np.clip(step, -MAX_JOINT_SPEED * dt, MAX_JOINT_SPEED * dt)
        elif self.mode == "speed":
            dv = np.clip(self.speed_target - self.qd, -self.decel * dt, self.decel * dt)
            self.q = self.q + (self.qd + dv) * dt
        elif self.mode == "stopping":
            speed = np.abs(self.qd)
            peak = float(speed.max())
            if peak <= self.decel * dt:
                self.mode = "idle"
                self.qd = np.zeros(6)
                return
            self.q = self.q + self.qd * (1 - self.decel * dt / peak) * dt
        elif self.mode == "movej":
            q0, q1, dist, v, a, t_acc, total, t = self.move
            t = min(t + dt, total)
            if t < t_acc:
                s = 0.5 * a * t * t
            elif t > total - t_acc:
                s = dist - 0.5 * a * (total - t) ** 2
            else:
                s = 0.5 * a * t_acc**2 + v * (t - t_acc)
            self.q = q0 + (q1 - q0) * (s / dist)
            self.move = (q0, q1, dist, v, a, t_acc, total, t)
            if t >= total:
                self.q = q1.copy()
                self.mode = "idle"
        self.qd = (self.q - q_old) / dt

    # -- RTDE values -----------------------------------------------------------------
    def value(self, name: str, kind: str):
        if name == "timestamp":
            return self.timestamp
        if name in ("actual_q", "target_q"):
            return tuple(self.q if name == "actual_q" else self.servo_target)
        if name in ("actual_qd", "target_qd"):
            return tuple(self.qd)
        if name == "actual_TCP_force":
            return (0.0, 0.0, self.force, 0.0, 0.0, 0.0)
        if name == "tcp_force_scalar":
            return self.force
        if name == "robot_mode":
            return ROBOT_MODE_RUNNING
        if name in ("safety_mode", "safety_status"):
            return SAFETY_PROTECTIVE_STOP if self.protective else SAFETY_NORMAL
        if name == "safety_status_bits":
            return (1 << 2) if self.protective else 1
        if name == "robot_status_bits":
            return 1 | (2 if self.program_running else 0)
        if name == "runtime_state":
            return self.runtime_state
        if name in ("speed_scaling", "target_speed_fraction"):
            return 1.0
        if name.startswith("output_int_register_"):
            return self.out_int[int(name.rsplit("_", 1)[1])]
        if name.startswith("output_double_register_"):
            return self.out_double[int(name.rsplit("_", 1)[1])]
        if name.startswith("input_int_register_"):
            return self.in_int[int(name.rsplit("_", 1)[1])]
        if name.startswith("input_double_register_"):
            return self.in_double[int(name.rsplit("_", 1)[1])]
        return _zero(kind)

    def apply_inputs(self, names: list[str], values: list, now: float) -> bool:
        """Store a data package's inputs; return whether it carried a command id."""
        has_cmd = False
        for name, v in zip(names, values, strict=False):
            m = rw._REGISTER.match(name)
            if not m or m.group(1) != "input":
                continue
            index = int(m.group(3))
            if m.group(2) == "int":
                self.in_int[index] = int(v)
                if index == 0:
                    has_cmd = True
                    if v:
                        self.stats["commands"].append((now, int(v)))
            elif m.group(2) == "double":
                self.in_double[index] = float(v)
        if has_cmd:
            self.last_control_input = now
        return has_cmd


def _zero(kind: str):
    fmt = rw.FORMATS[kind]
    if fmt[0].isdigit():
        n = int(fmt[0])
        return (0.0,) * n if fmt[1] == "d" else (0,) * n
    return 0.0 if fmt == "d" else (False if fmt == "?" else 0)


def _listen(port: int) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind(("127.0.0.1", port))
    s.listen(8)
    s.setblocking(False)
    return s


def _serve(conn, q0: list[float], rate_hz: float, servo_tau_s: float) -> None:  # child process
    ctl = _Controller(np.asarray(q0, float), rate_hz, servo_tau_s)
    try:
        listeners = {
            RTDE_PORT: _listen(RTDE_PORT),
            DASHBOARD_PORT: _listen(DASHBOARD_PORT),
            SCRIPT_PORT: _listen(SCRIPT_PORT),
        }
    except OSError as exc:
        conn.send(("error", f"cannot listen on 127.0.0.1: {exc}"))
        return
    conn.send(("ready", None))
    rtde: dict[socket.socket, _RtdeClient] = {}
    dash: dict[socket.socket, bytearray] = {}
    script: dict[socket.socket, float] = {}
    script_last = None
    frozen = False
    period = 1.0 / rate_hz
    next_tick = time.monotonic()
    tick = 0

    def drop_all() -> None:
        for s in list(rtde) + list(dash) + list(script) + list(listeners.values()):
            try:
                s.close()
            except OSError:
                pass
        rtde.clear()
        dash.clear()
        script.clear()
        listeners.clear()

    while True:
        # Parent commands.
        while conn.poll():
            msg = conn.recv()
            op = msg[0]
            if op == "shutdown":
                drop_all()
                conn.send(("bye", None))
                return
            if op == "stats":
                s = dict(ctl.stats)
                s.update(
                    q=ctl.q.tolist(),
                    program_running=ctl.program_running,
                    protective=ctl.protective,
                    mode=ctl.mode,
                    frozen=frozen,
                    clients=len(rtde),
                )
                conn.send(("stats", s))
            elif op == "drop":
                drop_all()
                conn.send(("ok", None))
            elif op == "freeze":
                frozen = True
                conn.send(("ok", None))
            elif op == "protective_stop":
                ctl.protective_stop(time.monotonic())
                conn.send(("ok", None))
            elif op == "force":
                ctl.force = float(msg[1])
                conn.send(("ok", None))
            else:
                conn.send(("error", f"unknown operation {op!r}"))
        now = time.monotonic()
        timeout = max(0.0, next_tick - now)
        socks = list(listeners.values()) + list(rtde) + list(dash) + list(script)
        try:
            readable, _, _ = (
                select.select(socks, [], [], min(timeout, 0.002)) if socks else ([], [], [])
            )
        except (OSError, ValueError):
            readable = []
        if not socks:
            time.sleep(min(timeout, 0.002))
        now = time.monotonic()
        for s in readable:
            if s in listeners.values():
                try:
                    c, _ = s.accept()
                except OSError:
                    continue
                c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                port = s.getsockname()[1]
                if port == RTDE_PORT:
                    rtde[c] = _RtdeClient(c)
                elif port == DASHBOARD_PORT:
                    dash[c] = bytearray()
                    c.sendall(b"Connected: Universal Robots Dashboard Server\n")
                else:
                    script[c] = now
                continue
            try:
                data = s.recv(65536)
            except OSError:
                data = b""
            if not data:
                rtde.pop(s, None)
                dash.pop(s, None)
                script.pop(s, None)
                s.close()
                continue
            if s in rtde:
                _rtde_packets(ctl, rtde[s], data, now)
            elif s in dash:
                _dashboard(ctl, s, dash[s], data)
            else:
                ctl.stats["scripts_received"] += 0  # counted when the upload goes quiet
                script_last = now
                script[s] = now
        if script_last is not None and now - script_last > 0.05:
            # The upload went quiet: the control script starts and signals "ready".
            script_last = None
            ctl.stats["scripts_received"] += 1
            ctl.program_running = True
            ctl.runtime_state = RUNTIME_PLAYING
            ctl.executing = False
            ctl.out_int[0] = 1
        if now < next_tick:
            continue
        next_tick += period
        if next_tick < now - 10 * period:  # fell far behind: resynchronise
            next_tick = now + period
        tick += 1
        ctl.physics(period)
        ctl.script_step(now)
        if frozen:
            continue
        for c in list(rtde.values()):
            if c.started and tick % c.every == 0:
                values = [ctl.value(n, t) for n, t in zip(c.out_names, c.out_types, strict=True)]
                c.outbox += rw.pack(rw.DATA_PACKAGE, b"\x01" + rw.pack_values(c.out_types, values))
            if c.outbox:
                try:
                    sent = c.sock.send(bytes(c.outbox), socket.MSG_DONTWAIT)
                    del c.outbox[:sent]
                except BlockingIOError:
                    pass
                except OSError:
                    rtde.pop(c.sock, None)
                if len(c.outbox) > 1 << 20:
                    del c.outbox[:]  # a client that stopped reading loses old packages


def _rtde_packets(ctl: _Controller, c: _RtdeClient, data: bytes, now: float) -> None:
    for kind, payload in c.reader.feed(data):
        if kind == rw.REQUEST_PROTOCOL_VERSION:
            reply = rw.pack(kind, b"\x01")
        elif kind == rw.GET_URCONTROL_VERSION:
            reply = rw.pack(kind, struct.pack(">IIII", 5, 11, 1, 108318))
        elif kind == rw.SETUP_OUTPUTS:
            freq = struct.unpack(">d", payload[:8])[0]
            names = [n for n in payload[8:].decode().split(",") if n]
            types = [rw.variable_type(n) or "NOT_FOUND" for n in names]
            ctl.stats["not_found"] += [
                n for n, t in zip(names, types, strict=True) if t == "NOT_FOUND"
            ]
            c.out_names, c.out_types = names, types
            c.every = max(1, int(round(ctl.rate / freq))) if freq > 0 else 1
            reply = rw.pack(kind, b"\x01" + ",".join(types).encode())
        elif kind == rw.SETUP_INPUTS:
            names = [n for n in payload.decode().split(",") if n]
            types = [rw.variable_type(n) or "NOT_FOUND" for n in names]
            ctl.stats["not_found"] += [
                n for n, t in zip(names, types, strict=True) if t == "NOT_FOUND"
            ]
            rid = len(c.inputs) + 1
            c.inputs[rid] = (names, types)
            reply = rw.pack(kind, bytes([rid]) + ",".join(types).encode())
        elif kind == rw.START:
            c.started = True
            reply = rw.pack(kind, b"\x01")
        elif kind == rw.PAUSE:
            c.started = False
            reply = rw.pack(kind, b"\x01")
        elif kind == rw.DATA_PACKAGE:
            rid = payload[0]
            if rid in c.inputs:
                names, types = c.inputs[rid]
                if "NOT_FOUND" not in types:
                    ctl.apply_inputs(names, rw.unpack_values(types, payload[1:]), now)
            continue
        else:
            continue
        c.outbox += reply
        try:
            sent = c.sock.send(bytes(c.outbox), socket.MSG_DONTWAIT)
            del c.outbox[:sent]
        except OSError:
            pass


_DASHBOARD_REPLIES = {
    "polyscopeversion": "URSoftware 5.11.1.108318 (Dec 08 2021)",
    "get serial number": "20195500000",
    "is in remote control": "true",
    "robotmode": "Robotmode: RUNNING",
    "running": "Program running: false",
    "stop": "Stopped",
    "safetystatus": "Safetystatus: NORMAL",
    "safetymode": "Safetymode: NORMAL",
    "get robot model": "UR5",
}


def _dashboard(ctl: _Controller, s: socket.socket, buf: bytearray, data: bytes) -> None:
    buf.extend(data)
    while b"\n" in buf:
        line, _, rest = bytes(buf).partition(b"\n")
        buf[:] = rest
        cmd = line.decode(errors="replace").strip()
        key = cmd.lower()
        if key == "safetystatus" and ctl.protective:
            answer = "Safetystatus: PROTECTIVE_STOP"
        elif key == "stop":  # stops the program, as PolyScope's dashboard does
            ctl.end_program()
            answer = "Stopped"
        elif key == "running":
            answer = f"Program running: {'true' if ctl.program_running else 'false'}"
        else:
            answer = _DASHBOARD_REPLIES.get(key, f"could not understand: '{cmd}'")
        try:
            s.sendall(answer.encode() + b"\n")
        except OSError:
            pass


class FakeUR:
    """Handle on the fake controller process (see the module docstring).

    Args:
        q0: initial joint positions (rad).
        rate_hz: controller rate (500: e-Series).
        servo_tau_s: servoJ tracking time constant.

    Example:
        >>> with FakeUR([0, -1.57, 1.57, -1.57, -1.57, 0]) as ur:  # doctest: +SKIP
        ...     ur.stats()["program_running"]
        False
    """

    def __init__(self, q0, *, rate_hz: float = 500.0, servo_tau_s: float = 0.015) -> None:
        self.q0 = [float(v) for v in q0]
        self.rate_hz = rate_hz
        self.servo_tau_s = servo_tau_s
        self._proc = None
        self._conn = None

    def start(self, timeout_s: float = 20.0) -> FakeUR:
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        self._proc = ctx.Process(
            target=_serve,
            args=(child, self.q0, self.rate_hz, self.servo_tau_s),
            name="fake-ur",
            daemon=True,
        )
        self._proc.start()
        self._conn = parent
        if not parent.poll(timeout_s):
            self.close()
            raise TimeoutError(f"the fake UR process did not start within {timeout_s} s")
        status, detail = parent.recv()
        if status != "ready":
            self.close()
            raise RuntimeError(f"the fake UR process failed to start: {detail}")
        return self

    def _ask(self, *msg, timeout_s: float = 5.0):
        if self._conn is None:
            raise RuntimeError("FakeUR is not running")
        self._conn.send(msg)
        if not self._conn.poll(timeout_s):
            raise TimeoutError(f"the fake UR did not answer {msg[0]!r} within {timeout_s} s")
        status, value = self._conn.recv()
        if status == "error":
            raise RuntimeError(value)
        return value

    def inject(self, fault: str, value: float | None = None) -> None:
        """Inject ``"drop"``, ``"freeze"``, ``"protective_stop"`` or ``"force"`` (newtons)."""
        if fault not in ("drop", "freeze", "protective_stop", "force"):
            raise ValueError(
                f"fault: expected drop, freeze, protective_stop or force, got {fault!r}"
            )
        self._ask(fault) if value is None else self._ask(fault, value)

    def stats(self) -> dict:
        """Commands received (host-monotonic time, id), joint positions, program state."""
        return self._ask("stats")

    def close(self) -> None:
        """Stop the process (politely, then by force); idempotent."""
        proc, conn = self._proc, self._conn
        self._proc = self._conn = None
        if proc is None:
            return
        try:
            if conn is not None and proc.is_alive():
                conn.send(("shutdown",))
                conn.poll(2.0)
        except (OSError, EOFError, BrokenPipeError):
            pass
        proc.join(2.0)
        if proc.is_alive():
            proc.kill()
            proc.join(2.0)
        if conn is not None:
            conn.close()

    def __enter__(self) -> FakeUR:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()
