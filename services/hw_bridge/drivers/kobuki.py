"""The Yujin Kobuki base over its serial protocol (pyserial): ``driver: kobuki``.

Odometry comes from the encoder ticks of Basic Sensor Data (``codec_kobuki.DiffDriveOdometry``),
stamped by the base's 16-bit millisecond clock mapped to host time (``DeviceClock``).
Velocity commands become Base Control packets, sent at once and repeated at
``command_rate_hz``; the driver's own watchdog sends zero when the bridge has not set a velocity
for ``cmd_timeout_s`` (the bridge's watchdog does the same for a silent ``cmd/vel``: either
stops the wheels). On connecting it asks for the firmware version (Request Extra) for Health.
A packet whose checksum fails is counted and skipped. After a reconnect the pose continues
where it was (the first reading only re-references the encoder counts).
"""

from __future__ import annotations

import threading

from services.hw_bridge.drivers import codec_kobuki as kb
from services.hw_bridge.drivers.driver_config import KobukiConfig
from services.hw_bridge.drivers.link import DeviceTimeout, StreamDriver
from services.hw_bridge.drivers.timefilter import DeviceClock
from shared.clock import Clock
from shared.msgs import Odometry
from shared.msgs.base import Header, Pose2D


class KobukiBase(StreamDriver):
    role = "base"
    driver = "kobuki"

    def __init__(self, cfg: KobukiConfig, clock: Clock, robot: str = "") -> None:
        self.cfg, self.clock, self.robot = cfg, clock, robot
        super().__init__(cfg.port, cfg.rate_hz, cfg.timeout_s, clock=clock)
        self.odom = kb.DiffDriveOdometry(cfg.ticks_per_rev, cfg.wheel_radius_m, cfg.wheelbase_m)
        self.time = DeviceClock(wrap_bits=16, tick_s=1e-3)
        self.firmware = ""
        self.watchdog_stops = 0
        self._buf = bytearray()
        self._cmd = (0.0, 0.0)
        self._cmd_at = 0.0
        self._sent_at = 0.0
        self._wlock = threading.Lock()

    # -- the bridge's side ------------------------------------------------------------------------
    def set_velocity(self, linear_mps: float, angular_rps: float) -> None:
        self._cmd, self._cmd_at = (float(linear_mps), float(angular_rps)), self.now_s()
        self._send_cmd()

    def _send_cmd(self) -> None:
        ser = self._transport
        if ser is None:
            return
        speed, radius = kb.speed_radius(*self._cmd, wheelbase_m=self.cfg.wheelbase_m)
        with self._wlock:
            try:
                ser.write(kb.base_control(speed, radius))
            except (OSError, ValueError, TypeError):
                return  # the link is going down: the reading thread records why
        self._sent_at = self.now_s()

    # -- the link ---------------------------------------------------------------------------------
    def _open(self):
        import serial

        return serial.Serial(self.cfg.port, self.cfg.baudrate, timeout=0.02, write_timeout=0.2)

    def _on_closed(self) -> None:
        self._buf.clear()
        self.odom.rebase()
        self.time.reset()

    def _session(self, ser) -> None:
        ser.reset_input_buffer()
        with self._wlock:
            ser.write(kb.request_extra(0x02))
        first = True
        last = self.now_s()
        while not self.stopping:
            chunk = ser.read(max(64, ser.in_waiting))
            now = self.now_s()
            if chunk:
                self._buf += chunk
                if self._packets() and first:
                    first = False
                    self.stats.connected(f"Kobuki fw {self.firmware or '?'}")
                last = now
            elif now - last > self.timeout_s:
                raise DeviceTimeout(f"no feedback for {self.timeout_s:.2f} s")
            self._keep_commanding(now)

    def _keep_commanding(self, now: float) -> None:
        if self._cmd != (0.0, 0.0) and now - self._cmd_at > self.cfg.cmd_timeout_s:
            self._cmd = (0.0, 0.0)
            self.watchdog_stops += 1
            self._send_cmd()
        elif now - self._sent_at >= 1.0 / self.cfg.command_rate_hz:
            self._send_cmd()

    def _packets(self) -> bool:
        """Handle every whole packet in the buffer; True when one carried odometry."""
        got = False
        while True:
            payload, used, bad = kb.find_packet(self._buf)
            if used == 0:
                return got
            del self._buf[:used]
            if payload is None:
                if bad:
                    self.stats.malformed_packet("packet (checksum)")
                continue
            try:
                subs = kb.sub_payloads(payload)
                for pid, data in subs:
                    if pid == kb.ID_BASIC:
                        self._odometry(kb.BasicSensorData.decode(data))
                        got = True
                    elif pid == kb.ID_FIRMWARE and len(data) == 4:
                        self.firmware = f"{data[2]}.{data[1]}.{data[0]}"
                        self.stats.info = f"Kobuki fw {self.firmware}"
            except kb.KobukiError as exc:
                self.stats.malformed_packet(str(exc))

    def _odometry(self, d: kb.BasicSensorData) -> None:
        stamp = self.time.map(d.timestamp_ms, self.clock.now_ns())
        if not self.odom.update(d):
            return
        o = self.odom
        self._deliver(
            Odometry(
                header=Header(stamp, "odom", self.robot),
                pose=Pose2D(o.x, o.y, o.yaw),
                linear_mps=o.v_mps,
                angular_rps=o.w_rps,
            )
        )
