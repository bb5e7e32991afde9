"""Which driver runs each device, and its parameters: the ``devices:`` section of the hw_bridge
params (``deploy/params/hw_bridge*.yaml``)::

    devices:
      lidar: {driver: hokuyo_scip, host: 192.168.0.10, port: 10940}
      barometer: {driver: bmp280, bus: 1, address: 0x76}
      camera: {driver: realsense, width: 640, height: 480, fps: 15}
      base: {driver: kobuki, port: /dev/kobuki}

A device left out (or ``driver: sim``) is the simulator's. ``emulate: true`` starts the
device's emulator inside the bridge, driven by the simulator, and points the driver at it
(``deploy/params/hw_bridge_emulated.yaml``). Every field is checked on load; an unknown driver or
field is a one-line error naming it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from shared.config import bad, build

ROLES = ("lidar", "camera", "barometer", "base")


@dataclass(frozen=True)
class SimDeviceConfig:
    driver: str = "sim"


@dataclass(frozen=True)
class HokuyoConfig:
    driver: str = "hokuyo_scip"
    host: str = "192.168.0.10"  # the factory default of the Ethernet models
    port: int = 10940
    mode: str = "continuous"  # continuous (MD) or polled (GD at rate_hz)
    cluster: int = 1  # adjacent steps merged into one beam
    first_step: int = -1  # -1: the device's AMIN
    last_step: int = -1  # -1: the device's AMAX
    rate_hz: float = 40.0  # scans per second expected (UST-10LX / UTM-30LX: 40)
    timeout_s: float = 0.5  # no scan for this long: reconnect
    connect_timeout_s: float = 1.0
    frame: str = "laser"
    mount: tuple[float, float, float] = (0.20, 0.0, 0.0)  # x, y [m], yaw [rad] in the base frame
    emulate: bool = False


@dataclass(frozen=True)
class RplidarConfig:
    driver: str = "rplidar"
    port: str = "/dev/ttyUSB0"
    baudrate: int = 115200  # A1/A2: 115200; A3/S1: 256000
    mode: str = "express"  # standard (SCAN) or express (EXPRESS_SCAN capsules)
    rate_hz: float = 10.0  # revolutions per second expected
    timeout_s: float = 1.0
    beams: int = 0  # bins of the published scan; 0: the first revolution's sample count
    angle_offset_deg: float = 0.0  # device 0 deg relative to the laser frame's x axis
    range_min_m: float = 0.15
    range_max_m: float = 0.0  # 0: from the model GET_INFO reports
    frame: str = "laser"
    mount: tuple[float, float, float] = (0.20, 0.0, 0.0)
    emulate: bool = False


@dataclass(frozen=True)
class BmpConfig:
    driver: str = "bmp280"  # bmp280, bme280 or bmp388: the chip id must match
    bus: int = 1  # /dev/i2c-<bus>
    address: int = 0x76  # 0x76 (SDO low) or 0x77
    osrs_p: int = 16  # pressure oversampling (datasheet Table 7, indoor navigation: x16)
    osrs_t: int = 2  # temperature oversampling (x2)
    iir: int = 16  # IIR filter coefficient (1 = off; BMP388 takes 1..128)
    standby_ms: float = 0.5  # BMP280 normal mode standby (ODR 26.3 Hz with x16 / x2)
    rate_hz: float = 20.0  # reads per second
    noise_pa: float = 4.0  # reported as the reading's variance (noise_pa ** 2)
    backoff_s: float = 0.5  # retry interval while the sensor does not answer
    emulate: bool = False


@dataclass(frozen=True)
class KobukiConfig:
    driver: str = "kobuki"
    port: str = "/dev/kobuki"  # kobuki_ftdi's udev rule makes this link
    baudrate: int = 115200
    rate_hz: float = 50.0  # the base streams feedback every 20 ms
    timeout_s: float = 0.5
    cmd_timeout_s: float = 0.5  # no set_velocity for this long: the driver sends zero
    command_rate_hz: float = 20.0  # the current command is repeated at this rate
    wheelbase_m: float = 0.230
    wheel_radius_m: float = 0.035
    ticks_per_rev: float = 2578.33
    emulate: bool = False


@dataclass(frozen=True)
class RealSenseConfig:
    driver: str = "realsense"
    serial: str = ""  # empty: the first D4xx found
    width: int = 640
    height: int = 480
    fps: int = 15
    timeout_s: float = 2.0  # a wait for frames longer than this restarts the pipeline
    align_to_color: bool = True
    jpeg_quality: int = 80
    frame: str = "camera"
    mount: tuple[float, float, float] = (0.10, 0.0, 0.0)
    mount_height_m: float = 1.0
    emulate: bool = False


DRIVERS: dict[str, dict[str, type]] = {
    "lidar": {"sim": SimDeviceConfig, "hokuyo_scip": HokuyoConfig, "rplidar": RplidarConfig},
    "camera": {"sim": SimDeviceConfig, "realsense": RealSenseConfig},
    "barometer": {
        "sim": SimDeviceConfig,
        "bmp280": BmpConfig,
        "bme280": BmpConfig,
        "bmp388": BmpConfig,
    },
    "base": {"sim": SimDeviceConfig, "kobuki": KobukiConfig},
}


@dataclass(frozen=True)
class DevicesConfig:
    lidar: object = field(default_factory=SimDeviceConfig)
    camera: object = field(default_factory=SimDeviceConfig)
    barometer: object = field(default_factory=SimDeviceConfig)
    base: object = field(default_factory=SimDeviceConfig)

    @classmethod
    def from_config(cls, raw: object, where: str) -> DevicesConfig:
        """The config loader's hook: each device's dataclass depends on its driver name."""
        return parse_devices(raw, where or "devices")

    def get(self, role: str):
        return getattr(self, role)

    @property
    def all_sim(self) -> bool:
        return all(isinstance(self.get(r), SimDeviceConfig) for r in ROLES)

    @property
    def any_emulated(self) -> bool:
        return any(getattr(self.get(r), "emulate", False) for r in ROLES)


def parse_devices(raw: object, where: str = "devices") -> DevicesConfig:
    """The ``devices:`` mapping -> DevicesConfig; every problem a ConfigError naming the field."""
    if raw is None:
        return DevicesConfig()
    if not isinstance(raw, dict):
        raise bad(where, "must be a mapping of devices", f"give some of {', '.join(ROLES)}")
    out = {}
    for role, spec in raw.items():
        at = f"{where}.{role}"
        if role not in DRIVERS:
            raise bad(at, "is not a device", f"use one of {', '.join(ROLES)}")
        if not isinstance(spec, dict) or not isinstance(spec.get("driver", "sim"), str):
            raise bad(at, "must be a mapping with a driver name", "e.g. {driver: sim}")
        name = spec.get("driver", "sim")
        cls = DRIVERS[role].get(name)
        if cls is None:
            raise bad(
                f"{at}.driver", f"{name!r} is unknown", f"use one of {', '.join(DRIVERS[role])}"
            )
        cfg = build(cls, {**spec, "driver": name}, at)
        _check(cfg, at)
        out[role] = cfg
    return DevicesConfig(**out)


def _check(cfg: object, where: str) -> None:
    from services.hw_bridge.drivers.codec_bmp import IIR, IIR388, OSR388, OVERSAMPLING, STANDBY_MS

    checks: list[tuple[bool, str, str]] = []
    if hasattr(cfg, "rate_hz"):
        checks.append((0 < cfg.rate_hz <= 1000, "rate_hz", "use 0 < rate_hz <= 1000"))
    if hasattr(cfg, "timeout_s"):
        checks.append((0.05 <= cfg.timeout_s <= 30, "timeout_s", "use 0.05 .. 30 s"))
    if isinstance(cfg, HokuyoConfig):
        checks += [
            (
                cfg.emulate or 0 < cfg.port < 65536,
                "port",
                "use a TCP port 1 .. 65535 (0 only with emulate)",
            ),
            (cfg.mode in ("continuous", "polled"), "mode", "use continuous (MD) or polled (GD)"),
            (1 <= cfg.cluster <= 99, "cluster", "use 1 .. 99"),
        ]
    if isinstance(cfg, RplidarConfig):
        checks += [
            (cfg.mode in ("standard", "express"), "mode", "use standard or express"),
            (cfg.beams >= 0, "beams", "use 0 (auto) or more"),
        ]
    if isinstance(cfg, BmpConfig):
        is388 = cfg.driver == "bmp388"
        checks += [
            (cfg.address in (0x76, 0x77), "address", "use 0x76 or 0x77"),
            (
                cfg.osrs_p in (OSR388 if is388 else OVERSAMPLING) and cfg.osrs_p > 0,
                "osrs_p",
                "use 1, 2, 4, 8, 16 (BMP388: up to 32)",
            ),
            (
                cfg.osrs_t in (OSR388 if is388 else OVERSAMPLING) and cfg.osrs_t > 0,
                "osrs_t",
                "use 1, 2, 4, 8, 16",
            ),
            (
                cfg.iir in (IIR388 if is388 else IIR),
                "iir",
                "use 1 (off), 2, 4, 8, 16 (BMP388: up to 128)",
            ),
            (
                is388 or cfg.standby_ms in STANDBY_MS,
                "standby_ms",
                f"use one of {', '.join(str(k) for k in STANDBY_MS)}",
            ),
        ]
    if isinstance(cfg, KobukiConfig):
        checks += [
            (0.05 <= cfg.cmd_timeout_s <= 10, "cmd_timeout_s", "use 0.05 .. 10 s"),
            (cfg.command_rate_hz > 0, "command_rate_hz", "use > 0"),
        ]
    if isinstance(cfg, RealSenseConfig):
        checks += [
            (1 <= cfg.jpeg_quality <= 100, "jpeg_quality", "use 1 .. 100"),
            (
                cfg.width > 0 and cfg.height > 0 and cfg.fps > 0,
                "fps",
                "use positive sizes and rate",
            ),
        ]
    for ok, name, fix in checks:
        if not ok:
            raise bad(f"{where}.{name}", f"{getattr(cfg, name)!r} is invalid", fix)
