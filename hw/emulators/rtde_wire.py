"""RTDE (UR Real-Time Data Exchange, TCP 30004) framing and variable types, for the fake UR.

Packet: ``uint16 size (including this 3-byte header) | uint8 type | payload``, big-endian.
Types used: ``V`` protocol version, ``v`` controller version, ``O`` output setup (double
frequency + comma-separated names), ``I`` input setup (names), ``S`` start, ``P`` pause,
``U`` data package (recipe id + values), ``M`` text message.
"""

from __future__ import annotations

import re
import struct

REQUEST_PROTOCOL_VERSION = ord("V")
GET_URCONTROL_VERSION = ord("v")
TEXT_MESSAGE = ord("M")
DATA_PACKAGE = ord("U")
SETUP_OUTPUTS = ord("O")
SETUP_INPUTS = ord("I")
START = ord("S")
PAUSE = ord("P")

FORMATS = {
    "BOOL": "?",
    "UINT8": "B",
    "UINT32": "I",
    "UINT64": "Q",
    "INT32": "i",
    "DOUBLE": "d",
    "VECTOR3D": "3d",
    "VECTOR6D": "6d",
    "VECTOR6INT32": "6i",
    "VECTOR6UINT32": "6I",
}

_OUTPUT_TYPES = {
    "timestamp": "DOUBLE",
    "actual_execution_time": "DOUBLE",
    "robot_mode": "INT32",
    "joint_mode": "VECTOR6INT32",
    "safety_mode": "INT32",
    "safety_status": "INT32",
    "runtime_state": "UINT32",
    "robot_status_bits": "UINT32",
    "safety_status_bits": "UINT32",
    "actual_digital_input_bits": "UINT64",
    "actual_digital_output_bits": "UINT64",
    "actual_tool_accelerometer": "VECTOR3D",
    "elbow_position": "VECTOR3D",
    "elbow_velocity": "VECTOR3D",
    "payload_cog": "VECTOR3D",
    "speed_scaling": "DOUBLE",
    "target_speed_fraction": "DOUBLE",
    "actual_momentum": "DOUBLE",
    "actual_main_voltage": "DOUBLE",
    "actual_robot_voltage": "DOUBLE",
    "actual_robot_current": "DOUBLE",
    "io_current": "DOUBLE",
    "tcp_force_scalar": "DOUBLE",
    "payload": "DOUBLE",
    "analog_io_types": "UINT32",
    "standard_analog_input0": "DOUBLE",
    "standard_analog_input1": "DOUBLE",
    "standard_analog_output0": "DOUBLE",
    "standard_analog_output1": "DOUBLE",
    "euromap67_input_bits": "UINT32",
    "euromap67_output_bits": "UINT32",
    "euromap67_24V_voltage": "DOUBLE",
    "euromap67_24V_current": "DOUBLE",
    "tool_mode": "UINT32",
    "tool_analog_input_types": "UINT32",
    "tool_analog_input0": "DOUBLE",
    "tool_analog_input1": "DOUBLE",
    "tool_output_voltage": "INT32",
    "tool_output_current": "DOUBLE",
    "tool_temperature": "DOUBLE",
    "tool_output_mode": "UINT8",
    "tool_digital_output0_mode": "UINT8",
    "tool_digital_output1_mode": "UINT8",
    "output_bit_registers0_to_31": "UINT32",
    "output_bit_registers32_to_63": "UINT32",
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    "script_control_line": "UINT32",
    "collision_detection_ratio": "DOUBLE",
    "time_scale_source": "UINT32",
    "speed_slider_mask": "UINT32",
    "speed_slider_fraction": "DOUBLE",
    "standard_digital_output_mask": "UINT8",
    "standard_digital_output": "UINT8",
    "configurable_digital_output_mask": "UINT8",
    "configurable_digital_output": "UINT8",
    "tool_digital_output_mask": "UINT8",
    "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8",
    "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE",
    "standard_analog_output_1": "DOUBLE",
    "external_force_torque": "VECTOR6D",
}
_VECTOR6D = {
    "target_q",
    "target_qd",
    "target_qdd",
    "target_current",
    "target_moment",
    "actual_q",
    "actual_qd",
    "actual_current",
    "actual_current_window",
    "joint_control_output",
    "actual_TCP_pose",
    "actual_TCP_speed",
    "actual_TCP_force",
    "target_TCP_pose",
    "target_TCP_speed",
    "joint_temperatures",
    "actual_joint_voltage",
    "payload_inertia",
    "ft_raw_wrench",
    "joint_position_deviation_ratio",
    "actual_current_as_torque",
    "target_current_as_torque",
    "joint_max_temperature",
}
_REGISTER = re.compile(r"^(input|output)_(int|double|bit)_register_(\d+)$")


def variable_type(name: str) -> str | None:
    """The RTDE type of a variable name, or ``None`` if this emulator does not know it."""
    if name in _VECTOR6D:
        return "VECTOR6D"
    if name in _OUTPUT_TYPES:
        return _OUTPUT_TYPES[name]
    m = _REGISTER.match(name)
    if m:
        kind, index = m.group(2), int(m.group(3))
        if kind == "int" and index < 48:
            return "INT32"
        if kind == "double" and index < 48:
            return "DOUBLE"
        if kind == "bit" and 64 <= index < 128:
            return "BOOL"
    return None


def pack(kind: int, payload: bytes = b"") -> bytes:
    """One RTDE packet."""
    return struct.pack(">HB", 3 + len(payload), kind) + payload


def pack_values(types: list[str], values: list) -> bytes:
    """Big-endian values of the given RTDE types (vectors as sequences)."""
    out = bytearray()
    for t, v in zip(types, values, strict=True):
        fmt = FORMATS[t]
        if fmt[0].isdigit():
            out += struct.pack(">" + fmt, *v)
        else:
            out += struct.pack(">" + fmt, v)
    return bytes(out)


def unpack_values(types: list[str], data: bytes) -> list:
    """Parse as many values of ``types`` as ``data`` holds (a short package is allowed)."""
    values, offset = [], 0
    for t in types:
        fmt = ">" + FORMATS[t]
        size = struct.calcsize(fmt)
        if offset + size > len(data):
            break
        v = struct.unpack_from(fmt, data, offset)
        values.append(v if len(v) > 1 else v[0])
        offset += size
    return values


class PacketReader:
    """Incremental RTDE packet splitter."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        self._buf.extend(data)
        out = []
        while len(self._buf) >= 3:
            size, kind = struct.unpack_from(">HB", self._buf)
            if size < 3:
                raise ValueError(f"RTDE packet size {size} < 3")
            if len(self._buf) < size:
                break
            out.append((kind, bytes(self._buf[3:size])))
            del self._buf[:size]
        return out
