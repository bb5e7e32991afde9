"""Slamtec RPLIDAR serial protocol (A1 / A2 / S series), without a serial port.

Reference: Slamtec, "RPLIDAR Interface Protocol and Application Notes" (LR001):
- "Request packet": ``A5 cmd`` or, for commands with a payload (bit 7 of cmd set),
  ``A5 cmd size payload checksum`` where the checksum is the XOR of every byte before it
  (the document's EXPRESS_SCAN example: ``A5 82 05 00 00 00 00 00 22``).
- "Response descriptor": ``A5 5A`` + 30-bit length and 2-bit send mode (little-endian 32 bits)
  + data type; SCAN answers type 0x81 length 5 "multiple", EXPRESS_SCAN type 0x82 length 84,
  GET_INFO 0x04 (20 bytes), GET_HEALTH 0x06 (3 bytes), GET_SAMPLERATE 0x15 (4 bytes).
- "SCAN" node (5 bytes): quality(6) | !S | S, angle_q6 (15 bits) << 1 | C (C = 1),
  distance_q2 (16 bits); angle [deg] = angle_q6 / 64, distance [mm] = distance_q2 / 4, 0 = invalid.
- "EXPRESS_SCAN" capsule (84 bytes): sync nibbles 0xA / 0x5 with the checksum (XOR of bytes
  2..83) in the low nibbles, start angle ω (q6, 15 bits) | S << 15, then 16 cabins of 5 bytes:
  two 14-bit distances [mm] each with 2 high bits of its Δθ, and a byte with both Δθ's low
  nibbles; Δθ is q3 degrees. Sample k of a capsule lies at
  ω_i + AngleDiff(ω_i, ω_i+1) / 32 · k − Δθ_k, so a capsule is decoded once the next arrives.
  (Δθ taken as the unsigned 6-bit value subtracted, as Slamtec's SDK reads it.)
Vectorised with numpy: a revolution is a few hundred nodes.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

SYNC, SYNC2 = 0xA5, 0x5A
CMD_STOP, CMD_RESET, CMD_SCAN, CMD_FORCE_SCAN = 0x25, 0x40, 0x20, 0x21
CMD_EXPRESS_SCAN, CMD_GET_INFO, CMD_GET_HEALTH, CMD_GET_SAMPLERATE = 0x82, 0x50, 0x52, 0x59
TYPE_SCAN, TYPE_EXPRESS, TYPE_INFO, TYPE_HEALTH, TYPE_SAMPLERATE = 0x81, 0x82, 0x04, 0x06, 0x15
MODE_SINGLE, MODE_MULTIPLE = 0x0, 0x1
NODE_LEN, CAPSULE_LEN, DESCRIPTOR_LEN = 5, 84, 7
CABINS = 16


class RplidarError(ValueError):
    """A malformed RPLIDAR packet."""


def request(cmd: int, payload: bytes = b"") -> bytes:
    if not payload:
        return bytes([SYNC, cmd])
    body = bytes([SYNC, cmd, len(payload)]) + payload
    c = 0
    for b in body:
        c ^= b
    return body + bytes([c])


def parse_request(buf: bytes | bytearray) -> tuple[int, bytes, int] | None:
    """(cmd, payload, bytes used) of the first complete request in ``buf``; None while incomplete.
    A payload with a wrong checksum raises RplidarError (with the bytes used in ``args[1]``)."""
    i = buf.find(bytes([SYNC]))
    if i < 0 or len(buf) < i + 2:
        return None
    cmd = buf[i + 1]
    if not cmd & 0x80:
        return cmd, b"", i + 2
    if len(buf) < i + 3 or len(buf) < i + 4 + buf[i + 2]:
        return None
    n = buf[i + 2]
    body = bytes(buf[i : i + 3 + n])
    c = 0
    for b in body:
        c ^= b
    if c != buf[i + 3 + n]:
        raise RplidarError(f"request {cmd:#x}: checksum {buf[i + 3 + n]:#x} != {c:#x}", i + 4 + n)
    return cmd, body[3:], i + 4 + n


def descriptor(length: int, mode: int, data_type: int) -> bytes:
    return (
        bytes([SYNC, SYNC2])
        + struct.pack("<I", (length & 0x3FFFFFFF) | (mode << 30))
        + bytes([data_type])
    )


def parse_descriptor(b: bytes) -> tuple[int, int, int]:
    """(length, send mode, data type) of a 7-byte response descriptor."""
    if len(b) != DESCRIPTOR_LEN or b[0] != SYNC or b[1] != SYNC2:
        raise RplidarError(f"not a response descriptor: {bytes(b).hex()}")
    word = struct.unpack("<I", b[2:6])[0]
    return word & 0x3FFFFFFF, word >> 30, b[6]


# -- SCAN nodes ------------------------------------------------------------------------------------
def encode_nodes(
    angle_deg: np.ndarray, dist_mm: np.ndarray, quality: np.ndarray, start: np.ndarray
) -> bytes:
    a = np.round(np.asarray(angle_deg) * 64).astype(np.int64) % (360 * 64)
    d = np.clip(np.round(np.asarray(dist_mm) * 4), 0, 0xFFFF).astype(np.int64)
    s = np.asarray(start, bool).astype(np.int64)
    out = np.empty((len(a), NODE_LEN), np.uint8)
    out[:, 0] = (np.asarray(quality, np.int64) & 0x3F) << 2 | (1 - s) << 1 | s
    out[:, 1] = (a & 0x7F) << 1 | 1
    out[:, 2] = a >> 7
    out[:, 3] = d & 0xFF
    out[:, 4] = d >> 8
    return out.tobytes()


def node_ok(b: np.ndarray) -> np.ndarray:
    """Per node (rows of 5 bytes): S and !S differ and the check bit C is set."""
    return (((b[:, 0] ^ (b[:, 0] >> 1)) & 1) == 1) & ((b[:, 1] & 1) == 1)


def decode_nodes(data: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(angle [deg], distance [mm], quality, start flag) of whole 5-byte nodes (call node_ok
    first)."""
    b = np.frombuffer(data, np.uint8).reshape(-1, NODE_LEN).astype(np.int64)
    angle = ((b[:, 1] >> 1) | (b[:, 2] << 7)) / 64.0
    dist = (b[:, 3] | (b[:, 4] << 8)) / 4.0
    return angle, dist, b[:, 0] >> 2, (b[:, 0] & 1).astype(bool)


