"""The floor monitor's parameters, its ride stages and what it publishes (``core_floor``)."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from shared.config import check_units, need


class RideStage(enum.Enum):
    """Top-level view of the chart (``FloorMonitor.stage`` gives the innermost state)."""

    UNKNOWN = "unknown"
    AT_FLOOR = "at_floor"
    RIDING = "riding"
    STOPPED = "stopped"


@dataclass(frozen=True)
class FloorParams:
    pressure_per_floor_pa: float = 48.0  # calibrated pressure drop per nominal storey [Pa]
    calibration_pressure_pa: float = (
        101325.0  # absolute pressure it was calibrated at (rho ~ p) [Pa]
    )
    calibration_temperature_c: float = (
        21.0  # sensor temperature it was calibrated at (rho ~ 1/T) [C]
    )
    temperature_compensation: bool = True  # scale Pa/m by T_cal / T from Pressure.temperature_c
    storey_m: float = 4.0  # the nominal storey that Pa-per-floor refers to [m]
    spread_pa: float = 0.6  # 1-sigma uncertainty of pressure_per_floor_pa, per storey [Pa]
    noise_pa: float = 3.0  # 1-sigma barometer noise per sample (lower bound of the MAD) [Pa]
    slope_window_s: float = 2.5  # least-squares slope over this window [s]
    mean_window_s: float = 1.0  # the running estimate averages this much [s]
    min_samples: int = 4  # fewer samples in the window: slope unknown
    moving_rate_pa_s: float = 5.0  # |slope| above: moving [Pa/s]
    stable_rate_pa_s: float = 2.5  # |slope| below (for stable_s): stable [Pa/s]
    stable_s: float = 0.5  # [s]
    transient_pa: float = 12.0  # largest single pressure transient (HVAC, doors) [Pa]
    min_posterior: float = 0.999  # confirm a floor only at this posterior
    door_settle_s: float = (
        1.0  # samples this soon after the door opened are not evidence (door pulse) [s]
    )
    min_evidence_s: float = 0.5  # evidence this long (after the settle) before deciding [s]
    door_free_s: float = (
        6.0  # stopped this long with the door unseen (people in front): decide anyway [s]
    )
    reference_s: float = 3.0  # the reference is the median of this long before departure [s]
    baseline_window_s: float = 600.0  # the baseline fits this much time at known floors [s]
    drift_rate_pa_s: float = 0.03  # fastest weather + tide drift [Pa/s]
    max_residual_floors: float = (
        0.5  # hard cap: never confirm dp this far from the floor's [floors]
    )
    max_gap_s: float = 30.0  # a longer gap between samples: the reference may be stale [s]
    door_max_age_s: float = 1.5  # a door "open" older than this is not open [s]
    track_tau_s: float = 20.0  # time constant of the reported reference following drift [s]
    startup_grace_s: float = (
        2.0  # a planner "riding" this soon after start revokes the initial floor [s]
    )
    planner_max_age_s: float = 5.0  # a task status older than this is no anchor [s]
    untrusted_phases: tuple[str, ...] = ("ride",)  # task phases whose floor_id is not an anchor

    def __post_init__(self) -> None:
        where = "elevator_monitor floor"
        check_units(self, where)
        need(
            self.pressure_per_floor_pa > 0,
            where,
            "pressure_per_floor_pa",
            self.pressure_per_floor_pa,
            "use a positive number",
        )
        need(
            30_000.0 < self.calibration_pressure_pa < 120_000.0,
            where,
            "calibration_pressure_pa",
            self.calibration_pressure_pa,
            "an absolute pressure in (30000, 120000) Pa",
        )
        need(
            -40 < self.calibration_temperature_c < 70,
            where,
            "calibration_temperature_c",
            self.calibration_temperature_c,
            "use (-40, 70) C",
        )
        for name in ("max_residual_floors", "min_posterior"):
            need(0 <= getattr(self, name) <= 1, where, name, getattr(self, name), "use [0, 1]")

    @property
    def pa_per_m(self) -> float:
        return self.pressure_per_floor_pa / self.storey_m

    @property
    def pa_per_m_sd(self) -> float:
        return self.spread_pa / self.storey_m


@dataclass(frozen=True)
class FloorEstimate:
    """What the monitor publishes (a FloorState without the header)."""

    floor_id: str = ""
    level: int | None = None
    moving: bool = False
    confirmed: bool = False
    confidence: float = 0.0
    reference_pa: float | None = None
    delta_pa: float = 0.0
    elevator_id: str = ""
    state: str = RideStage.UNKNOWN.value
    reason: str = ""
