"""hw_bridge on a real robot: the drivers the params' ``devices`` section names, behind the same
``BridgeNode`` the simulator uses, on the deployment's clock. Every tick (``spec.period_s``,
10 ms) the bridge polls each device (a streaming driver hands over its newest reading; the
barometer does its I2C read), runs the cmd/vel watchdog and publishes Health with every driver's
link state.

    python -m services.hw_bridge --config deploy/params/hw_bridge_robot.yaml --robot r1
"""

from __future__ import annotations

from services.hw_bridge.config import HwBridgeConfig
from services.hw_bridge.device_factory import make_devices
from services.hw_bridge.drivers.driver_config import ROLES
from services.hw_bridge.node import BridgeNode
from shared.bus import Bus
from shared.clock import Clock, WallClock
from shared.config import ConfigError


class RobotBridge:
    def __init__(
        self, bus: Bus, robot: str, cfg: HwBridgeConfig, clock: Clock | None = None
    ) -> None:
        sims = [
            r
            for r in ROLES
            if r != "camera"
            and (
                cfg.devices.get(r).driver == "sim" or getattr(cfg.devices.get(r), "emulate", False)
            )
        ]
        if sims:
            raise ConfigError(
                f"devices {', '.join(sims)} are simulated or emulated: "
                "give --building (and --sim), or real drivers in the params' devices section"
            )
        self.clock = clock or WallClock()
        self.devices = d = make_devices(
            cfg.devices, None, robot, self.clock, camera_enabled=cfg.publish_rgbd
        )
        self.bridge = BridgeNode(
            bus, robot, self.clock, cfg, d.base, d.lidar, d.camera, d.barometer, device_health=d
        )
        self.node = self.bridge.node

    def activate(self) -> None:
        self.devices.start()
        self.bridge.activate()

    def tick(self) -> None:
        with self.bridge.lock:
            self.bridge.poll(self.clock.now_ns())

    def step(self) -> None:
        self.tick()

    def close(self) -> None:
        self.bridge.close()
        self.devices.close()
