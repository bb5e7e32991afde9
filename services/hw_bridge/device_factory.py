"""``make_devices(devices_cfg, world, robot, clock)``: the device behind each role (lidar,
camera, barometer, base) as the params choose it: the simulator's (``driver: sim``), a real
driver on its real endpoint, or a real driver talking to its emulator (``emulate: true``: the
emulator is started here, driven by the simulator through ``DeviceSet.step()``).

``DeviceSet`` also turns the drivers' link states into the bridge's Health (``DeviceHealth`` per
role, status ``degraded`` naming every device not connected) and says when one changed, so
the bridge publishes it at once rather than at the next second.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from services.hw_bridge.drivers import driver_config as dc
from shared.clock import Clock
from shared.config import ConfigError

if TYPE_CHECKING:
    from services.hw_bridge.core_world import World
    from services.hw_bridge.emulators.sim_feed import EmulatedRobot


@dataclass
class DeviceSet:
    lidar: Any = None
    camera: Any = None
    barometer: Any = None
    base: Any = None
    drivers: dict[str, Any] = field(default_factory=dict)  # role -> real driver (has health())
    emulated: EmulatedRobot | None = None
    tmpdir: Path | None = None
    _states: dict[str, str] = field(default_factory=dict)

    def start(self) -> None:
        for d in self.drivers.values():
            d.start()

    def step(self) -> None:
        """After a physics step: feed the emulators (nothing without any)."""
        if self.emulated is not None:
            self.emulated.step()

    def set_plugged(self, role: str, plugged: bool) -> bool:
        return self.emulated is not None and self.emulated.set_plugged(role, plugged)

    def report(self, stats) -> bool:
        """Write each driver's DeviceHealth into ``stats``; True when a link state changed."""
        if not self.drivers:
            return False
        changed = False
        down = []
        for role, d in self.drivers.items():
            h = d.health()
            stats.devices[role] = h
            if self._states.get(role) != h.state:
                changed = True
                self._states[role] = h.state
            if h.state != "connected":
                down.append(
                    f"{role} {h.state}"
                    + (
                        f" ({h.last_error[:60]})"
                        if h.last_error and h.state == "disconnected"
                        else ""
                    )
                )
        if changed:
            stats.set_status("degraded" if down else "ok", "; ".join(down))
        return changed

    def close(self) -> None:
        for d in self.drivers.values():
            d.close()
        if self.emulated is not None:
            self.emulated.close()
        if self.tmpdir is not None:
            shutil.rmtree(self.tmpdir, ignore_errors=True)


def make_devices(
    cfg: dc.DevicesConfig,
    world: World | None,
    robot: str,
    clock: Clock,
    camera_enabled: bool = True,
) -> DeviceSet:
    """Every role's device; a sim device or an emulator without a world is a ConfigError."""
    out = DeviceSet()
    if cfg.any_emulated:
        if world is None:
            raise ConfigError("devices: emulate needs the simulator (give --building and --sim)")
        from services.hw_bridge.emulators.sim_feed import EmulatedRobot

        out.emulated = EmulatedRobot(world, robot)
        out.tmpdir = Path(tempfile.mkdtemp(prefix="liftnav-devices-"))
    for role in dc.ROLES:
        c = cfg.get(role)
        if role == "camera" and not camera_enabled:
            continue
        if isinstance(c, dc.SimDeviceConfig):
            if world is None:
                if role == "camera":
                    continue  # a robot without a camera
                raise ConfigError(
                    f"devices.{role}: driver sim needs the simulator "
                    "(fix: give a real driver, or --building)"
                )
            setattr(out, role, _sim_device(role, world, robot))
            continue
        drv = _driver(role, c, out, robot, clock)
        out.drivers[role] = drv
        setattr(out, role, drv)
    return out


def _sim_device(role: str, world: World, robot: str):
    from services.hw_bridge.devices import SimBarometer, SimBase, SimCamera, SimLidar

    return {"lidar": SimLidar, "camera": SimCamera, "barometer": SimBarometer, "base": SimBase}[
        role
    ](world, robot)


def _driver(role: str, c: Any, out: DeviceSet, robot: str, clock: Clock):
    emu = out.emulated if getattr(c, "emulate", False) else None
    if isinstance(c, dc.HokuyoConfig):
        from services.hw_bridge.drivers.hokuyo import HokuyoScip

        if emu is not None:
            server = emu.hokuyo(c.port)
            c = _replace(c, host=server.host, port=server.port)
        return HokuyoScip(c, clock, robot)
    if isinstance(c, dc.RplidarConfig):
        from services.hw_bridge.drivers.rplidar import Rplidar

        if emu is not None:
            c = _replace(c, port=str(emu.rplidar(str(out.tmpdir / "rplidar")).path))
        return Rplidar(c, clock, robot)
    if isinstance(c, dc.BmpConfig):
        from services.hw_bridge.drivers.bmp import EXPECTED, BmpBarometer

        if emu is not None:
            regmap = emu.barometer(EXPECTED[c.driver], c.address)
            return BmpBarometer(c, robot, smbus_factory=lambda bus: regmap, clock=clock)
        return BmpBarometer(c, robot, clock=clock)
    if isinstance(c, dc.KobukiConfig):
        from services.hw_bridge.drivers.kobuki import KobukiBase

        if emu is not None:
            c = _replace(c, port=str(emu.kobuki(str(out.tmpdir / "kobuki")).path))
        return KobukiBase(c, clock, robot)
    if isinstance(c, dc.RealSenseConfig):
        from services.hw_bridge.drivers.link import DeviceError
        from services.hw_bridge.drivers.realsense import RealSenseCamera

        rs = emu.realsense().module if emu is not None else None
        try:
            return RealSenseCamera(c, clock, robot, rs=rs)
        except DeviceError as exc:  # pyrealsense2 not installed
            raise ConfigError(f"devices.camera: {exc}") from None
    raise ConfigError(f"devices.{role}: no driver for {type(c).__name__}")


def _replace(c: Any, **kw: Any) -> Any:
    from dataclasses import replace

    return replace(c, **kw)
