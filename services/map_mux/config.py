"""map_mux parameters (``deploy/params/map_mux.yaml``), validated on load."""

from __future__ import annotations

from dataclasses import dataclass

from services.map_mux.alignment import AlignSettings
from services.map_mux.core_align import METHODS
from shared.config import check_units
from shared.config import need as _need


@dataclass(frozen=True)
class MapMuxConfig:
    alignment_file: str = ""  # "" = alignment.yaml beside the building file (if present)
    startup_align_method: str = (
        "ransac"  # floors with no stored transform: closed | ransac | refine | pso
    )
    require_confirmed: bool = False  # switch a robot's map only on a confirmed FloorState
    seed: int = 0  # RNG seed of RANSAC / PSO at start (replayable)
    robots: tuple[str, ...] = ()  # the deployment's robots (--robots); () = any robot
    align: AlignSettings = AlignSettings()  # the alignment methods' params (pso, ransac, refine)

    def __post_init__(self) -> None:
        def need(ok: bool, name: str, value: object, fix: str) -> None:
            _need(ok, "map_mux", name, value, fix)

        a = self.align
        for section in (a.pso, a.ransac, a.refine):
            check_units(section, "map_mux")
        need(
            self.startup_align_method in METHODS,
            "startup_align_method",
            self.startup_align_method,
            f"use one of {', '.join(METHODS)}",
        )
        need(
            0 < a.ransac.inlier_m < 10,
            "align.ransac.inlier_m",
            a.ransac.inlier_m,
            "use 0 .. 10 m, e.g. 0.5",
        )
        need(
            a.pso.n_particles >= 2,
            "align.pso.n_particles",
            a.pso.n_particles,
            "use at least 2 (the paper: 100)",
        )
        need(
            a.pso.max_iterations >= 1,
            "align.pso.max_iterations",
            a.pso.max_iterations,
            "use a positive count",
        )
        need(
            0 < a.refine.min_correspondence_m <= a.refine.max_correspondence_m,
            "align.refine.min_correspondence_m",
            a.refine.min_correspondence_m,
            "positive and at most max_correspondence_m",
        )
        need(
            a.refine.max_shift_m > 0,
            "align.refine.max_shift_m",
            a.refine.max_shift_m,
            "use a positive distance in m",
        )
