"""Slamtec RPLIDAR A1 / A2 / S series over its serial protocol (pyserial): ``driver: rplidar``.

On each connection: STOP, GET_HEALTH (an error status resets the device and reconnects),
GET_INFO (the model -> the range limit), GET_SAMPLERATE, then SCAN (5-byte nodes) or
EXPRESS_SCAN (84-byte capsules). Nodes and capsules are checked (check bits, capsule checksum);
a bad one is counted and the stream is resynchronised byte by byte. Samples are collected into
revolutions (the S flag of a node, the angle wrapping in capsules) and each revolution is
binned into a LaserScan over [-pi, pi) of ``beams`` bins (0: the first revolution's sample
count), nearest echo per bin. The device's angles run clockwise; the scan's counter-clockwise:
a = angle_offset - device angle. The protocol carries no time stamp: a scan is stamped with the
host time its first sample arrived.
"""

from __future__ import annotations

import math
import time

import numpy as np

from services.hw_bridge.drivers import codec_rplidar as rp
from services.hw_bridge.drivers.driver_config import RplidarConfig
from services.hw_bridge.drivers.link import DeviceError, DeviceTimeout, StreamDriver
from shared.clock import Clock
from shared.msgs import LaserScan
from shared.msgs.base import Header, Pose2D


class Rplidar(StreamDriver):
    role = "lidar"
    driver = "rplidar"

    def __init__(self, cfg: RplidarConfig, clock: Clock, robot: str = "") -> None:
        self.cfg, self.clock, self.robot = cfg, clock, robot
        super().__init__(cfg.port, cfg.rate_hz, cfg.timeout_s, clock=clock)
        self.info: rp.DeviceInfo | None = None
        self.beams = cfg.beams
        self._buf = bytearray()
        self._rev_a: list[np.ndarray] = []
        self._rev_d: list[np.ndarray] = []
        self._rev_t0: int | None = None
        self._revs = 0
        self._prev_capsule: rp.Capsule | None = None
        self._last_angle = -1.0
        self._resync = False

    def _open(self):
        import serial

        s = serial.Serial(self.cfg.port, self.cfg.baudrate, timeout=0.05, write_timeout=0.5)
        try:
            s.dtr = False  # A1/A2 USB adapters run the motor with DTR low
        except (OSError, ValueError):
            pass  # a port without modem lines (a pty, a bare UART)
        return s

    def _on_closed(self) -> None:
        self._buf.clear()
        self._rev_a, self._rev_d, self._rev_t0, self._revs = [], [], None, 0
        self._prev_capsule, self._last_angle = None, -1.0

    # -- requests ---------------------------------------------------------------------------------
    def _read_exact(self, ser, n: int, timeout_s: float) -> bytes:
        end = time.monotonic() + timeout_s
        while len(self._buf) < n:
            if time.monotonic() > end:
                raise DeviceTimeout(
                    f"{n} bytes expected, {len(self._buf)} came in {timeout_s:.1f} s"
                )
            self._buf += ser.read(max(1, ser.in_waiting or 1))
        out = bytes(self._buf[:n])
        del self._buf[:n]
        return out

    def _answer(self, ser, cmd: int, want_type: int, timeout_s: float = 1.0) -> bytes:
        ser.write(rp.request(cmd))
        self._sync_descriptor(ser, timeout_s)
        length, _, typ = rp.parse_descriptor(self._read_exact(ser, rp.DESCRIPTOR_LEN, timeout_s))
        if typ != want_type:
            raise DeviceError(f"answer type {typ:#x} to command {cmd:#x} (expected {want_type:#x})")
        return self._read_exact(ser, length, timeout_s)

    def _sync_descriptor(self, ser, timeout_s: float) -> None:
        """Drop bytes up to the next ``A5 5A`` (a boot banner, the tail of an old stream)."""
        end = time.monotonic() + timeout_s
        while True:
            i = self._buf.find(bytes([rp.SYNC, rp.SYNC2]))
            if i >= 0:
                del self._buf[:i]
                return
            if len(self._buf) > 1:
                del self._buf[:-1]
            if time.monotonic() > end:
                raise DeviceTimeout(f"no answer within {timeout_s:.1f} s")
            self._buf += ser.read(max(1, ser.in_waiting or 1))

    # -- the session ------------------------------------------------------------------------------
    def _session(self, ser) -> None:
        ser.write(rp.request(rp.CMD_STOP))
        time.sleep(0.002)
        ser.reset_input_buffer()
        self._buf.clear()
        status, code = rp.decode_health(self._answer(ser, rp.CMD_GET_HEALTH, rp.TYPE_HEALTH))
        if status == 2:
            ser.write(rp.request(rp.CMD_RESET))
            raise DeviceError(f"device reports error {code:#06x}: reset sent")
        self.info = rp.DeviceInfo.decode(self._answer(ser, rp.CMD_GET_INFO, rp.TYPE_INFO))
        std_us, exp_us = rp.decode_samplerate(
            self._answer(ser, rp.CMD_GET_SAMPLERATE, rp.TYPE_SAMPLERATE)
        )
        express = self.cfg.mode == "express"
        if express:
            ser.write(rp.request(rp.CMD_EXPRESS_SCAN, bytes(5)))
        else:
            ser.write(rp.request(rp.CMD_SCAN))
        self._sync_descriptor(ser, 1.0)
        length, mode, typ = rp.parse_descriptor(self._read_exact(ser, rp.DESCRIPTOR_LEN, 1.0))
        if (typ, length) != (
            (rp.TYPE_EXPRESS, rp.CAPSULE_LEN) if express else (rp.TYPE_SCAN, rp.NODE_LEN)
        ):
            raise DeviceError(f"scan answered with type {typ:#x} length {length}")
        fw = self.info.firmware
        self.stats.connected(
            f"RPLIDAR {self.info.series} fw {fw[0]}.{fw[1]:02d} hw {self.info.hardware}, "
            f"{self.cfg.mode} {1e6 / (exp_us if express else std_us):.0f} samples/s"
        )
        last = self.now_s()
        while not self.stopping:
            chunk = ser.read(max(rp.CAPSULE_LEN, ser.in_waiting))
            if chunk:
                self._buf += chunk
                last = self.now_s()
                (self._capsules if express else self._nodes)(self.clock.now_ns())
            elif self.now_s() - last > self.timeout_s:
                raise DeviceTimeout(f"no data for {self.timeout_s:.2f} s")

    def _nodes(self, now_ns: int) -> None:
        n = len(self._buf) // rp.NODE_LEN * rp.NODE_LEN
        while n:
            b = np.frombuffer(bytes(self._buf[:n]), np.uint8).reshape(-1, rp.NODE_LEN)
            ok = rp.node_ok(b)
            good = int(np.argmin(ok)) if not ok.all() else len(ok)
            if good:
                a, d, _q, s = rp.decode_nodes(bytes(self._buf[: good * rp.NODE_LEN]))
                self._samples(a, d, s, now_ns)
                del self._buf[: good * rp.NODE_LEN]
                self._resync = False
            if good < len(ok):
                self._bad("scan node (check bits)")
                del self._buf[:1]  # resynchronise on the next byte
            n = len(self._buf) // rp.NODE_LEN * rp.NODE_LEN

    def _capsules(self, now_ns: int) -> None:
        while len(self._buf) >= rp.CAPSULE_LEN:
            if self._buf[0] >> 4 != 0xA or self._buf[1] >> 4 != 0x5:
                i = next(
                    (
                        j
                        for j in range(1, len(self._buf) - 1)
                        if self._buf[j] >> 4 == 0xA and self._buf[j + 1] >> 4 == 0x5
                    ),
                    None,
                )
                self._bad("capsule (lost sync)")
                del self._buf[: i if i is not None else len(self._buf) - 1]
                self._prev_capsule = None
                continue
            try:
                cap = rp.parse_capsule(bytes(self._buf[: rp.CAPSULE_LEN]))
            except rp.RplidarError as exc:
                self.stats.malformed_packet(f"capsule ({exc})")
                framed = (
                    len(self._buf) >= rp.CAPSULE_LEN + 2 and self._buf[rp.CAPSULE_LEN] >> 4 == 0xA
                )
                del self._buf[
                    : rp.CAPSULE_LEN if framed else 1
                ]  # a damaged capsule in an intact stream: skip it whole
                self._resync = not framed
                self._prev_capsule = None
                continue
            del self._buf[: rp.CAPSULE_LEN]
            self._resync = False
            prev, self._prev_capsule = self._prev_capsule, cap
            if cap.new_scan or prev is None:
                continue
            ang = rp.capsule_angles(prev, cap)
            wrap = np.r_[ang[0] < self._last_angle - 180.0, np.diff(ang) < -180.0]
            self._last_angle = float(ang[-1])
            self._samples(ang, prev.dist_mm, wrap, now_ns)

    def _bad(self, what: str) -> None:
        """Count a damaged packet once, not once per byte skipped while resynchronising."""
        if not self._resync:
            self.stats.malformed_packet(what)
        self._resync = True

    def _samples(
        self, angle_deg: np.ndarray, dist_mm: np.ndarray, start: np.ndarray, now_ns: int
    ) -> None:
        """Add samples; each S flag closes the revolution before it."""
        cuts = np.flatnonzero(start)
        prev = 0
        for c in [*cuts.tolist(), len(angle_deg)]:
            if c > prev:
                if self._rev_t0 is None:
                    self._rev_t0 = now_ns
                self._rev_a.append(angle_deg[prev:c])
                self._rev_d.append(dist_mm[prev:c])
            if c < len(angle_deg):
                self._close_revolution(now_ns)
            prev = c

    def _close_revolution(self, now_ns: int) -> None:
        a = np.concatenate(self._rev_a) if self._rev_a else np.zeros(0)
        d = np.concatenate(self._rev_d) if self._rev_d else np.zeros(0)
        t0 = self._rev_t0
        self._rev_a, self._rev_d, self._rev_t0 = [], [], now_ns
        self._revs += 1
        if self._revs == 1 or len(a) < 8:
            return  # the first revolution started mid-turn
        if self.beams <= 0:
            self.beams = int(len(a))
        self._deliver(self._scan(a, d, t0 or now_ns))

    def _scan(self, angle_deg: np.ndarray, dist_mm: np.ndarray, stamp_ns: int) -> LaserScan:
        n = self.beams
        inc = 2.0 * math.pi / n
        a = np.radians(self.cfg.angle_offset_deg - angle_deg)
        idx = np.round((a + math.pi) / inc).astype(np.int64) % n
        r = np.full(n, np.inf, np.float32)
        ok = dist_mm > 0
        np.minimum.at(r, idx[ok], (dist_mm[ok] * 1e-3).astype(np.float32))
        rmax = self.cfg.range_max_m or (self.info.range_max_m if self.info else 12.0)
        r[(r < self.cfg.range_min_m) | (r > rmax)] = np.inf
        return LaserScan(
            header=Header(stamp_ns, self.cfg.frame, self.robot),
            angle_min=-math.pi,
            angle_increment=inc,
            range_min=self.cfg.range_min_m,
            range_max=rmax,
            ranges=r,
            mount=Pose2D(*self.cfg.mount),
        )
