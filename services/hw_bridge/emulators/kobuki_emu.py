"""A Kobuki base on a pseudo-terminal, driving the simulated robot.

Base Control commands set the simulated robot's velocity (``set_velocity(v, w)``, the inverse of
the protocol's speed / radius cases); Request Extra asks for the firmware version, which it
answers. Every 20 ms of sim time ``step(t_s, v, w, heading)`` sends Basic Sensor Data (its
millisecond time stamp, and the encoder counts of wheels turning at the measured body velocity
(v, w): the simulator's odometry model, slip included) and Inertial Sensor Data (the heading).
Unplugged, or with no host command for ``link_timeout_s``, it stops the wheels: a base whose
controller has lost its host should not drive on (the real firmware's behaviour on a lost USB
link was not checked against a robot). ``corrupt(n)`` damages the next n packets' checksums.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

from services.hw_bridge.drivers import codec_kobuki as kb
from services.hw_bridge.emulators.pty_port import PtyPort


class KobukiEmulator:
    def __init__(
        self,
        path: str | Path,
        set_velocity: Callable[[float, float], None],
        period_s: float = 0.02,
        link_timeout_s: float = 1.0,
        clock_offset_ms: int = 0,
        firmware: tuple[int, int, int] = (1, 2, 0),
    ) -> None:
        self.port = PtyPort(path, self._on_bytes)
        self.set_velocity = set_velocity
        self.period_s, self.link_timeout_s = period_s, link_timeout_s
        self.clock_offset_ms = clock_offset_ms
        self.firmware = firmware
        self.commands = 0
        self.packets_sent = 0
        self._buf = bytearray()
        self._ticks = [0.0, 0.0]  # left, right (unwrapped, fractional)
        self._next_s = 0.0
        self._last_t_s: float | None = None
        self._last_cmd_s: float | None = None
        self._t_s = 0.0
        self._driving = False
        self._corrupt = 0

    @property
    def path(self) -> Path:
        return self.port.path

    @property
    def plugged(self) -> bool:
        return self.port.plugged

    def plug(self) -> None:
        self._buf.clear()
        self.port.plug()

    def unplug(self) -> None:
        self.port.unplug()
        self._stop_wheels()

    close = unplug

    def corrupt(self, n: int = 1) -> None:
        self._corrupt += n

    def _stop_wheels(self) -> None:
        if self._driving:
            self.set_velocity(0.0, 0.0)
            self._driving = False

    # -- host -> base ------------------------------------------------------------------------------
    def _on_bytes(self, data: bytes) -> None:
        self._buf += data
        while True:
            payload, used, _ = kb.find_packet(self._buf)
            if used == 0:
                return
            del self._buf[:used]
            if payload is None:
                continue
            try:
                subs = kb.sub_payloads(payload)
            except kb.KobukiError:
                continue
            for pid, d in subs:
                self._command(pid, d)

    def _command(self, pid: int, data: bytes) -> None:
        if pid == kb.ID_BASE_CONTROL and len(data) == 4:
            speed, radius = (
                int.from_bytes(data[:2], "little", signed=True),
                int.from_bytes(data[2:], "little", signed=True),
            )
            v, w = kb.body_velocity(speed, radius)
            self.set_velocity(v, w)
            self._driving = abs(v) > 0 or abs(w) > 0
            self._last_cmd_s = self._t_s
            self.commands += 1
        elif (
            pid == kb.ID_REQUEST_EXTRA and len(data) == 2 and int.from_bytes(data, "little") & 0x02
        ):
            self.port.write(kb.packet(kb.firmware(*self.firmware)))

    # -- base -> host ------------------------------------------------------------------------------
    def step(self, t_s: float, v_mps: float, w_rps: float, heading_rad: float) -> None:
        """Turn the wheels by the measured body velocity since the last step; send feedback when
        due."""
        self._t_s = t_s
        if self._last_t_s is not None:
            dt = t_s - self._last_t_s
            half = kb.WHEELBASE_M / 2.0
            per_m = kb.TICKS_PER_REV / (2 * math.pi * kb.WHEEL_RADIUS_M)
            self._ticks[0] += (v_mps - w_rps * half) * dt * per_m
            self._ticks[1] += (v_mps + w_rps * half) * dt * per_m
        self._last_t_s = t_s
        if self._last_cmd_s is not None and t_s - self._last_cmd_s > self.link_timeout_s:
            self._stop_wheels()
        if not self.port.plugged or t_s < self._next_s:
            return
        self._next_s = max(self._next_s + self.period_s, t_s)
        ms = int(t_s * 1000.0) + self.clock_offset_ms
        basic = kb.BasicSensorData(
            ms & 0xFFFF, int(round(self._ticks[0])) & 0xFFFF, int(round(self._ticks[1])) & 0xFFFF
        )
        pkt = kb.packet(
            basic.encode()
            + kb.inertial(
                int(
                    round(
                        math.degrees(math.atan2(math.sin(heading_rad), math.cos(heading_rad))) * 100
                    )
                ),
                int(round(math.degrees(w_rps) * 100)),
            )
        )
        if self._corrupt > 0:
            self._corrupt -= 1
            pkt = pkt[:-1] + bytes([pkt[-1] ^ 0xFF])
        self.port.write(pkt)
        self.packets_sent += 1
