"""The bridge node: reads the devices at their rates, publishes ``sensor/{scan,odom,pressure,rgbd}``
and drives the base from ``cmd/vel`` with a watchdog (no command for ``cmd_timeout_s``: stop).

Devices are anything implementing ``devices.Lidar/Camera/Barometer/Base``; the simulator is one
implementation (``sim_node.SimNode`` wires it), real drivers are others.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass

from services.hw_bridge.config import HwBridgeConfig
from services.hw_bridge.devices import Barometer, Base, Camera, Lidar
from services.hw_bridge.spec import ROBOT_SPEC, SPEC
from shared import keys
from shared.bus import Bus
from shared.clock import Clock
from shared.msgs import Twist
from shared.node import Node

log = logging.getLogger("liftnav.hw_bridge")


@dataclass
class _Stream:
    key: str
    device: object
    period_ns: int
    drop_ok: bool
    next_ns: int = 0


class BridgeNode:
    def __init__(
        self,
        bus: Bus,
        robot: str,
        clock: Clock,
        cfg: HwBridgeConfig,
        base: Base,
        lidar: Lidar | None = None,
        camera: Camera | None = None,
        barometer: Barometer | None = None,
        lock: threading.Lock | None = None,
        building: str = "",
        device_health=None,
    ) -> None:
        self.node = Node.for_spec(SPEC if building else ROBOT_SPEC, bus, robot, clock, building)
        self.robot, self.cfg, self.base, self.clock = robot, cfg, base, clock
        self.lock = lock or threading.Lock()
        self.streams: list[_Stream] = []
        for key, dev, drop in (
            (keys.scan(robot), lidar, True),
            (keys.odom(robot), base, True),
            (keys.pressure(robot), barometer, True),
            (keys.rgbd(robot), camera, True),
        ):
            if dev is not None and (key != keys.rgbd(robot) or cfg.publish_rgbd):
                self.streams.append(_Stream(key, dev, int(1e9 / dev.rate_hz), drop))
        self.last_cmd_ns: int | None = None
        self.stopped_by_watchdog = False
        self.watchdog_stops = 0
        self.device_health = (
            device_health  # device_factory.DeviceSet: the drivers' link states into Health
        )
        self._next_devices_ns = 0
        self.node.subscribe(keys.cmd_vel(robot), Twist, self._on_cmd)

    def activate(self) -> None:
        self.node.activate()
        self.node.stats.set_status("ok")

    def _on_cmd(self, key: str, msg: Twist) -> None:
        """A command past the base's limits is clamped to them (and counted): whoever may put
        cmd/vel cannot drive the base faster than it is configured for."""
        v = min(max(msg.linear_mps, -self.cfg.max_linear_mps), self.cfg.max_linear_mps)
        w = min(max(msg.angular_rps, -self.cfg.max_angular_rps), self.cfg.max_angular_rps)
        if (v, w) != (msg.linear_mps, msg.angular_rps):
            self.node.stats.dropped["cmd_clamped"] += 1
        with self.lock:
            self.base.set_velocity(v, w)
            self.last_cmd_ns = self.clock.now_ns()
            self.stopped_by_watchdog = False

    def poll(self, now_ns: int) -> int:
        """Publish every stream that is due and run the watchdog; returns messages published.
        The caller holds ``self.lock`` (devices and world are not thread-safe)."""
        if (
            self.last_cmd_ns is not None
            and not self.stopped_by_watchdog
            and now_ns - self.last_cmd_ns > self.cfg.cmd_timeout_s * 1e9
        ):
            self.base.set_velocity(0.0, 0.0)
            self.stopped_by_watchdog = True
            self.watchdog_stops += 1
            log.info("no cmd/vel for %.2f s: base stopped", self.cfg.cmd_timeout_s)
        n = 0
        for s in self.streams:
            if now_ns < s.next_ns:
                continue
            s.next_ns = (
                max(s.next_ns + s.period_ns, now_ns - s.period_ns)
                if s.next_ns
                else now_ns + s.period_ns
            )
            msg = s.device.read(now_ns)  # type: ignore[attr-defined]
            if msg is not None:
                self.node.publish(s.key, msg, drop_ok=s.drop_ok)
                n += 1
        force = False
        if self.device_health is not None and now_ns >= self._next_devices_ns:
            self._next_devices_ns = now_ns + 20_000_000
            force = self.device_health.report(self.node.stats)  # a device lost or back: say so now
        self.node.tick(force=force)
        return n

    def close(self) -> None:
        self.node.close()
