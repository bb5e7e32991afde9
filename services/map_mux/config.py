"""map_mux parameters (``deploy/params/map_mux.yaml``), validated on load."""

from __future__ import annotations

import math
from dataclasses import dataclass

from services.map_mux.alignment import AlignSettings
from services.map_mux.core_align import METHODS, PsoParams, RansacParams
from services.map_mux.core_refine import RefineParams
from shared.config import ConfigError


@dataclass(frozen=True)
class MapMuxConfig:
    alignment_file: str = ""  # "" = alignment.yaml beside the building file (if present)
    startup_align_method: str = "ransac"  # floors with no stored transform: closed | ransac | refine | pso
    require_confirmed: bool = False  # switch a robot's map only on a confirmed FloorState
    seed: int = 0  # RNG seed of RANSAC / PSO at start (replayable)
    ransac_inlier_m: float = 0.5
    pso_particles: int = 100
    pso_max_iterations: int = 400
    pso_translation_bound_m: float = 0.0  # 0 = the paper's bound: twice the larger map's size
    refine_max_correspondence_m: float = 1.0
    refine_min_correspondence_m: float = 0.15
    refine_max_shift_m: float = 2.0

    def __post_init__(self) -> None:
        def need(ok: bool, name: str, fix: str) -> None:
            if not ok:
                raise ConfigError(f"map_mux config: {name} = {getattr(self, name)!r} is invalid ({fix})")

        need(self.startup_align_method in METHODS, "startup_align_method", f"use one of {', '.join(METHODS)}")
        need(0 < self.ransac_inlier_m < 10, "ransac_inlier_m", "use 0 .. 10 m, e.g. 0.5")
        need(self.pso_particles >= 2, "pso_particles", "use at least 2 (the paper: 100)")
        need(self.pso_max_iterations >= 1, "pso_max_iterations", "use a positive count")
        need(self.pso_translation_bound_m >= 0 and math.isfinite(self.pso_translation_bound_m), "pso_translation_bound_m", "0 for the paper's bound or a positive distance in m")
        need(0 < self.refine_min_correspondence_m <= self.refine_max_correspondence_m, "refine_min_correspondence_m", "positive and at most refine_max_correspondence_m")
        need(self.refine_max_shift_m > 0, "refine_max_shift_m", "use a positive distance in m")

    def align_settings(self) -> AlignSettings:
        return AlignSettings(
            pso=PsoParams(n_particles=self.pso_particles, max_iterations=self.pso_max_iterations, translation_bound_m=self.pso_translation_bound_m or 200.0),
            pso_paper_bounds=self.pso_translation_bound_m == 0,
            ransac=RansacParams(inlier_m=self.ransac_inlier_m),
            refine=RefineParams(max_correspondence_m=self.refine_max_correspondence_m, min_correspondence_m=self.refine_min_correspondence_m, max_shift_m=self.refine_max_shift_m),
        )
