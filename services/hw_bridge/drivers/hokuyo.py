"""Hokuyo lidars over SCIP 2.0 on TCP (UST-10LX, UTM-30LX-EW, ...): ``driver: hokuyo_scip``.

On each connection: ``QT`` (stop a stream a previous client left running), ``VV`` (model and
firmware for Health), ``PP`` (range limits, angular resolution, first/last/front steps, motor
speed), then ``MD`` for continuous scans over the device's whole field (or ``GD`` polled at the
configured rate with ``mode: polled``). Every scan reply is checked (line sums, lengths) and a
malformed one is counted and skipped; the device's 24-bit millisecond time stamp is mapped to
host time by ``timefilter.DeviceClock``. Angles and limits come from PP: angle_min =
(first step - AFRT) * 2 pi / ARES, increment = cluster * 2 pi / ARES, ranges below DMIN (the
device's error codes) or above DMAX become inf.
"""

from __future__ import annotations

import math
import socket
import time

import numpy as np

from services.hw_bridge.drivers import codec_scip as scip
from services.hw_bridge.drivers.driver_config import HokuyoConfig
from services.hw_bridge.drivers.link import DeviceError, DeviceTimeout, StreamDriver
from services.hw_bridge.drivers.timefilter import DeviceClock
from shared.clock import Clock
from shared.msgs import LaserScan
from shared.msgs.base import Header, Pose2D

RECV_BYTES = 65536


class HokuyoScip(StreamDriver):
    role = "lidar"
    driver = "hokuyo_scip"

    def __init__(self, cfg: HokuyoConfig, clock: Clock, robot: str = "") -> None:
        self.cfg, self.clock, self.robot = cfg, clock, robot
        super().__init__(f"{cfg.host}:{cfg.port}", cfg.rate_hz, cfg.timeout_s, clock=clock)
        self.params: scip.SensorParams | None = None
        self.time = DeviceClock(wrap_bits=24, tick_s=1e-3)
        self._buf = bytearray()

    def _open(self) -> socket.socket:
        s = socket.create_connection(
            (self.cfg.host, self.cfg.port), timeout=self.cfg.connect_timeout_s
        )
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        s.settimeout(0.1)
        return s

    def _on_closed(self) -> None:
        self._buf.clear()

    # -- request / reply --------------------------------------------------------------------------
    def _reply(self, sock: socket.socket, code: bytes, timeout_s: float) -> list[bytes]:
        """Lines of the next reply whose echo starts with ``code`` (earlier replies dropped)."""
        end = time.monotonic() + timeout_s
        while True:
            lines, used = scip.split_reply(self._buf)
            if lines is not None:
                del self._buf[:used]
                if lines[0].startswith(code):
                    return lines
                continue
            if time.monotonic() > end:
                raise DeviceTimeout(f"no {code.decode()} reply within {timeout_s:.1f} s")
            self._recv(sock)

    def _recv(self, sock: socket.socket) -> None:
        try:
            data = sock.recv(RECV_BYTES)
        except TimeoutError:
            return
        if not data:
            raise DeviceError("connection closed by the device")
        self._buf += data
        if len(self._buf) > 1 << 20:
            raise DeviceError("1 MiB without a complete reply: not a SCIP 2.0 device?")

    def _command(self, sock: socket.socket, cmd: bytes, timeout_s: float = 1.0) -> list[bytes]:
        sock.sendall(cmd)
        lines = self._reply(sock, cmd[:2], timeout_s)
        _, status = scip.parse_reply_status(lines)
        if status not in (b"00", b"99"):
            raise DeviceError(
                f"{cmd[:2].decode()} refused with status {status.decode(errors='replace')}"
            )
        return lines

    # -- the session ------------------------------------------------------------------------------
    def _session(self, sock: socket.socket) -> None:
        sock.sendall(b"QT\n")
        self._reply(sock, b"QT", 1.0)
        vv = scip.parse_info(self._command(sock, b"VV\n"))
        self.params = p = scip.SensorParams.from_info(scip.parse_info(self._command(sock, b"PP\n")))
        start = max(p.amin, self.cfg.first_step if self.cfg.first_step >= 0 else p.amin)
        end = min(p.amax, self.cfg.last_step if self.cfg.last_step >= 0 else p.amax)
        self.time.reset()
        info = (
            f"{vv.get('PROD', p.model)} fw {vv.get('FIRM', '?')}, "
            f"{p.scan_rpm / 60:.0f} Hz, {end - start + 1} steps"
        )
        if self.cfg.mode == "continuous":
            sock.sendall(scip.md_command(start, end, self.cfg.cluster))
            self.stats.connected(info)
            self._stream(sock, p)
        else:
            self.stats.connected(info)
            self._poll(sock, p, scip.gd_command(start, end, self.cfg.cluster))

    def _stream(self, sock: socket.socket, p: scip.SensorParams) -> None:
        last = self.now_s()
        while not self.stopping:
            end = self._buf.find(b"\n\n")
            if end < 0:
                if self.now_s() - last > self.timeout_s:
                    raise DeviceTimeout(f"no scan for {self.timeout_s:.2f} s")
                self._recv(sock)
                continue
            raw = bytes(self._buf[: end + 1])
            del self._buf[: end + 2]
            if self._handle_raw(raw, p):
                last = self.now_s()

    def _poll(self, sock: socket.socket, p: scip.SensorParams, cmd: bytes) -> None:
        period = 1.0 / self.cfg.rate_hz
        while not self.stopping:
            t0 = time.monotonic()
            sock.sendall(cmd)
            self._handle(self._reply(sock, b"GD", self.timeout_s), p)
            self._stop.wait(max(0.0, period - (time.monotonic() - t0)))

    def _handle(self, lines: list[bytes], p: scip.SensorParams) -> bool:
        return self._handle_raw(b"\n".join(lines) + b"\n", p)

    def _handle_raw(self, raw: bytes, p: scip.SensorParams) -> bool:
        """Decode one reply; True when it delivered a scan. Malformed replies are counted."""
        try:
            rep = scip.parse_scan_raw(raw)
        except scip.ScipError as exc:
            self.stats.malformed_packet(f"scan reply ({exc})")
            return False
        if rep.values is None:
            if rep.status not in (b"00", b"99"):
                raise DeviceError(f"scan refused with status {rep.status.decode(errors='replace')}")
            return False
        stamp = self.time.map(rep.timestamp_ms, self.clock.now_ns())
        self._deliver(self._scan(rep, p, stamp))
        return True

    def _scan(self, rep: scip.ScanReply, p: scip.SensorParams, stamp_ns: int) -> LaserScan:
        mm = rep.values
        r = np.where(
            (mm < p.dmin_mm) | (mm > p.dmax_mm), np.float32(np.inf), mm * np.float32(1e-3)
        ).astype(np.float32, copy=False)
        c = rep.command
        inc = c.cluster * 2.0 * math.pi / p.ares
        angle_min = p.angle_rad(
            c.start + (c.cluster - 1) / 2.0
        )  # a cluster's direction is its middle step
        return LaserScan(
            header=Header(stamp_ns, self.cfg.frame, self.robot),
            angle_min=angle_min,
            angle_increment=inc,
            range_min=p.dmin_mm * 1e-3,
            range_max=p.dmax_mm * 1e-3,
            ranges=r,
            mount=Pose2D(*self.cfg.mount),
        )
