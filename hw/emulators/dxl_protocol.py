"""Dynamixel Protocol 2.0 framing: CRC-16, byte stuffing, packet building and parsing.

Packet: ``FF FF FD 00 | id | length (2, LE) | instruction | params | CRC (2, LE)``; the
length counts instruction + params (after stuffing) + CRC. Stuffing inserts an extra ``FD``
after every ``FF FF FD`` inside the instruction/params. The CRC is CRC-16 with polynomial
0x8005, initial value 0, not reflected, over the header to the last parameter.
"""

from __future__ import annotations

from dataclasses import dataclass

HEADER = bytes([0xFF, 0xFF, 0xFD, 0x00])
BROADCAST_ID = 0xFE

PING, READ, WRITE, FACTORY_RESET, REBOOT, CLEAR = 0x01, 0x02, 0x03, 0x06, 0x08, 0x10
STATUS, SYNC_READ, SYNC_WRITE, BULK_READ, BULK_WRITE = 0x55, 0x82, 0x83, 0x92, 0x93

# Status packet error field (low 7 bits) and the alert bit.
ERR_RESULT_FAIL, ERR_INSTRUCTION, ERR_CRC, ERR_DATA_RANGE = 1, 2, 3, 4
ERR_DATA_LENGTH, ERR_DATA_LIMIT, ERR_ACCESS = 5, 6, 7
ERR_ALERT = 0x80


def _crc_table() -> list[int]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return table


_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    """CRC-16 (poly 0x8005, init 0, not reflected) as Protocol 2.0 uses it."""
    crc = 0
    for b in data:
        crc = ((crc << 8) ^ _TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(payload: bytes) -> bytes:
    """Insert ``FD`` after each ``FF FF FD`` in ``payload``."""
    out = bytearray()
    for b in payload:
        out.append(b)
        if len(out) >= 3 and out[-3:] == b"\xff\xff\xfd":
            out.append(0xFD)
    return bytes(out)


def unstuff(payload: bytes) -> bytes:
    """Remove the ``FD`` stuffed after each ``FF FF FD``."""
    out = bytearray()
    i = 0
    while i < len(payload):
        out.append(payload[i])
        if len(out) >= 3 and out[-3:] == b"\xff\xff\xfd" and i + 1 < len(payload):
            if payload[i + 1] == 0xFD:
                i += 1  # skip the stuffed byte
        i += 1
    return bytes(out)


def build_packet(dxl_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A complete packet (instruction or status) with stuffing and CRC."""
    body = stuff(bytes([instruction]) + bytes(params))
    length = len(body) + 2
    head = HEADER + bytes([dxl_id, length & 0xFF, length >> 8])
    frame = head + body
    crc = crc16(frame)
    return frame + bytes([crc & 0xFF, crc >> 8])


def build_status(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    """A status packet: instruction 0x55, the error byte, then ``params``."""
    return build_packet(dxl_id, STATUS, bytes([error & 0xFF]) + bytes(params))


@dataclass(frozen=True)
class Packet:
    """A parsed packet: id, instruction and unstuffed parameters."""

    dxl_id: int
    instruction: int
    params: bytes


class PacketParser:
    """Incremental parser: feed bytes, collect packets; bad CRCs are counted and dropped."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.crc_errors = 0

    def feed(self, data: bytes) -> list[Packet]:
        self._buf.extend(data)
        packets = []
        while True:
            start = self._buf.find(HEADER)
            if start < 0:
                del self._buf[: max(0, len(self._buf) - 3)]
                return packets
            del self._buf[:start]
            if len(self._buf) < 7:
                return packets
            length = self._buf[5] | (self._buf[6] << 8)
            total = 7 + length
            if length < 3 or length > 1024:
                del self._buf[:1]
                continue
            if len(self._buf) < total:
                return packets
            frame = bytes(self._buf[:total])
            del self._buf[:total]
            crc = frame[-2] | (frame[-1] << 8)
            if crc16(frame[:-2]) != crc:
                self.crc_errors += 1
                continue
            body = unstuff(frame[7:-2])
            packets.append(Packet(frame[4], body[0], body[1:]))
