"""``check_building(path)``: every problem of a building file (``liftnav building check``): the
parse's, and those that need the maps: locations in occupied or unknown cells, the hallway side
of each door, features that disagree after alignment."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shared.building import Building, _parse
from shared.geometry import fit_rigid_2d
from shared.rosmap import BuildingError, FloorMap, Problem

ALIGN_TOLERANCE_M = 0.5  # features that disagree by more than this after alignment are reported


def check_building(path: str | Path, align_tolerance_m: float = ALIGN_TOLERANCE_M) -> list[Problem]:
    """Every problem of a building file, including its maps, door sides and feature alignment."""
    path = Path(path)
    b, problems = _parse(path)
    if b is None:
        return problems
    maps = _load_maps(b, path, problems)
    problems += _location_problems(b, path, maps)
    problems += _door_side_problems(b, path, maps)
    problems += _alignment_problems(b, path, align_tolerance_m)
    return problems


def _load_maps(b: Building, path: Path, problems: list[Problem]) -> dict[str, FloorMap]:
    """The maps of the floors that have one; a map that does not load adds its problems."""
    maps: dict[str, FloorMap] = {}
    for fid, f in b.floors.items():
        if not str(f.map_path) or str(f.map_path) == ".":
            continue
        try:
            maps[fid] = b.load_map(fid)
        except BuildingError as exc:
            for p in exc.problems:
                problems.append(
                    Problem(
                        str(path), f"floors[{fid}].map", f"{p.file}: {p.field}: {p.message}", p.fix
                    )
                )
    return maps


def _location_problems(b: Building, path: Path, maps: dict[str, FloorMap]) -> list[Problem]:
    """Locations on occupied cells (errors) or in unknown space (warnings)."""
    problems = []
    for fid, f in b.floors.items():
        m = maps.get(fid)
        if m is None:
            continue
        for name, (x, y, _) in f.locations.items():
            v = m.value_at(x, y)
            if v >= 65:
                problems.append(
                    Problem(
                        str(path),
                        f"floors[{fid}].locations.{name}",
                        f"({x:.2f}, {y:.2f}) is an occupied cell of the map",
                        "move the location into free space",
                    )
                )
            elif v != 0:
                problems.append(
                    Problem(
                        str(path),
                        f"floors[{fid}].locations.{name}",
                        f"({x:.2f}, {y:.2f}) is in unknown space of the map (a room not mapped?)",
                        "move it into mapped free space if robots must reach it",
                        "warning",
                    )
                )
    return problems


def _door_side_problems(b: Building, path: Path, maps: dict[str, FloorMap]) -> list[Problem]:
    """Doors whose hallway side is not free on the map: corners swapped or misplaced."""
    problems = []
    for e in b.elevators.values():
        for fid, door in e.stops.items():
            m = maps.get(fid)
            if m is None:
                continue
            nx, ny = door.inward_normal
            ax, ay = door.along
            cx, cy = door.center
            samples = [
                (cx - nx * dist + ax * off, cy - ny * dist + ay * off)
                for dist in (0.5, 0.7)
                for off in (-0.3, 0.0, 0.3)
            ]
            free = sum(m.value_at(x, y) == 0 for x, y in samples)
            if free < len(samples) - 1:
                problems.append(
                    Problem(
                        str(path),
                        f"elevators[{e.id}].stops.{fid}.door",
                        "hallway side of the door (0.5-0.7 m from the line, facing the car) "
                        f"is not free ({free}/{len(samples)} free)",
                        "check the corners' order (left, right seen from the hallway) "
                        "and coordinates",
                    )
                )
    return problems


def _alignment_problems(b: Building, path: Path, align_tolerance_m: float) -> list[Problem]:
    """Floors without two features shared with the reference floor, features that disagree."""
    problems = []
    for fid in b.floors:
        if fid == b.reference_floor or b.floors[fid].to_reference is not None:
            continue
        names, src, dst = b.common_features(fid, b.reference_floor)
        if len(names) < 2:
            problems.append(
                Problem(
                    str(path),
                    f"floors[{fid}]",
                    f"shares {len(names)} features with reference floor {b.reference_floor!r}; "
                    "need >= 2 to align",
                    "add features on both floors, an elevator stop on both, or to_reference",
                )
            )
            continue
        t = fit_rigid_2d(src, dst)
        resid = np.linalg.norm(t.apply(src) - dst, axis=1)
        for n, r in zip(names, resid, strict=True):
            if r > align_tolerance_m:
                problems.append(
                    Problem(
                        str(path),
                        f"floors[{fid}].features.{n}",
                        f"disagrees by {r:.2f} m with floor {b.reference_floor!r} after alignment",
                        "check the point on both floors (mislabelled or misplaced?)",
                    )
                )
    return problems
