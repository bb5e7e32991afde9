"""The simulator driving the emulators: after every physics step, each emulated device gets what
it would sense now, at its own rate (``EmulatedRobot.step``). The Hokuyo server gets the sim's
scan at the sim's lidar rate, the RPLIDAR measures the world along its spinning mirror, the
barometer's register map measures the sim's pressure at its output rate, the Kobuki turns its
encoders by the odometry model's velocities (and its commands drive the robot), the RealSense
stand-in gets the rendered colour and depth at the camera rate. Everything here runs on the
simulator's thread, under its lock; the emulators' own threads only queue bytes, and a velocity
command from the Kobuki's reader thread is applied at the next step.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from services.hw_bridge.core_world import World

log = logging.getLogger("liftnav.hw_bridge.emulators")


class EmulatedRobot:
    def __init__(self, world: World, robot: str) -> None:
        self.world, self.robot = world, robot
        self.devices: dict[str, Any] = {}  # role -> emulator (plug / unplug)
        self._lidar_next_s = 0.0
        self._camera_next_s = 0.0
        self._cmd: tuple[float, float] | None = None

    # -- building ----------------------------------------------------------------------------------
    def hokuyo(self, port: int):
        from services.hw_bridge.emulators.scip_server import ScipEmulator

        lc = self.world.cfg.lidar
        emu = ScipEmulator(
            lc.beams,
            lc.fov_deg,
            lc.rate_hz,
            lc.min_range_m,
            lc.max_range_m,
            port=port,
            clock_offset_ms=int(self.world.rng.integers(0, 1 << 24)),
        )
        emu.plug()
        self.devices["lidar"] = emu
        return emu

    def rplidar(self, path: str):
        from services.hw_bridge.emulators.rplidar_emu import RplidarEmulator

        emu = RplidarEmulator(
            path,
            lambda a: self.world.ranges_at(self.robot, a),
            seed=int(self.world.rng.integers(1 << 30)),
        )
        emu.plug()
        self.devices["lidar"] = emu
        return emu

    def barometer(self, chip: int, address: int):
        from services.hw_bridge.emulators.bmp_regmap import BmpRegisterMap

        temp_c = self.world.cfg.barometer.temperature_c
        emu = BmpRegisterMap(
            chip, address, sample=lambda: (self.world.pressure(self.robot).pressure_pa, temp_c)
        )
        self.devices["barometer"] = emu
        return emu

    def kobuki(self, path: str):
        from services.hw_bridge.emulators.kobuki_emu import KobukiEmulator

        emu = KobukiEmulator(
            path, self._on_cmd, clock_offset_ms=int(self.world.rng.integers(0, 1 << 16))
        )
        emu.plug()
        self.devices["base"] = emu
        return emu

    def realsense(self):
        from services.hw_bridge.emulators.realsense_standin import RealSenseStandIn

        emu = RealSenseStandIn(clock_offset_ms=float(self.world.rng.uniform(0, 1e7)))
        self.devices["camera"] = emu
        return emu

    def _on_cmd(self, v: float, w: float) -> None:
        self._cmd = (v, w)  # from the pty's reader thread: applied on the sim thread

    # -- running ----------------------------------------------------------------------------------
    def step(self) -> None:
        w, t = self.world, self.world.t_s
        if self._cmd is not None:
            cmd, self._cmd = self._cmd, None
            w.set_cmd_vel(self.robot, *cmd)
        lidar = self.devices.get("lidar")
        if lidar is not None:
            if hasattr(lidar, "feed"):
                if t >= self._lidar_next_s:
                    self._lidar_next_s = max(self._lidar_next_s + 1.0 / w.cfg.lidar.rate_hz, t)
                    lidar.feed(w.scan(self.robot).ranges, t)
            else:
                lidar.step(t)
        baro = self.devices.get("barometer")
        if baro is not None:
            baro.step(t)
        base = self.devices.get("base")
        if base is not None:
            o = w.odometry(self.robot)
            base.step(t, o.linear_mps, o.angular_rps, o.pose.yaw)
        cam = self.devices.get("camera")
        if cam is not None and t >= self._camera_next_s:
            self._camera_next_s = max(self._camera_next_s + 1.0 / w.cfg.camera.rate_hz, t)
            self._feed_camera(cam, t)

    def _feed_camera(self, cam, t: float) -> None:
        from services.hw_bridge.core_sim_camera import render_raw

        raw = render_raw(self.world, self.robot)
        if raw is not None:
            cam.feed(raw[0], raw[1], raw[2], t)

    def set_plugged(self, role: str, plugged: bool) -> bool:
        """Pull or reinsert one device; False when that device is not emulated."""
        emu = self.devices.get(role)
        if emu is None:
            return False
        if plugged:
            emu.plug()
        else:
            emu.unplug()
            if role == "base":
                self.world.set_cmd_vel(self.robot, 0.0, 0.0)
        log.info("emulated %s %s", role, "plugged in" if plugged else "unplugged")
        return True

    def close(self) -> None:
        for emu in self.devices.values():
            emu.close()
        self.devices.clear()
