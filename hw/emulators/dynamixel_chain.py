"""A virtual Dynamixel Protocol 2.0 servo chain on a pseudo-terminal (tests and dry runs only).

The real ``dynamixel_sdk.PortHandler`` opens :attr:`DynamixelChain.port` (the pty slave) as
if it were a U2D2 adapter. Each servo has an XM430-style control table and moves toward its
goal position at its profile velocity while torque is on. Implemented instructions: ping,
read, write, sync read, sync write, reboot (others answer "instruction error").

Fault injection: :meth:`DynamixelChain.inject` with ``"no_reply"``, ``"corrupt"`` (bad CRC
on every reply), ``"overload"`` (hardware error bit 5, torque shut down), ``"unplugged"``;
:meth:`set_servo_baud` for a baud-rate mismatch; :meth:`unplug_adapter` closes the pty so the
SDK sees EIO as with a pulled USB cable.

Example:
    >>> with DynamixelChain([11, 12]) as chain:
    ...     chain.port.startswith("/dev/")
    True
"""

from __future__ import annotations

import os
import select
import struct
import termios
import threading
import time
import tty
from collections.abc import Iterable
from dataclasses import dataclass, field

from hw.emulators import dxl_protocol as dp

# XM430 control table addresses (see docs/hw.md).
MODEL_NUMBER, FIRMWARE, ID, BAUD_RATE, RETURN_DELAY = 0, 6, 7, 8, 9
OPERATING_MODE, VELOCITY_LIMIT, MAX_POSITION, MIN_POSITION = 11, 44, 48, 52
TORQUE_ENABLE, LED, HARDWARE_ERROR, BUS_WATCHDOG = 64, 65, 70, 98
PROFILE_ACCELERATION, PROFILE_VELOCITY, GOAL_POSITION = 108, 112, 116
REALTIME_TICK, MOVING, PRESENT_CURRENT, PRESENT_VELOCITY, PRESENT_POSITION = 120, 122, 126, 128, 132
PRESENT_TEMPERATURE = 146
EEPROM_END = 64
XM430_W350_MODEL = 1020
BAUD_CODES = {
    0: 9600,
    1: 57600,
    2: 115200,
    3: 1_000_000,
    4: 2_000_000,
    5: 3_000_000,
    6: 4_000_000,
    7: 4_500_000,
}
HW_ERR_OVERLOAD = 0x20
VELOCITY_UNIT_RPM = 0.229


def _termios_speeds() -> dict[int, int]:
    speeds = {}
    for bps in (
        9600,
        19200,
        38400,
        57600,
        115200,
        230400,
        460800,
        500000,
        576000,
        921600,
        1000000,
        1152000,
        1500000,
        2000000,
        2500000,
        3000000,
        3500000,
        4000000,
    ):
        const = getattr(termios, f"B{bps}", None)
        if const is not None:
            speeds[const] = bps
    return speeds


