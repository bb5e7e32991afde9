"""Sensor models of the simulator: lidar, wheel odometry, barometer with weather.

- Lidar: exact ranges (grid + door segments + leg/robot circles), Gaussian range noise, random
  dropouts (inf), readings below ``min_range_m`` dropped (inf), float32.
- Odometry: the true body velocities scaled by slip factors (a bias drawn once plus a
  first-order Gauss-Markov wander) and a heading drift, integrated in the ``odom`` frame
  (Thrun, Burgard, Fox, "Probabilistic Robotics", ch. 5.4: odometry as a noisy measurement).
- Barometer: P = P0(t) - rho g h + transient + noise, with rho = P0 / (R_d T) (ideal gas, dry air),
  P0(t) = p0 + A sin(2 pi t / 1 day + phase) + W(t), W the integral of a Gauss-Markov pressure
  tendency (smooth over minutes, a random walk of ~200 Pa over a day: weather); a door opening or
  closing nearby adds a pulse of random sign decaying with ``door_transient_s`` (the pressure
  step of a closing shaft door, cf. the paper's barometer discussion).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from services.hw_bridge.core_robot import integrate_unicycle
from services.hw_bridge.raycast import cast_circles, cast_segments
from services.hw_bridge.sim_config import BarometerSim, LidarSim, OdometrySim

G_MPS2 = 9.80665
R_DRY = 287.05  # J / (kg K)
DAY_S = 86400.0


@dataclass
class LidarModel:
    cfg: LidarSim

    def __post_init__(self) -> None:
        fov = math.radians(self.cfg.fov_deg)
        self.angle_min = -fov / 2
        self.angle_increment = fov / (self.cfg.beams - 1)
        self.rel_angles = self.angle_min + self.angle_increment * np.arange(self.cfg.beams)

    def ranges(
        self,
        caster,
        pose: tuple[float, float, float],
        segments: np.ndarray,
        circles: np.ndarray,
        radii: np.ndarray,
        rng: np.random.Generator,
        rel_angles: np.ndarray | None = None,
    ) -> np.ndarray:
        """Noisy ranges (float32) from the base pose (the mount is applied here), along the
        model's beams or ``rel_angles`` (laser frame [rad], for other lidar geometries)."""
        x, y, yaw = pose
        mx, my, myaw = self.cfg.mount
        c, s = math.cos(yaw), math.sin(yaw)
        lx, ly = x + c * mx - s * my, y + s * mx + c * my
        ang = (self.rel_angles if rel_angles is None else rel_angles) + (yaw + myaw)
        r = caster.cast(lx, ly, ang, self.cfg.max_range_m)
        if len(segments):
            r = np.minimum(r, cast_segments(segments, lx, ly, ang, self.cfg.max_range_m))
        if len(circles):
            r = np.minimum(r, cast_circles(circles, radii, lx, ly, ang, self.cfg.max_range_m)[0])
        finite = np.isfinite(r)
        r = np.where(finite, r + rng.normal(0.0, self.cfg.noise_m, r.size), np.inf)
        r[rng.random(r.size) < self.cfg.dropout] = np.inf
        r[r < self.cfg.min_range_m] = np.inf
        r[r > self.cfg.max_range_m] = np.inf
        return r.astype(np.float32)


@dataclass
class OdometryModel:
    cfg: OdometrySim
    rng: np.random.Generator
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    v: float = 0.0
    w: float = 0.0
    _bias_v: float = 0.0
    _bias_w: float = 0.0
    _wander_v: float = 0.0
    _wander_w: float = 0.0
    _drift: float = 0.0

    def __post_init__(self) -> None:
        self._bias_v = float(self.rng.normal(0.0, self.cfg.slip_linear))
        self._bias_w = float(self.rng.normal(0.0, self.cfg.slip_angular))
        self._drift = float(self.rng.normal(0.0, self.cfg.drift_rps))

    def step(self, v_true: float, w_true: float, dt_s: float) -> None:
        k = math.exp(-dt_s / 5.0)  # 5 s correlation time of the wander
        q = math.sqrt(1 - k * k)
        self._wander_v = k * self._wander_v + q * float(self.rng.normal(0.0, self.cfg.slip_linear))
        self._wander_w = k * self._wander_w + q * float(self.rng.normal(0.0, self.cfg.slip_angular))
        self.v = v_true * (1 + self._bias_v + self._wander_v)
        moving = abs(v_true) > 1e-3 or abs(w_true) > 1e-3
        self.w = w_true * (1 + self._bias_w + self._wander_w) + (self._drift if moving else 0.0)
        self.x, self.y, self.yaw = integrate_unicycle(
            self.x, self.y, self.yaw, self.v, self.w, dt_s
        )


@dataclass
class Weather:
    """Outdoor (reference) pressure P0(t): daily cycle plus the integral of a Gauss-Markov
    tendency."""

    cfg: BarometerSim
    rng: np.random.Generator
    walk_pa: float = 0.0
    rate_pa_s: float = 0.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        self.phase = float(self.rng.uniform(0, 2 * math.pi))
        self.rate_pa_s = float(self.rng.normal(0.0, self.cfg.weather_rate_std_pa_per_h / 3600.0))

    def step(self, dt_s: float) -> None:
        sigma = self.cfg.weather_rate_std_pa_per_h / 3600.0
        k = math.exp(-dt_s / (self.cfg.weather_rate_tau_h * 3600.0))
        self.rate_pa_s = k * self.rate_pa_s + math.sqrt(1 - k * k) * float(
            self.rng.normal(0.0, sigma)
        )
        self.walk_pa += self.rate_pa_s * dt_s

    def p0(self, t_s: float) -> float:
        return (
            self.cfg.p0_pa
            + self.cfg.daily_amplitude_pa * math.sin(2 * math.pi * t_s / DAY_S + self.phase)
            + self.walk_pa
        )


@dataclass
class BarometerModel:
    cfg: BarometerSim
    pulses: list[tuple[float, float]] = field(default_factory=list)  # (t0 [s], amplitude [Pa])

    def door_event(self, t_s: float, rng: np.random.Generator) -> None:
        amp = (
            self.cfg.door_transient_pa
            * float(rng.uniform(0.5, 1.0))
            * float(rng.choice([-1.0, 1.0]))
        )
        self.pulses.append((t_s, amp))
        self.pulses[:] = [
            (t0, a) for t0, a in self.pulses if t_s - t0 < 8 * self.cfg.door_transient_s
        ]

    def true_pa(self, weather: Weather, t_s: float, height_m: float) -> float:
        p0 = weather.p0(t_s)
        rho = p0 / (R_DRY * (self.cfg.temperature_c + 273.15))
        tr = sum(
            a * math.exp(-(t_s - t0) / self.cfg.door_transient_s)
            for t0, a in self.pulses
            if t_s >= t0
        )
        return p0 - rho * G_MPS2 * (height_m + self.cfg.mount_height_m) + tr

    def read(
        self, weather: Weather, t_s: float, height_m: float, rng: np.random.Generator
    ) -> float:
        return self.true_pa(weather, t_s, height_m) + float(rng.normal(0.0, self.cfg.noise_pa))
