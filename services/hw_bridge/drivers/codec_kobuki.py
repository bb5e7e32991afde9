"""The Kobuki base's serial protocol, without a serial port, and odometry from its encoder ticks.

Reference: Yujin Robot, "Kobuki Protocol Specification" (kobuki_driver's "Appendix: Protocol
Specification"):
- A packet is ``AA 55`` + length (of the payload) + payload + checksum, the checksum the XOR of
  the length byte and every payload byte; the payload is sub-payloads ``id, length, data``,
  little-endian.
- Commands: Base Control (id 1, 4 bytes: speed [mm/s] int16, radius [mm] int16; radius 0 drives
  straight, radius 1 turns in place with ``speed`` the wheel speed, otherwise ``speed`` is the
  speed of the wheel farther from the turning centre) and Request Extra (id 9, 2 bytes of flags:
  1 hardware version, 2 firmware version, 8 unique device id).
- Feedback, every 20 ms: Basic Sensor Data (id 1, 15 bytes: time stamp [ms] uint16, bumper,
  wheel drop, cliff, left and right encoder uint16 ticks, left and right PWM int8, buttons,
  charger, battery [0.1 V], over-current flags), Inertial Sensor Data (id 4, 7 bytes: heading
  [0.01 deg] int16, its rate [0.01 deg/s] int16, 3 unused), Firmware Version (id 11, 4 bytes:
  patch, minor, major, 0).
- The wheels: 2578.33 encoder ticks per turn, radius 35 mm, 230 mm apart (kobuki_driver's
  parameters).
Differential-drive odometry: each wheel's arc from its tick delta (16-bit wrap), the midpoint
integration of the unicycle.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

HEADER = b"\xaa\x55"
ID_BASE_CONTROL, ID_REQUEST_EXTRA = 1, 9
ID_BASIC, ID_INERTIAL, ID_FIRMWARE = 1, 4, 11
TICKS_PER_REV = 2578.33
WHEEL_RADIUS_M = 0.035
WHEELBASE_M = 0.230


class KobukiError(ValueError):
    """A malformed Kobuki packet."""


def checksum(body: bytes) -> int:
    c = 0
    for b in body:
        c ^= b
    return c


def packet(payload: bytes) -> bytes:
    if not 0 < len(payload) < 256:
        raise KobukiError(f"payload of {len(payload)} bytes")
    body = bytes([len(payload)]) + payload
    return HEADER + body + bytes([checksum(body)])


def sub_payload(pid: int, data: bytes) -> bytes:
    return bytes([pid, len(data)]) + data


def find_packet(buf: bytes | bytearray) -> tuple[bytes | None, int, bool]:
    """(payload of the first whole packet, bytes consumed, whether a packet failed its checksum).

    Consumed 0: wait for more bytes. Payload None with consumed > 0: bytes before a header, or a
    header whose packet failed its checksum (then only the header is dropped: the real start may
    lie inside it)."""
    i = buf.find(HEADER)
    if i < 0:
        keep = 1 if buf[-1:] == HEADER[:1] else 0  # a header may be split across reads
        return None, len(buf) - keep, False
    if i > 0:
        return None, i, False
    if len(buf) < 3:
        return None, 0, False
    n = buf[2]
    if len(buf) < 4 + n:
        return None, 0, False
    body = bytes(buf[2 : 3 + n])
    if checksum(body) != buf[3 + n]:
        return None, 2, True
    return body[1:], 4 + n, False


def sub_payloads(payload: bytes) -> list[tuple[int, bytes]]:
    out, i = [], 0
    while i < len(payload):
        if i + 2 > len(payload) or i + 2 + payload[i + 1] > len(payload):
            raise KobukiError(f"sub-payload at {i} overruns the payload of {len(payload)} bytes")
        n = payload[i + 1]
        out.append((payload[i], payload[i + 2 : i + 2 + n]))
        i += 2 + n
    return out


# -- commands --------------------------------------------------------------------------------------
def speed_radius(v_mps: float, w_rps: float, wheelbase_m: float = WHEELBASE_M) -> tuple[int, int]:
    """Base Control arguments for body velocities (the protocol's three cases)."""
    b_mm = wheelbase_m * 1000.0
    if abs(w_rps) < 1e-4:
        return _i16(v_mps * 1000.0), 0
    radius_mm = v_mps * 1000.0 / w_rps
    if abs(v_mps) < 1e-4 or abs(radius_mm) <= 1.0:
        return _i16(b_mm / 2.0 * w_rps), 1
    if abs(radius_mm) > 32767:
        return _i16(v_mps * 1000.0), 0
    outer_mm = radius_mm + math.copysign(b_mm / 2.0, radius_mm)
    return _i16(outer_mm * w_rps), int(round(radius_mm))


def body_velocity(
    speed_mm_s: int, radius_mm: int, wheelbase_m: float = WHEELBASE_M
) -> tuple[float, float]:
    """The inverse of ``speed_radius``: (v [m/s], w [rad/s]) the base will drive."""
    b_mm = wheelbase_m * 1000.0
    if radius_mm == 0:
        return speed_mm_s / 1000.0, 0.0
    if radius_mm == 1:
        return 0.0, speed_mm_s / (b_mm / 2.0)
    w = speed_mm_s / (radius_mm + math.copysign(b_mm / 2.0, radius_mm))
    return radius_mm * w / 1000.0, w


def _i16(x: float) -> int:
    return max(-32768, min(32767, int(round(x))))


def base_control(speed_mm_s: int, radius_mm: int) -> bytes:
    return packet(sub_payload(ID_BASE_CONTROL, struct.pack("<hh", speed_mm_s, radius_mm)))


def request_extra(flags: int) -> bytes:
    return packet(sub_payload(ID_REQUEST_EXTRA, struct.pack("<H", flags)))


# -- feedback --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BasicSensorData:
    timestamp_ms: int
    left_ticks: int
    right_ticks: int
    bumper: int = 0
    wheel_drop: int = 0
    cliff: int = 0
    left_pwm: int = 0
    right_pwm: int = 0
    buttons: int = 0
    charger: int = 0
    battery_dv: int = 160
    over_current: int = 0

    FMT = "<HBBBHHbbBBBB"

    def encode(self) -> bytes:
        return sub_payload(
            ID_BASIC,
            struct.pack(
                self.FMT,
                self.timestamp_ms & 0xFFFF,
                self.bumper,
                self.wheel_drop,
                self.cliff,
                self.left_ticks & 0xFFFF,
                self.right_ticks & 0xFFFF,
                self.left_pwm,
                self.right_pwm,
                self.buttons,
                self.charger,
                self.battery_dv,
                self.over_current,
            ),
        )

    @classmethod
    def decode(cls, data: bytes) -> BasicSensorData:
        if len(data) != 15:
            raise KobukiError(f"basic sensor data of {len(data)} bytes (15 expected)")
        t, bump, drop, cliff, le, re, lp, rp, btn, chg, bat, oc = struct.unpack(cls.FMT, data)
        return cls(t, le, re, bump, drop, cliff, lp, rp, btn, chg, bat, oc)


def inertial(heading_cdeg: int, rate_cdeg_s: int) -> bytes:
    return sub_payload(
        ID_INERTIAL, struct.pack("<hhBBB", _i16(heading_cdeg), _i16(rate_cdeg_s), 0, 0, 0)
    )


def decode_inertial(data: bytes) -> tuple[float, float]:
    """(heading [rad], rate [rad/s])."""
    if len(data) != 7:
        raise KobukiError(f"inertial data of {len(data)} bytes (7 expected)")
    h, r = struct.unpack("<hh", data[:4])
    return math.radians(h / 100.0), math.radians(r / 100.0)


def firmware(major: int, minor: int, patch: int) -> bytes:
    return sub_payload(ID_FIRMWARE, bytes([patch, minor, major, 0]))


# -- odometry --------------------------------------------------------------------------------------
@dataclass
class DiffDriveOdometry:
    """Pose in the ``odom`` frame (the first reading is the origin) from 16-bit encoder counts."""

    ticks_per_rev: float = TICKS_PER_REV
    wheel_radius_m: float = WHEEL_RADIUS_M
    wheelbase_m: float = WHEELBASE_M
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    v_mps: float = 0.0
    w_rps: float = 0.0
    _last: tuple[int, int, int] | None = None  # (left, right, timestamp_ms)

    def rebase(self) -> None:
        """Forget the last counts (after a reconnect): the next reading continues the pose."""
        self._last = None

    def update(self, d: BasicSensorData) -> bool:
        """Integrate one reading; False for the first one (it only sets the reference)."""
        if self._last is None:
            self._last = (d.left_ticks, d.right_ticks, d.timestamp_ms)
            return False
        ll, lr, lt = self._last
        self._last = (d.left_ticks, d.right_ticks, d.timestamp_ms)
        m = 2.0 * math.pi * self.wheel_radius_m / self.ticks_per_rev
        dl = _wrap16(d.left_ticks - ll) * m
        dr = _wrap16(d.right_ticks - lr) * m
        ds, dth = (dl + dr) / 2.0, (dr - dl) / self.wheelbase_m
        mid = self.yaw + dth / 2.0
        self.x += ds * math.cos(mid)
        self.y += ds * math.sin(mid)
        self.yaw = math.atan2(math.sin(self.yaw + dth), math.cos(self.yaw + dth))
        dt = ((d.timestamp_ms - lt) & 0xFFFF) / 1000.0
        if dt > 0:
            self.v_mps, self.w_rps = ds / dt, dth / dt
        return True


def _wrap16(d: int) -> int:
    d &= 0xFFFF
    return d - 0x10000 if d >= 0x8000 else d