@dataclass
class EmulatedServo:
    """One servo: its control table and motion state."""

    dxl_id: int
    baud_code: int = 1
    table: bytearray = field(default_factory=lambda: bytearray(256))
    position: float = 2048.0  # ticks, continuous
    velocity: float = 0.0  # ticks/s
    last_contact: float = field(default_factory=time.monotonic)
    watchdog_tripped: bool = False
    faults: set[str] = field(default_factory=set)
    drop_replies: int = 0  # write replies still to lose (a transient glitch)
    goal_writes: list[tuple[float, int]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.reset_table()

    def reset_table(self) -> None:
        t = self.table
        t[:] = bytes(256)
        struct.pack_into("<H", t, MODEL_NUMBER, XM430_W350_MODEL)
        t[FIRMWARE] = 45
        t[ID] = self.dxl_id
        t[BAUD_RATE] = self.baud_code
        t[RETURN_DELAY] = 250
        t[OPERATING_MODE] = 3
        struct.pack_into("<I", t, VELOCITY_LIMIT, 210)
        struct.pack_into("<I", t, MAX_POSITION, 4095)
        struct.pack_into("<I", t, MIN_POSITION, 0)
        t[PRESENT_TEMPERATURE] = 30
        struct.pack_into("<i", t, GOAL_POSITION, int(round(self.position)))
        self._sync_present()

    def get(self, addr: int, size: int) -> int:
        return int.from_bytes(self.table[addr : addr + size], "little", signed=size == 4)

    def put(self, addr: int, size: int, value: int) -> None:
        self.table[addr : addr + size] = int(value).to_bytes(size, "little", signed=value < 0)

    def _sync_present(self) -> None:
        struct.pack_into("<i", self.table, PRESENT_POSITION, int(round(self.position)))
        struct.pack_into(
            "<i",
            self.table,
            PRESENT_VELOCITY,
            int(round(self.velocity / 4096 * 60 / VELOCITY_UNIT_RPM)),
        )
        self.table[MOVING] = 1 if abs(self.velocity) > 1e-6 else 0

    def advance(self, dt: float, now: float, bus_pending: bool = False) -> None:
        """Move toward the goal at the profile velocity (the velocity limit when it is 0).

        ``bus_pending``: bytes from the host wait unread, so the bus is not quiet (the
        emulator's thread, not the host, was late) and the watchdog does not trip.
        """
        struct.pack_into("<H", self.table, REALTIME_TICK, int(now * 1000) % 32768)
        wd = self.table[BUS_WATCHDOG]
        if 0 < wd < 128 and not bus_pending and now - self.last_contact > wd * 0.020:
            self.watchdog_tripped = True
            self.table[BUS_WATCHDOG] = 0xFF  # -1: tripped, motion stopped
        moving = (
            self.table[TORQUE_ENABLE]
            and not self.table[HARDWARE_ERROR]
            and not self.watchdog_tripped
        )
        if not moving or dt <= 0:
            self.velocity = 0.0
            self._sync_present()
            return
        pv = self.get(PROFILE_VELOCITY, 4) or self.get(VELOCITY_LIMIT, 4)
        vmax = pv * VELOCITY_UNIT_RPM / 60.0 * 4096.0
        err = self.get(GOAL_POSITION, 4) - self.position
        step = max(-vmax * dt, min(vmax * dt, err))
        self.position += step
        self.velocity = step / dt
        self._sync_present()


class DynamixelChain:
    """A chain of emulated servos behind one pseudo-terminal (see the module docstring)."""

    def __init__(
        self,
        servo_ids: Iterable[int],
        *,
        baudrate: int = 57600,
        initial_ticks: dict[int, int] | None = None,
    ) -> None:
        codes = {v: k for k, v in BAUD_CODES.items()}
        if baudrate not in codes:
            raise ValueError(f"baudrate: expected one of {sorted(codes)}, got {baudrate}")
        self.servos = {i: EmulatedServo(i, codes[baudrate]) for i in servo_ids}
        for i, ticks in (initial_ticks or {}).items():
            s = self.servos[i]
            s.position = float(ticks)
            s.reset_table()
        self._lock = threading.Lock()
        self._master, self._slave = os.openpty()
        tty.setraw(self._master)
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._parser = dp.PacketParser()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_advance = time.monotonic()
        self._speeds = _termios_speeds()
        self.instructions: dict[int, int] = {}
        self.unplugged_adapter = False

    # -- lifecycle ---------------------------------------------------------------------
    def start(self) -> DynamixelChain:
        self._thread = threading.Thread(target=self._run, name="dxl-chain", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> DynamixelChain:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- fault injection and inspection ------------------------------------------------
    def inject(self, dxl_id: int, fault: str) -> None:
        """Inject ``"no_reply"``, ``"corrupt"``, ``"overload"`` or ``"unplugged"`` on one servo."""
        if fault not in ("no_reply", "corrupt", "overload", "unplugged"):
            raise ValueError(
                f"fault: expected no_reply, corrupt, overload or unplugged, got {fault!r}"
            )
        with self._lock:
            s = self.servos[dxl_id]
            if fault == "overload":
                s.table[HARDWARE_ERROR] |= HW_ERR_OVERLOAD
                s.table[TORQUE_ENABLE] = 0  # shutdown: the servo disables its torque
            else:
                s.faults.add(fault)

    def drop_replies(self, dxl_id: int, count: int = 1) -> None:
        """Lose the status packets of one servo's next ``count`` writes (a glitch, not a fault)."""
        with self._lock:
            self.servos[dxl_id].drop_replies += int(count)

    def clear_faults(self, dxl_id: int) -> None:
        with self._lock:
            self.servos[dxl_id].faults.clear()

    def set_servo_baud(self, baudrate: int) -> None:
        """Set every servo's baud rate (EEPROM), e.g. to mismatch the adapter's."""
        codes = {v: k for k, v in BAUD_CODES.items()}
        with self._lock:
            for s in self.servos.values():
                s.baud_code = codes[baudrate]
                s.table[BAUD_RATE] = codes[baudrate]

    def unplug_adapter(self) -> None:
        """Close the pty master: the SDK's next read or write fails with EIO."""
        self.unplugged_adapter = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        try:
            os.close(self._master)
        except OSError:
            pass

    def position_ticks(self, dxl_id: int) -> float:
        with self._lock:
            return self.servos[dxl_id].position

    def goal_writes_after(self, t_monotonic: float) -> int:
        """Goal-position writes received (any servo) after host time ``t_monotonic``."""
        with self._lock:
            return sum(1 for s in self.servos.values() for t, _ in s.goal_writes if t > t_monotonic)

    # -- the bus -----------------------------------------------------------------------
    def _port_baud(self) -> int | None:
        try:
            speed = termios.tcgetattr(self._slave)[4]
        except termios.error:
            return None
        return self._speeds.get(speed)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._master], [], [], 0.002)
            except (OSError, ValueError):
                return
            now = time.monotonic()
            with self._lock:
                dt = now - self._last_advance
                self._last_advance = now
                for s in self.servos.values():
                    s.advance(dt, now, bus_pending=bool(ready))
            if not ready:
                continue
            try:
                data = os.read(self._master, 4096)
            except OSError:
                time.sleep(0.002)
                continue
            port_baud = self._port_baud()
            for pkt in self._parser.feed(data):
                self.instructions[pkt.instruction] = self.instructions.get(pkt.instruction, 0) + 1
                with self._lock:
                    replies = self._handle(pkt, port_baud, time.monotonic())
                for r in replies:
                    try:
                        os.write(self._master, r)
                    except OSError:
                        return

    def _listening(self, port_baud: int | None) -> list[EmulatedServo]:
        """Servos that can hear the adapter (plugged in, same baud rate)."""
        return [
            s
            for s in self.servos.values()
            if "unplugged" not in s.faults
            and (port_baud is None or BAUD_CODES[s.baud_code] == port_baud)
        ]

    def _status(self, s: EmulatedServo, error: int, params: bytes = b"") -> bytes | None:
        if "no_reply" in s.faults:
            return None
        if s.table[HARDWARE_ERROR]:
            error |= dp.ERR_ALERT
        pkt = dp.build_status(s.dxl_id, error, params)
        if "corrupt" in s.faults:
            pkt = pkt[:-2] + bytes([pkt[-2] ^ 0xFF, pkt[-1]])
        return pkt

    def _handle(self, pkt: dp.Packet, port_baud: int | None, now: float) -> list[bytes]:
        by_id = {s.dxl_id: s for s in self._listening(port_baud)}
        for s in by_id.values():
            if pkt.dxl_id in (s.dxl_id, dp.BROADCAST_ID):
                s.last_contact = now
        out: list[bytes | None] = []
        ins, p = pkt.instruction, pkt.params
        if ins == dp.SYNC_WRITE and len(p) >= 4:
            addr, size = struct.unpack_from("<HH", p)
            for k in range(4, len(p) - size + 1, size + 1):
                s = by_id.get(p[k])
                if s is not None:
                    s.last_contact = now
                    self._write(s, addr, p[k + 1 : k + 1 + size], now)
            return []
        if ins == dp.SYNC_READ and len(p) >= 4:
            addr, size = struct.unpack_from("<HH", p)
            for dxl_id in p[4:]:
                s = by_id.get(dxl_id)
                if s is None:
                    break  # later servos wait for the missing reply and stay silent
                s.last_contact = now
                reply = self._status(s, 0, bytes(s.table[addr : addr + size]))
                if reply is None:
                    break
                out.append(reply)
            return [r for r in out if r is not None]
        if pkt.dxl_id == dp.BROADCAST_ID:
            targets = list(by_id.values())
        else:
            targets = [by_id[pkt.dxl_id]] if pkt.dxl_id in by_id else []
        for s in targets:
            out.append(self._single(s, ins, p, now))
        return [r for r in out if r is not None]

    def _single(self, s: EmulatedServo, ins: int, p: bytes, now: float) -> bytes | None:
        if ins == dp.PING:
            return self._status(s, 0, struct.pack("<HB", s.get(MODEL_NUMBER, 2), s.table[FIRMWARE]))
        if ins == dp.READ and len(p) >= 4:
            addr, size = struct.unpack_from("<HH", p)
            if addr + size > 256:
                return self._status(s, dp.ERR_DATA_LENGTH)
            return self._status(s, 0, bytes(s.table[addr : addr + size]))
        if ins == dp.WRITE and len(p) >= 2:
            addr = struct.unpack_from("<H", p)[0]
            err = self._write(s, addr, p[2:], now)
            if s.drop_replies > 0:  # the write took effect; its status packet is lost
                s.drop_replies -= 1
                return None
            return self._status(s, err)
        if ins == dp.REBOOT:
            reply = self._status(s, 0)
            s.watchdog_tripped = False
            s.reset_table()
            return reply
        return self._status(s, dp.ERR_INSTRUCTION)

    def _write(self, s: EmulatedServo, addr: int, data: bytes, now: float) -> int:
        if addr + len(data) > 256:
            return dp.ERR_DATA_LENGTH
        if addr < EEPROM_END and s.table[TORQUE_ENABLE]:
            return dp.ERR_ACCESS  # EEPROM is locked while torque is on
        if addr == BUS_WATCHDOG and data[:1] == b"\x00":
            s.watchdog_tripped = False
        if addr <= GOAL_POSITION < addr + len(data):
            if s.watchdog_tripped:
                return dp.ERR_DATA_RANGE
            s.goal_writes.append(
                (now, int.from_bytes(data[GOAL_POSITION - addr :][:4], "little", signed=True))
            )
        if addr == TORQUE_ENABLE and data[:1] == b"\x01" and s.table[HARDWARE_ERROR]:
            return dp.ERR_RESULT_FAIL  # torque stays off until a reboot clears the error
        s.table[addr : addr + len(data)] = data
        if addr <= BAUD_RATE < addr + len(data):
            s.baud_code = s.table[BAUD_RATE]
        if addr <= TORQUE_ENABLE < addr + len(data) and s.table[TORQUE_ENABLE]:
            # Torque on: the goal starts where the servo is, as on a real X-series servo.
            if not addr <= GOAL_POSITION < addr + len(data):
                s.put(GOAL_POSITION, 4, int(round(s.position)))
        return 0