# -- EXPRESS_SCAN capsules -------------------------------------------------------------------------
def capsule_checksum(body: bytes) -> int:
    c = 0
    for b in body:
        c ^= b
    return c


def encode_capsule(
    start_angle_deg: float, dist_mm: np.ndarray, dtheta_q3: np.ndarray, new_scan: bool = False
) -> bytes:
    """One capsule of 32 samples (distances [mm], 14 bits; Δθ in 1/8 deg, 0..63)."""
    d = np.clip(np.round(np.asarray(dist_mm)), 0, 0x3FFF).astype(np.int64)
    t = np.asarray(dtheta_q3, np.int64) & 0x3F
    if d.shape != (2 * CABINS,) or t.shape != (2 * CABINS,):
        raise RplidarError("a capsule holds 32 distances and 32 angle offsets")
    w = (d << 2) | (t >> 4)
    cab = np.empty((CABINS, 5), np.uint8)
    cab[:, 0] = w[0::2] & 0xFF
    cab[:, 1] = w[0::2] >> 8
    cab[:, 2] = w[1::2] & 0xFF
    cab[:, 3] = w[1::2] >> 8
    cab[:, 4] = (t[0::2] & 0xF) | ((t[1::2] & 0xF) << 4)
    start_q6 = int(round(start_angle_deg * 64)) % (360 * 64)
    body = struct.pack("<H", start_q6 | (0x8000 if new_scan else 0)) + cab.tobytes()
    c = capsule_checksum(body)
    return bytes([0xA0 | (c & 0xF), 0x50 | (c >> 4)]) + body


