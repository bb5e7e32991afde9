"""An RPLIDAR A2 on a pseudo-terminal, measuring the simulated world as it spins.

It answers GET_HEALTH, GET_INFO, GET_SAMPLERATE, STOP, RESET (with the boot banner a real unit
prints), SCAN / FORCE_SCAN (5-byte nodes) and EXPRESS_SCAN (84-byte capsules). While scanning,
``step(t_s)`` (every physics step) emits the samples whose time has come: the mirror turns at
``rotation_hz``, one sample every ``sample_us`` (4 kHz standard, 8 kHz express), each measured by
``measure(angles_rad)`` (laser-frame, counter-clockwise; the device's angles are clockwise). In
express mode a sample's beam lies Δθ behind the mirror (the triangulation parallax, larger up
close), which the capsule carries for the driver to undo. ``unplug()`` / ``plug()`` pull and
reinsert the USB adapter; ``corrupt(n)`` flips a byte in each of the next n packets.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from services.hw_bridge.drivers import codec_rplidar as rp
from services.hw_bridge.emulators.pty_port import PtyPort

BANNER = b"RP LIDAR System.\r\nFirmware Ver 1.29 - rc9, HW Ver 7\r\nModel: 28\r\n"


class RplidarEmulator:
    def __init__(
        self,
        path: str | Path,
        measure: Callable[[np.ndarray], np.ndarray],
        rotation_hz: float = 10.0,
        standard_us: int = 250,
        express_us: int = 125,
        info: rp.DeviceInfo | None = None,
        seed: int = 0,
    ) -> None:
        self.port = PtyPort(path, self._on_bytes)
        self.measure = measure
        self.rotation_hz = rotation_hz
        self.standard_us, self.express_us = standard_us, express_us
        self.info = info or rp.DeviceInfo(0x28, (1, 29), 7, bytes(range(16)))
        self.mode: str | None = None  # None (idle), "standard", "express"
        self.health_status = 0
        self.packets_sent = 0
        self._rng = np.random.default_rng(seed)
        self._phase_deg = float(self._rng.uniform(0, 360))
        self._buf = bytearray()
        self._t_s = 0.0
        self._next_k = 0  # index of the next sample of the running scan
        self._t0_s = 0.0
        self._pending: list[
            tuple[float, float, float]
        ] = []  # express: (mirror deg, dist mm, dtheta q3)
        self._corrupt = 0
        self._new_rev = True

    @property
    def path(self) -> Path:
        return self.port.path

    def plug(self) -> None:
        self.mode = None
        self._buf.clear()
        self.port.plug()

    def unplug(self) -> None:
        self.mode = None
        self.port.unplug()

    close = unplug

    @property
    def plugged(self) -> bool:
        return self.port.plugged

    def corrupt(self, n: int = 1) -> None:
        self._corrupt += n

    # -- commands ---------------------------------------------------------------------------------
    def _on_bytes(self, data: bytes) -> None:
        self._buf += data
        while True:
            try:
                req = rp.parse_request(self._buf)
            except (
                rp.RplidarError
            ) as exc:  # a request with a bad checksum is ignored, as the device does
                del self._buf[: exc.args[1]]
                continue
            if req is None:
                return
            cmd, payload, used = req
            del self._buf[:used]
            self._command(cmd, payload)

    def _command(self, cmd: int, payload: bytes) -> None:
        w = self.port.write
        if cmd == rp.CMD_STOP:
            self.mode = None
        elif cmd == rp.CMD_RESET:
            self.mode = None
            w(BANNER)
        elif cmd == rp.CMD_GET_HEALTH:
            w(
                rp.descriptor(3, rp.MODE_SINGLE, rp.TYPE_HEALTH)
                + rp.encode_health(self.health_status)
            )
        elif cmd == rp.CMD_GET_INFO:
            w(rp.descriptor(20, rp.MODE_SINGLE, rp.TYPE_INFO) + self.info.encode())
        elif cmd == rp.CMD_GET_SAMPLERATE:
            w(
                rp.descriptor(4, rp.MODE_SINGLE, rp.TYPE_SAMPLERATE)
                + rp.encode_samplerate(self.standard_us, self.express_us)
            )
        elif cmd in (rp.CMD_SCAN, rp.CMD_FORCE_SCAN):
            w(rp.descriptor(rp.NODE_LEN, rp.MODE_MULTIPLE, rp.TYPE_SCAN))
            self._start("standard")
        elif cmd == rp.CMD_EXPRESS_SCAN:
            w(rp.descriptor(rp.CAPSULE_LEN, rp.MODE_MULTIPLE, rp.TYPE_EXPRESS))
            self._start("express")

    def _start(self, mode: str) -> None:
        self.mode, self._next_k, self._t0_s, self._pending, self._new_rev = (
            mode,
            0,
            self._t_s,
            [],
            True,
        )

    # -- the simulator's side ---------------------------------------------------------------------
    def step(self, t_s: float) -> None:
        """Emit every sample due up to sim time ``t_s``."""
        self._t_s = t_s
        if self.mode is None or not self.port.plugged:
            return
        period = (self.standard_us if self.mode == "standard" else self.express_us) * 1e-6
        k_end = int((t_s - self._t0_s) / period)
        if k_end <= self._next_k:
            return
        k = np.arange(self._next_k - 1, k_end)  # with the previous sample, to see the wrap
        self._next_k = k_end
        turns = self._phase_deg / 360.0 + self.rotation_hz * (self._t0_s + k * period)
        start = np.diff(np.floor(turns)) > 0  # S: the first sample of a revolution
        if k[0] < 0:
            start[0] = False
        mirror = (turns[1:] % 1.0) * 360.0
        if self.mode == "standard":
            d = self._distance_mm(mirror)
            q = np.where(d > 0, 47, 0)
            self._send(rp.encode_nodes(mirror, d, q, start), rp.NODE_LEN)
        else:
            d0 = self._distance_mm(mirror)
            dth = np.clip(np.round(8 * np.degrees(np.arctan2(20.0, np.maximum(d0, 1.0)))), 0, 63)
            d = self._distance_mm(mirror - dth / 8.0)
            self._pending += list(zip(mirror.tolist(), d.tolist(), dth.tolist(), strict=True))
            while len(self._pending) >= 32:
                cap, self._pending = self._pending[:32], self._pending[32:]
                a = np.array(cap)
                self._send(
                    rp.encode_capsule(a[0, 0], a[:, 1], a[:, 2], new_scan=self._new_rev),
                    rp.CAPSULE_LEN,
                )
                self._new_rev = False

    def _distance_mm(self, device_deg: np.ndarray) -> np.ndarray:
        r = np.asarray(self.measure(-np.radians(device_deg)), float)
        return np.where(np.isfinite(r) & (r > 0), np.minimum(r * 1000.0, 16000.0), 0.0)

    def _send(self, data: bytes, unit: int) -> None:
        if self._corrupt > 0 and data:
            self._corrupt -= 1
            b = bytearray(data)
            if unit == rp.NODE_LEN:
                b[1] ^= 0x01  # the node's check bit
            else:
                b[3] ^= 0x5A  # inside the capsule: its checksum fails
            data = bytes(b)
        self.port.write(data)
        self.packets_sent += len(data) // unit


def wall_clock_driver(emu: RplidarEmulator, stop, period_s: float = 0.01) -> None:
    """Drive an emulator from the wall clock (tests and benches without a world)."""
    t0 = time.monotonic()
    while not stop.is_set():
        emu.step(time.monotonic() - t0)
        stop.wait(period_s)


def ring_room(
    radius_m: float = 3.0, box_m: float = 1.5, half_width_m: float = 0.25
) -> Callable[[np.ndarray], np.ndarray]:
    """A measure function for tests: a round room, and a wall segment ahead (+x) at ``box_m``."""

    def measure(angles: np.ndarray) -> np.ndarray:
        a = (np.asarray(angles) + math.pi) % (2 * math.pi) - math.pi
        r = np.full(a.shape, radius_m)
        ahead = np.abs(a) < math.atan2(half_width_m, box_m)
        r[ahead] = box_m / np.cos(a[ahead])
        return r

    return measure
