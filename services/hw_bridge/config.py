"""hw_bridge parameters (``deploy/params/hw_bridge.yaml``), validated on load."""

from __future__ import annotations

from dataclasses import dataclass, field

from services.hw_bridge.drivers.driver_config import DevicesConfig
from shared.config import need


@dataclass(frozen=True)
class HwBridgeConfig:
    cmd_timeout_s: float = 0.5  # watchdog: no velocity command for this long stops the base
    max_linear_mps: float = 1.0  # cmd/vel is clamped to the base's limits before it reaches it
    max_angular_rps: float = 1.5
    real_time_factor: float = 1.0  # sim speed; 0 = as fast as the machine can
    clock_rate_hz: float = 50.0  # liftnav/sim/clock
    truth_rate_hz: float = 10.0  # liftnav/sim/truth/**
    max_step_lag_s: float = 0.5  # sim falls behind wall time by at most this much, then runs slower
    publish_rgbd: bool = True
    publish_truth: bool = True
    devices: DevicesConfig = field(
        default_factory=DevicesConfig
    )  # the driver of each device (drivers/driver_config.py)
    auto_rtf: bool = (
        False  # real_time_factor is where to start; then the largest the machine sustains
    )
    auto_rtf_max: float = 1.0  # auto mode never runs faster than this

    def __post_init__(self) -> None:
        for ok, name, fix in [
            (0.05 <= self.cmd_timeout_s <= 10, "cmd_timeout_s", "use 0.05 .. 10 s"),
            (0 < self.max_linear_mps <= 5, "max_linear_mps", "use 0 .. 5 m/s (the base's limit)"),
            (0 < self.max_angular_rps <= 10, "max_angular_rps", "use 0 .. 10 rad/s"),
            (
                0 <= self.real_time_factor <= 100,
                "real_time_factor",
                "use 0 (as fast as possible) .. 100",
            ),
            (0 < self.clock_rate_hz <= 1000, "clock_rate_hz", "use 1 .. 1000 Hz"),
            (0 < self.truth_rate_hz <= 100, "truth_rate_hz", "use 1 .. 100 Hz"),
            (self.max_step_lag_s > 0, "max_step_lag_s", "use a positive time"),
            (0.02 <= self.auto_rtf_max <= 100, "auto_rtf_max", "use 0.02 .. 100"),
        ]:
            need(ok, "hw_bridge", name, getattr(self, name), fix)