@dataclass(frozen=True)
class Capsule:
    start_deg: float
    new_scan: bool
    dist_mm: np.ndarray  # 32
    dtheta_deg: np.ndarray  # 32


def parse_capsule(b: bytes) -> Capsule:
    if len(b) != CAPSULE_LEN or b[0] >> 4 != 0xA or b[1] >> 4 != 0x5:
        raise RplidarError("capsule sync nibbles missing")
    c = capsule_checksum(b[2:])
    if c != ((b[0] & 0xF) | ((b[1] & 0xF) << 4)):
        raise RplidarError(f"capsule checksum {c:#x} does not match")
    word = struct.unpack("<H", b[2:4])[0]
    cab = np.frombuffer(b[4:], np.uint8).reshape(CABINS, 5).astype(np.int64)
    w1 = cab[:, 0] | (cab[:, 1] << 8)
    w2 = cab[:, 2] | (cab[:, 3] << 8)
    t1 = (cab[:, 4] & 0xF) | ((w1 & 0x3) << 4)
    t2 = (cab[:, 4] >> 4) | ((w2 & 0x3) << 4)
    dist = np.stack([w1 >> 2, w2 >> 2], axis=1).reshape(-1).astype(float)
    dth = np.stack([t1, t2], axis=1).reshape(-1) / 8.0
    return Capsule((word & 0x7FFF) / 64.0, bool(word & 0x8000), dist, dth)


def capsule_angles(cur: Capsule, nxt: Capsule) -> np.ndarray:
    """Angles [deg, 0..360) of ``cur``'s 32 samples, from its start angle and the next capsule's."""
    diff = nxt.start_deg - cur.start_deg
    if diff < 0:
        diff += 360.0
    k = np.arange(2 * CABINS)
    return (cur.start_deg + diff / (2 * CABINS) * k - cur.dtheta_deg) % 360.0


# -- small answers ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class DeviceInfo:
    model: int
    firmware: tuple[int, int]  # (major, minor)
    hardware: int
    serial: bytes

    def encode(self) -> bytes:
        return bytes([self.model, self.firmware[1], self.firmware[0], self.hardware]) + self.serial[
            :16
        ].ljust(16, b"\0")

    @classmethod
    def decode(cls, b: bytes) -> DeviceInfo:
        if len(b) != 20:
            raise RplidarError(f"GET_INFO answer of {len(b)} bytes")
        return cls(b[0], (b[2], b[1]), b[3], bytes(b[4:20]))

    @property
    def series(self) -> str:
        """Slamtec's model byte: the high nibble is the series (1 A1, 2 A2, 3 A3, 6 S1, ...)."""
        return {1: "A1", 2: "A2", 3: "A3", 6: "S1", 7: "S2", 8: "S3"}.get(
            self.model >> 4, f"model {self.model:#x}"
        )

    @property
    def range_max_m(self) -> float:
        return {"A1": 12.0, "A2": 16.0, "A3": 25.0, "S1": 40.0, "S2": 30.0, "S3": 40.0}.get(
            self.series, 12.0
        )


def encode_health(status: int, error_code: int = 0) -> bytes:
    return struct.pack("<BH", status, error_code)


def decode_health(b: bytes) -> tuple[int, int]:
    """(status: 0 good, 1 warning, 2 error; error code)."""
    if len(b) != 3:
        raise RplidarError(f"GET_HEALTH answer of {len(b)} bytes")
    s, e = struct.unpack("<BH", b)
    return s, e


def encode_samplerate(standard_us: int, express_us: int) -> bytes:
    return struct.pack("<HH", standard_us, express_us)


def decode_samplerate(b: bytes) -> tuple[int, int]:
    if len(b) != 4:
        raise RplidarError(f"GET_SAMPLERATE answer of {len(b)} bytes")
    return struct.unpack("<HH", b)
