"""Dynamixel X-series (Protocol 2.0, XM430 control table) arm driver via ``dynamixel_sdk``.

Each cycle: one sync read of Realtime Tick..Present Position (addresses 120-135) and one of
Hardware Error Status (70); targets go out as one sync write of Goal Position (116). The
servos run in position mode with a profile velocity and acceleration from the robot model,
and the bus watchdog (98), armed with the first target, makes every servo stop by itself
if the host stops talking. One lost reply in a row is tolerated (the stale reading is
returned and the monitor's freshness check keeps counting); two raise.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hw.drivers.base import ArmDriver, ArmState, ConnectTimeout, DriverError, StopOutcome

ADDR_OPERATING_MODE = 11
ADDR_TORQUE_ENABLE = 64
ADDR_HARDWARE_ERROR = 70
ADDR_BUS_WATCHDOG = 98
ADDR_PROFILE_ACCELERATION = 108
ADDR_PROFILE_VELOCITY = 112
ADDR_GOAL_POSITION = 116
ADDR_REALTIME_TICK = 120
ADDR_PRESENT_POSITION = 132
STATE_BLOCK = (ADDR_REALTIME_TICK, 16)  # tick(2) moving(1) status(1) pwm(2) cur(2) vel(4) pos(4)
ERROR_BLOCK = (ADDR_HARDWARE_ERROR, ADDR_BUS_WATCHDOG - ADDR_HARDWARE_ERROR + 1)
WATCHDOG_EXPIRED = 0xFF
POSITION_MODE = 3
SETUP_TRIES = 3  # a setup write whose status packet is lost is sent again, up to 3 times
TICKS_PER_REV = 4096
CENTER_TICKS = 2048
VELOCITY_UNIT_RPM = 0.229
ACCELERATION_UNIT_RPM2 = 214.577
WATCHDOG_UNIT_S = 0.020

HARDWARE_ERROR_BITS = {
    0: "input voltage error",
    2: "overheating",
    3: "motor encoder error",
    4: "electrical shock",
    5: "overload",
}


def hardware_error_text(bits: int) -> str:
    """Readable names of the set Hardware Error Status bits."""
    names = [name for bit, name in HARDWARE_ERROR_BITS.items() if bits & (1 << bit)]
    return ", ".join(names) or f"unknown error bits 0x{bits:02x}"


@dataclass(frozen=True)
class ServoJoint:
    """How one joint maps onto one servo.

    ``ticks = center + direction * (q - zero_offset_rad) * gear_ratio * 4096 / (2 pi)``

    Attributes:
        servo_id: bus id.
        zero_offset_rad: joint angle at which the servo reads its centre (2048).
        direction: +1 or -1.
        gear_ratio: servo revolutions per joint revolution.
    """

    servo_id: int
    zero_offset_rad: float = 0.0
    direction: int = 1
    gear_ratio: float = 1.0

    def __post_init__(self) -> None:
        if self.direction not in (1, -1):
            raise ValueError(f"direction: expected +1 or -1, got {self.direction}")
        if not self.gear_ratio > 0:
            raise ValueError(f"gear_ratio: expected a positive number, got {self.gear_ratio}")

    @property
    def ticks_per_rad(self) -> float:
        return self.gear_ratio * TICKS_PER_REV / (2 * math.pi)

    def to_ticks(self, q_rad: float) -> int:
        """Joint angle (rad) to servo position (ticks, rounded)."""
        return int(
            round(
                CENTER_TICKS + self.direction * (q_rad - self.zero_offset_rad) * self.ticks_per_rad
            )
        )

    def to_radians(self, ticks: float) -> float:
        """Servo position (ticks) to joint angle (rad)."""
        return self.zero_offset_rad + self.direction * (ticks - CENTER_TICKS) / self.ticks_per_rad

    def velocity_units(self, rad_s: float) -> int:
        """Joint speed (rad/s) in Profile Velocity units (0.229 rev/min), at least 1."""
        rpm = rad_s * self.gear_ratio * 60 / (2 * math.pi)
        return max(1, int(rpm / VELOCITY_UNIT_RPM))

    def acceleration_units(self, rad_s2: float) -> int:
        """Joint acceleration (rad/s^2) in Profile Acceleration units (214.577 rev/min^2)."""
        rpm2 = rad_s2 * self.gear_ratio * 3600 / (2 * math.pi)
        return max(1, int(rpm2 / ACCELERATION_UNIT_RPM2))


class DynamixelDriver(ArmDriver):
    """A chain of X-series servos as one arm.

    Args:
        port: serial device (U2D2: ``/dev/ttyUSB0``; emulator: its pty path).
        joints: one :class:`ServoJoint` per joint, in joint order.
        joint_names: joint names.
        baudrate: bus baud rate (the servos' Baud Rate setting).
        rate_hz: command rate; the bus must sustain it (check ``report.late_cycles``).
        max_velocity, max_acceleration: per-joint profile limits (rad/s, rad/s^2).
        watchdog_s: bus watchdog period (multiple of 20 ms); 0 disables it.
        stop_mode: ``"hold"`` (goal = present position, torque stays on: an arm near a
            person must not fall) or ``"torque_off"``.
    """

    def __init__(
        self,
        port: str,
        joints: Sequence[ServoJoint],
        joint_names: Sequence[str],
        *,
        baudrate: int = 57600,
        rate_hz: float = 100.0,
        max_velocity: Sequence[float] | None = None,
        max_acceleration: Sequence[float] | None = None,
        watchdog_s: float = 0.1,
        stop_mode: str = "hold",
    ) -> None:
        super().__init__()
        if len(joints) != len(joint_names):
            raise ValueError(
                f"expected one ServoJoint per joint ({len(joint_names)}), got {len(joints)}"
            )
        if stop_mode not in ("hold", "torque_off"):
            raise ValueError(f"stop_mode: expected 'hold' or 'torque_off', got {stop_mode!r}")
        self.port = port
        self.joints = tuple(joints)
        self.joint_names = tuple(joint_names)
        self.baudrate = baudrate
        self._rate_hz = float(rate_hz)
        n = len(self.joints)
        self.max_velocity = (
            np.full(n, 2.0) if max_velocity is None else np.asarray(max_velocity, float)
        )
        self.max_acceleration = (
            np.full(n, 10.0) if max_acceleration is None else np.asarray(max_acceleration, float)
        )
        self.watchdog_s = watchdog_s
        self.stop_mode = stop_mode
        self._port = None
        self._packet = None
        self._sync_write = None
        self._sync_read = None
        self._error_read = None
        self._tick_base = 0.0
        self._last_tick: int | None = None
        self._watchdog_write = None
        self._watchdog_armed = False
        self._read_failures = 0
        self._last_state: ArmState | None = None
        self.tolerated_read_failures = 1

    @classmethod
    def for_model(cls, port: str, model, *, baudrate: int, **options) -> DynamixelDriver:
        """The driver of a Dynamixel robot model: its servo ids (:func:`joints_for_model`),
        joint names, controller rate and velocity / acceleration limits; ``options`` as the
        constructor takes them (``watchdog_s``, ``stop_mode``)."""
        return cls(
            port,
            joints_for_model(model),
            model.joint_names,
            baudrate=baudrate,
            rate_hz=model.controller_rate_hz,
            max_velocity=model.max_velocity,
            max_acceleration=model.max_acceleration,
            **options,
        )

    @property
    def rate_hz(self) -> float:
        return self._rate_hz

    # -- helpers -----------------------------------------------------------------------
    def _check(self, what: str, dxl_id: int, comm: int, err: int) -> None:
        from dynamixel_sdk import COMM_SUCCESS

        if comm != COMM_SUCCESS:
            raise DriverError(f"servo {dxl_id}: {what}: {self._packet.getTxRxResult(comm)}")
        if err & 0x7F:
            raise DriverError(f"servo {dxl_id}: {what}: {self._packet.getRxPacketError(err)}")

    def _write1(self, dxl_id: int, addr: int, value: int, what: str, tries: int = 1) -> None:
        self._write(self._packet.write1ByteTxRx, dxl_id, addr, value, what, tries)

    def _write4(self, dxl_id: int, addr: int, value: int, what: str, tries: int = 1) -> None:
        self._write(self._packet.write4ByteTxRx, dxl_id, addr, value, what, tries)

    def _write(self, send, dxl_id: int, addr: int, value: int, what: str, tries: int) -> None:
        """One register write; a lost status packet is retried up to ``tries`` times in all.

        Setup writes are idempotent, so a reply lost to a glitch (or to a loaded host that
        read the port late) is worth a second try; a servo that answers with an error is not.
        """
        from dynamixel_sdk import COMM_RX_TIMEOUT

        for attempt in range(tries):
            comm, err = send(self._port, dxl_id, addr, value)
            if comm != COMM_RX_TIMEOUT or attempt == tries - 1:
                break
        self._check(what, dxl_id, comm, err)

    # -- ArmDriver ---------------------------------------------------------------------
    def connect(self, timeout_s: float = 5.0) -> None:
        """Open the port, ping every servo, configure position mode, profiles, watchdog, torque.

        Raises:
            ConnectTimeout: a servo did not answer its ping before ``timeout_s``.
            DriverError: the port cannot be opened or a servo refused a setting.
        """
        from dynamixel_sdk import (
            COMM_SUCCESS,
            GroupSyncRead,
            GroupSyncWrite,
            PacketHandler,
            PortHandler,
        )

        deadline = time.monotonic() + timeout_s
        port = PortHandler(self.port)
        try:
            opened = port.openPort()
        except Exception as exc:
            raise DriverError(f"cannot open {self.port}: {exc}") from exc
        if not opened or not port.setBaudRate(self.baudrate):
            raise DriverError(f"cannot open {self.port} at {self.baudrate} baud")
        self._port, self._packet = port, PacketHandler(2.0)
        try:
            for j in self.joints:
                while True:
                    model, comm, err = self._packet.ping(port, j.servo_id)
                    if comm == COMM_SUCCESS:
                        break
                    if time.monotonic() > deadline:
                        raise ConnectTimeout(
                            f"servo {j.servo_id} on {self.port} did not answer a ping within "
                            f"{timeout_s} s at {self.baudrate} baud "
                            f"({self._packet.getTxRxResult(comm)}); check power, id and baud rate"
                        )
                    time.sleep(0.01)
            for k, j in enumerate(self.joints):
                dxl = j.servo_id
                self._write1(dxl, ADDR_TORQUE_ENABLE, 0, "torque off", SETUP_TRIES)
                self._write1(dxl, ADDR_OPERATING_MODE, POSITION_MODE, "operating mode", SETUP_TRIES)
                self._write1(dxl, ADDR_BUS_WATCHDOG, 0, "clear bus watchdog", SETUP_TRIES)
                self._write4(
                    dxl,
                    ADDR_PROFILE_VELOCITY,
                    j.velocity_units(self.max_velocity[k]),
                    "profile velocity",
                    SETUP_TRIES,
                )
                self._write4(
                    dxl,
                    ADDR_PROFILE_ACCELERATION,
                    j.acceleration_units(self.max_acceleration[k]),
                    "profile acceleration",
                    SETUP_TRIES,
                )
            self._sync_write = GroupSyncWrite(port, self._packet, ADDR_GOAL_POSITION, 4)
            self._sync_read = GroupSyncRead(port, self._packet, *STATE_BLOCK)
            self._error_read = GroupSyncRead(port, self._packet, *ERROR_BLOCK)
            self._watchdog_write = GroupSyncWrite(port, self._packet, ADDR_BUS_WATCHDOG, 1)
            for j in self.joints:
                self._sync_read.addParam(j.servo_id)
                self._error_read.addParam(j.servo_id)
            errors = self._read_errors()
            if errors:
                raise DriverError("not enabling torque: " + "; ".join(errors))
            for j in self.joints:
                self._write1(j.servo_id, ADDR_TORQUE_ENABLE, 1, "torque on", SETUP_TRIES)
        except BaseException:
            port.closePort()
            self._port = None
            raise

    def _read_errors(self) -> list[str]:
        from dynamixel_sdk import COMM_SUCCESS

        comm = self._error_read.txRxPacket()
        if comm != COMM_SUCCESS:
            comm = self._error_read.txRxPacket()  # one retry, as for the state read
        if comm != COMM_SUCCESS:
            raise DriverError(f"hardware error read failed: {self._packet.getTxRxResult(comm)}")
        out = []
        for j in self.joints:
            bits = self._error_read.getData(j.servo_id, ADDR_HARDWARE_ERROR, 1)
            if bits:
                out.append(f"servo {j.servo_id}: {hardware_error_text(bits)}")
            if self._error_read.getData(j.servo_id, ADDR_BUS_WATCHDOG, 1) == WATCHDOG_EXPIRED:
                out.append(f"servo {j.servo_id}: bus watchdog expired (host went quiet)")
        return out

    def _arm_watchdog(self) -> None:
        """Arm the bus watchdog when streaming starts (a quiet bus before that is fine)."""
        from dynamixel_sdk import COMM_SUCCESS

        units = max(1, int(round(self.watchdog_s / WATCHDOG_UNIT_S)))
        self._watchdog_write.clearParam()
        for j in self.joints:
            self._watchdog_write.addParam(j.servo_id, [units])
        if self._watchdog_write.txPacket() != COMM_SUCCESS:
            raise DriverError("cannot arm the bus watchdog")
        self._watchdog_armed = True

    def read_state(self) -> ArmState:
        """Sync-read positions and the realtime tick, then the hardware error bits.

        A failed read raises :class:`DriverError` (the play loop stops on it).
        """
        from dynamixel_sdk import COMM_SUCCESS

        if self._port is None:
            raise DriverError("DynamixelDriver: call connect() first")
        comm = self._sync_read.txRxPacket()
        received = time.monotonic()
        if comm != COMM_SUCCESS:
            self._read_failures += 1
            if self._read_failures > self.tolerated_read_failures or self._last_state is None:
                raise DriverError(
                    f"sync read failed {self._read_failures} time(s) in a row: "
                    f"{self._packet.getTxRxResult(comm)}"
                )
            # One lost reply on a noisy bus is tolerated: the same (stale) reading comes
            # back, and the monitor's freshness check still counts the time it stands still.
            return self._last_state
        self._read_failures = 0
        q = np.zeros(len(self.joints))
        ticks = []
        for k, j in enumerate(self.joints):
            raw = self._sync_read.getData(j.servo_id, ADDR_PRESENT_POSITION, 4)
            if raw >= 1 << 31:
                raw -= 1 << 32
            q[k] = j.to_radians(raw)
            ticks.append(self._sync_read.getData(j.servo_id, ADDR_REALTIME_TICK, 2))
        faults = tuple(self._read_errors())
        self._last_state = ArmState(
            q=q,
            timestamp_s=self._unwrap_tick(ticks[0]),
            received_s=received,
            connected=True,
            protective_stop=False,
            faults=faults,
            tool_force_n=None,
        )
        return self._last_state

    def _unwrap_tick(self, tick_ms: int) -> float:
        """Realtime Tick counts ms modulo 32768; unwrap it into a monotonic clock."""
        if self._last_tick is not None and tick_ms < self._last_tick:
            self._tick_base += 32.768
        self._last_tick = tick_ms
        return self._tick_base + tick_ms / 1000.0

    def _send_ticks(self, ticks: Sequence[int]) -> None:
        from dynamixel_sdk import COMM_SUCCESS

        self._sync_write.clearParam()
        for j, t in zip(self.joints, ticks, strict=True):
            self._sync_write.addParam(j.servo_id, list(int(t).to_bytes(4, "little", signed=True)))
        comm = self._sync_write.txPacket()
        if comm != COMM_SUCCESS:
            raise DriverError(f"sync write failed: {self._packet.getTxRxResult(comm)}")

    def _send(self, q: np.ndarray) -> None:
        if self._port is None:
            raise DriverError("DynamixelDriver: call connect() first")
        if self.watchdog_s > 0 and not self._watchdog_armed:
            self._arm_watchdog()
        self._send_ticks([j.to_ticks(v) for j, v in zip(self.joints, q, strict=True)])

    def _stop(self, state: ArmState | None) -> StopOutcome:
        """Hold: goal = present position (the profile decelerates); or torque off."""
        t0 = time.monotonic()
        if self._port is None:
            return StopOutcome("none", False, 0.0, "not connected")
        if self.stop_mode == "torque_off":
            failed = []
            for j in self.joints:
                try:
                    self._write1(j.servo_id, ADDR_TORQUE_ENABLE, 0, "torque off")
                except Exception as exc:
                    failed.append(str(exc))
            return StopOutcome("torque_off", not failed, time.monotonic() - t0, "; ".join(failed))
        try:
            fresh = self.read_state()
            q = fresh.q
        except Exception as exc:
            if state is None:
                return StopOutcome(
                    "none",
                    False,
                    time.monotonic() - t0,
                    f"cannot read the servos ({exc}); the bus watchdog stops them",
                )
            q = state.q
        try:
            self._send_ticks([j.to_ticks(v) for j, v in zip(self.joints, q, strict=True)])
        except Exception as exc:
            return StopOutcome(
                "hold",
                False,
                time.monotonic() - t0,
                f"hold command failed ({exc}); the bus watchdog stops the servos",
            )
        return StopOutcome("hold", True, time.monotonic() - t0, "goal set to the present position")

    def close(self) -> None:
        """Close the port; torque stays as it is (the bus watchdog stops the servos)."""
        if self._port is not None:
            try:
                self._port.closePort()
            except Exception:
                pass
            self._port = None


def joints_for_model(model, offsets: Sequence[float] | None = None) -> list[ServoJoint]:
    """Default :class:`ServoJoint` mapping for a Dynamixel robot model (``model.servo_ids``)."""
    ids = tuple(model.servo_ids)
    if not ids:
        raise ValueError(f"robot {model.name} has no servo_ids; it is not a Dynamixel arm")
    offs = offsets if offsets is not None else [0.0] * len(ids)
    return [ServoJoint(i, zero_offset_rad=o) for i, o in zip(ids, offs, strict=True)]
