"""elevator_monitor configuration: its cores' params nested (``door``, ``floor``), loaded by
``shared.config``.

``pressure_per_floor_pa`` comes, in order, from the calibration file (``calibration_file``,
written by ``liftnav elevator calibrate``), this config, the building file's prior, else 48 Pa.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import ClassVar

import yaml

from services.elevator_monitor.core_door import DoorParams
from services.elevator_monitor.core_floor_params import FloorParams
from shared.config import ConfigError, check_units, need

DEFAULT_PRESSURE_PER_FLOOR_PA = 48.0  # the paper's value (Sec. IV)


@dataclass(frozen=True)
class MonitorConfig:
    """The door monitor's params (``door``), the floor monitor's (``floor``), and the node's."""

    PATHS_RELATIVE_TO_FILE: ClassVar[tuple[str, ...]] = ("calibration_file",)
    door: DoorParams = DoorParams()
    debounce_scans: int = 2  # k scans must agree before a door's state changes
    watch_other_doors: bool = True  # also publish every other door of the floor within range
    max_pose_age_s: float = 1.0  # a scan is placed only with a pose this close in time
    floor: FloorParams = FloorParams()
    initial_floor: str = ""  # the floor the robot starts on ("" = unknown until the planner says)
    pressure_per_floor_pa: float | None = (
        None  # None: the calibration file, else the building's prior
    )
    calibration_file: str = ""  # written by `liftnav elevator calibrate` (relative to this file)
    startup_wait_s: float = 1.0  # FloorState held back this long after start (a restart mid-ride)

    def __post_init__(self) -> None:
        check_units(self, "elevator_monitor")
        need(
            self.debounce_scans >= 1,
            "elevator_monitor",
            "debounce_scans",
            self.debounce_scans,
            "use 1 or more",
        )
        ppf = self.pressure_per_floor_pa
        need(
            ppf is None or ppf > 0,
            "elevator_monitor",
            "pressure_per_floor_pa",
            ppf,
            "a positive number or null",
        )

    def floor_params(
        self, building_prior_pa: float | None = None, storey_m: float = 4.0
    ) -> FloorParams:
        """``floor`` with Pa per floor from the calibration file, else this config, else the
        building's prior, else the paper's 48 Pa (``storey_m``: the building's nominal storey,
        which Pa per floor refers to)."""
        f = self.floor
        ppf, spread = self.pressure_per_floor_pa, f.spread_pa
        p_cal, t_cal = f.calibration_pressure_pa, f.calibration_temperature_c
        if self.calibration_file:
            cal = load_calibration(self.calibration_file)
            ppf = cal["pressure_per_floor_pa"]
            p_cal = float(cal.get("calibration_pressure_pa", p_cal))
            t_cal = float(cal.get("calibration_temperature_c", t_cal))
            spread = cal.get(
                "pressure_per_floor_sd_pa", cal.get("spread_pa", spread)
            )  # the fit's own uncertainty
        ppf = ppf or building_prior_pa or DEFAULT_PRESSURE_PER_FLOOR_PA
        return replace(
            f,
            pressure_per_floor_pa=float(ppf),
            calibration_pressure_pa=p_cal,
            calibration_temperature_c=t_cal,
            storey_m=float(storey_m),
            spread_pa=float(spread),
        )


def load_calibration(path: str | Path) -> dict:
    """The YAML written by ``liftnav elevator calibrate`` (needs a positive
    pressure_per_floor_pa)."""
    try:
        raw = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(
            f"cannot read calibration file {path}: {str(exc).splitlines()[0]} "
            f"(run `liftnav elevator calibrate LOG.mcap --write {path}`)"
        ) from None
    ppf = raw.get("pressure_per_floor_pa") if isinstance(raw, dict) else None
    if isinstance(ppf, bool) or not isinstance(ppf, (int, float)) or not ppf > 0:
        raise ConfigError(
            f"calibration file {path}: pressure_per_floor_pa must be a positive number, got {ppf!r}"
        )
    spread = raw.get("spread_pa", 0.0)
    if isinstance(spread, bool) or not isinstance(spread, (int, float)) or spread < 0:
        raise ConfigError(
            f"calibration file {path}: spread_pa must be a non-negative number, got {spread!r}"
        )
    return raw
