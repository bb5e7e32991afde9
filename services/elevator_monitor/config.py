"""elevator_monitor configuration: a frozen dataclass loaded from YAML and validated.

``pressure_per_floor_pa`` comes, in order, from the calibration file (``calibration_file``,
written by ``liftnav elevator calibrate``), this config, the building file's prior, else 48 Pa.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import ClassVar
from pathlib import Path

import yaml

from services.elevator_monitor.core_door import DoorParams
from services.elevator_monitor.core_floor import FloorParams
from shared.config import ConfigError

DEFAULT_PRESSURE_PER_FLOOR_PA = 48.0  # the paper's value (Sec. IV)


@dataclass(frozen=True)
class MonitorConfig:
    PATHS_RELATIVE_TO_FILE: ClassVar[tuple[str, ...]] = ("calibration_file",)
    # -- door (eqs. 1-5) --
    robot_width_m: float = 0.5
    door_thickness_m: float = 0.15
    debounce_scans: int = 2
    short_margin_m: float = 0.25
    panel_tolerance_m: float = 0.05
    edge_margin_m: float = 0.05
    max_door_range_m: float = 6.0
    watch_other_doors: bool = True  # also publish every other door of the floor within range
    max_incidence_deg: float = 70.0
    min_door_rays: int = 5
    min_valid_fraction: float = 0.5
    max_occluded_fraction: float = 0.3
    gamma_weighting: str = "rays"
    max_pose_age_s: float = 1.0
    # -- floor (barometer) --
    initial_floor: str = ""
    pressure_per_floor_pa: float | None = None
    calibration_pressure_pa: float = 101325.0
    calibration_temperature_c: float = 21.0
    temperature_compensation: bool = True
    calibration_file: str = ""
    spread_pa: float = 0.6
    noise_pa: float = 3.0
    slope_window_s: float = 2.5
    mean_window_s: float = 1.0
    moving_rate_pa_s: float = 5.0
    stable_rate_pa_s: float = 2.5
    stable_s: float = 0.5
    max_residual_floors: float = 0.5
    transient_pa: float = 12.0
    min_posterior: float = 0.999
    door_settle_s: float = 1.0
    min_evidence_s: float = 0.5
    door_free_s: float = 6.0
    reference_s: float = 3.0
    baseline_window_s: float = 240.0
    drift_rate_pa_s: float = 0.03
    max_gap_s: float = 30.0
    door_max_age_s: float = 1.5
    track_tau_s: float = 20.0
    planner_max_age_s: float = 5.0
    startup_grace_s: float = 2.0
    untrusted_phases: tuple[str, ...] = ("ride",)
    # -- node --
    startup_wait_s: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name.endswith(("_m", "_s", "_pa", "_pa_s", "_deg")) and v is not None:
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                    raise ConfigError(f"elevator_monitor config: {f.name} must be a non-negative number, got {v!r}")
        for name in ("debounce_scans", "min_door_rays"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError(f"elevator_monitor config: {name} must be an integer >= 1, got {v!r}")
        if self.gamma_weighting not in ("rays", "width"):
            raise ConfigError(f"elevator_monitor config: gamma_weighting must be 'rays' or 'width', got {self.gamma_weighting!r}")
        for name in ("min_valid_fraction", "max_occluded_fraction", "max_residual_floors", "min_posterior"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not 0 <= v <= 1:
                raise ConfigError(f"elevator_monitor config: {name} must be in [0, 1], got {v!r}")
        if isinstance(self.calibration_temperature_c, bool) or not isinstance(self.calibration_temperature_c, (int, float)) or not -40 < self.calibration_temperature_c < 70:
            raise ConfigError(f"elevator_monitor config: calibration_temperature_c must be in (-40, 70) C, got {self.calibration_temperature_c!r}")
        if not isinstance(self.watch_other_doors, bool):
            raise ConfigError(f"elevator_monitor config: watch_other_doors must be true or false, got {self.watch_other_doors!r}")
        if not isinstance(self.temperature_compensation, bool):
            raise ConfigError(f"elevator_monitor config: temperature_compensation must be true or false, got {self.temperature_compensation!r}")
        if not 30_000.0 < self.calibration_pressure_pa < 120_000.0:
            raise ConfigError(f"elevator_monitor config: calibration_pressure_pa must be an absolute pressure in (30000, 120000) Pa, got {self.calibration_pressure_pa!r}")
        if self.robot_width_m <= 0:
            raise ConfigError("elevator_monitor config: robot_width_m must be positive")
        if self.pressure_per_floor_pa is not None and self.pressure_per_floor_pa <= 0:
            raise ConfigError(f"elevator_monitor config: pressure_per_floor_pa must be positive or null, got {self.pressure_per_floor_pa!r}")
        if not isinstance(self.initial_floor, str):
            object.__setattr__(self, "initial_floor", str(self.initial_floor))
        object.__setattr__(self, "untrusted_phases", tuple(self.untrusted_phases))

    def door_params(self) -> DoorParams:
        return DoorParams(
            robot_width_m=self.robot_width_m, door_thickness_m=self.door_thickness_m,
            short_margin_m=self.short_margin_m, panel_tolerance_m=self.panel_tolerance_m, edge_margin_m=self.edge_margin_m,
            max_range_m=self.max_door_range_m, max_incidence_rad=math.radians(self.max_incidence_deg),
            min_rays=self.min_door_rays, min_valid_fraction=self.min_valid_fraction,
            max_occluded_fraction=self.max_occluded_fraction, gamma_weighting=self.gamma_weighting,
        )

    def floor_params(self, building_prior_pa: float | None = None, storey_m: float = 4.0) -> FloorParams:
        """Floor parameters; Pa per floor from the calibration file, this config, the building prior
        (``storey_m``: the building's nominal storey, which Pa per floor refers to)."""
        ppf, spread, p_cal, t_cal = self.pressure_per_floor_pa, self.spread_pa, self.calibration_pressure_pa, self.calibration_temperature_c
        if self.calibration_file:
            cal = load_calibration(self.calibration_file)
            ppf, spread = cal["pressure_per_floor_pa"], cal.get("spread_pa", spread)
            p_cal = float(cal.get("calibration_pressure_pa", p_cal))
            t_cal = float(cal.get("calibration_temperature_c", t_cal))
            spread = cal.get("pressure_per_floor_sd_pa", spread)  # the fit's own uncertainty, when written
        ppf = ppf or building_prior_pa or DEFAULT_PRESSURE_PER_FLOOR_PA
        return FloorParams(
            pressure_per_floor_pa=float(ppf), calibration_pressure_pa=p_cal, calibration_temperature_c=t_cal,
            temperature_compensation=self.temperature_compensation, storey_m=float(storey_m), spread_pa=float(spread), noise_pa=self.noise_pa,
            slope_window_s=self.slope_window_s, mean_window_s=self.mean_window_s, moving_rate_pa_s=self.moving_rate_pa_s,
            stable_rate_pa_s=self.stable_rate_pa_s, stable_s=self.stable_s,
            max_residual_floors=self.max_residual_floors, max_gap_s=self.max_gap_s,
            transient_pa=self.transient_pa, min_posterior=self.min_posterior, min_evidence_s=self.min_evidence_s, door_settle_s=self.door_settle_s,
            door_free_s=self.door_free_s,
            reference_s=self.reference_s, baseline_window_s=self.baseline_window_s, drift_rate_pa_s=self.drift_rate_pa_s,
            door_max_age_s=self.door_max_age_s, track_tau_s=self.track_tau_s,
            planner_max_age_s=self.planner_max_age_s, startup_grace_s=self.startup_grace_s, untrusted_phases=self.untrusted_phases,
        )


def load_calibration(path: str | Path) -> dict:
    """The YAML written by ``liftnav elevator calibrate`` (needs a positive pressure_per_floor_pa)."""
    try:
        raw = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"cannot read calibration file {path}: {str(exc).splitlines()[0]} (run `liftnav elevator calibrate LOG.mcap --write {path}`)") from None
    ppf = raw.get("pressure_per_floor_pa") if isinstance(raw, dict) else None
    if isinstance(ppf, bool) or not isinstance(ppf, (int, float)) or not ppf > 0:
        raise ConfigError(f"calibration file {path}: pressure_per_floor_pa must be a positive number, got {ppf!r}")
    spread = raw.get("spread_pa", 0.0)
    if isinstance(spread, bool) or not isinstance(spread, (int, float)) or spread < 0:
        raise ConfigError(f"calibration file {path}: spread_pa must be a non-negative number, got {spread!r}")
    return raw
