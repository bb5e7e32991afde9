"""Device protocols of the bridge (lidar, RGBD camera, barometer, base) and the simulator's
implementation of them. Real drivers implement the same protocols and plug into ``BridgeNode``.

A device's ``read(now_ns)`` returns its newest reading (a message stamped by the device) or
None when it has nothing new; the bridge polls each at its ``rate_hz``.
"""

from __future__ import annotations

import logging
from typing import Protocol

from services.hw_bridge.core_world import World
from shared.msgs import LaserScan, Odometry, Pressure, RGBDFrame

log = logging.getLogger("liftnav.hw_bridge")


class Lidar(Protocol):
    rate_hz: float

    def read(self, now_ns: int) -> LaserScan | None: ...


class Camera(Protocol):
    rate_hz: float

    def read(self, now_ns: int) -> RGBDFrame | None: ...


class Barometer(Protocol):
    rate_hz: float

    def read(self, now_ns: int) -> Pressure | None: ...


class Base(Protocol):
    """The wheeled base: odometry out, velocity command in."""

    rate_hz: float

    def read(self, now_ns: int) -> Odometry | None: ...

    def set_velocity(self, linear_mps: float, angular_rps: float) -> None: ...


class SimLidar:
    def __init__(self, world: World, robot: str) -> None:
        self.world, self.robot, self.rate_hz = world, robot, world.cfg.lidar.rate_hz

    def read(self, now_ns: int) -> LaserScan | None:
        return self.world.scan(self.robot)


class SimCamera:
    def __init__(self, world: World, robot: str) -> None:
        self.world, self.robot, self.rate_hz = world, robot, world.cfg.camera.rate_hz
        self._said = False

    def read(self, now_ns: int) -> RGBDFrame | None:
        frame = self.world.rgbd(self.robot)
        if frame is None and not self._said:
            self._said = True
            log.warning(
                "no rgbd published: camera disabled in the sim file "
                "or services.hw_bridge.camera is missing"
            )
        return frame


class SimBarometer:
    def __init__(self, world: World, robot: str) -> None:
        self.world, self.robot, self.rate_hz = world, robot, world.cfg.barometer.rate_hz

    def read(self, now_ns: int) -> Pressure | None:
        return self.world.pressure(self.robot)


class SimBase:
    def __init__(self, world: World, robot: str) -> None:
        self.world, self.robot, self.rate_hz = world, robot, world.cfg.odometry.rate_hz

    def read(self, now_ns: int) -> Odometry | None:
        return self.world.odometry(self.robot)

    def set_velocity(self, linear_mps: float, angular_rps: float) -> None:
        self.world.set_cmd_vel(self.robot, linear_mps, angular_rps)
