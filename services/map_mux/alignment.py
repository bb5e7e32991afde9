"""Aligning a building's floors, the building frame, and the alignment sidecar file.

``align_floors(building, F, G, method)`` aligns floor F's frame into floor G's from their common
features (elevator door corners included) with one of the methods of ``core_align`` or, for
``refine``, RANSAC followed by ICP on the two maps (``core_refine``). ``BuildingFrames`` holds
every floor's transform into the reference floor (the building frame) and composes F -> G
through it. ``save_alignment`` / ``load_alignment`` keep the results in a sidecar YAML
(``alignment.yaml`` beside the building file), which map_mux loads, so the building file need
not carry them. Convention everywhere: ``p_G = R(yaw) p_F + (x, y)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from services.map_mux.core_align import (
    METHODS,
    AlignmentError,
    AlignResult,
    PsoParams,
    RansacParams,
    align_closed,
    align_pso,
    align_ransac,
    check_features,
    paper_translation_bound_m,
)
from services.map_mux.core_refine import RefineParams, refine_maps
from shared.building import Building
from shared.geometry import SE2

SIDECAR_NAME = "alignment.yaml"


@dataclass(frozen=True)
class AlignSettings:
    pso: PsoParams = PsoParams()
    pso_paper_bounds: bool = True  # translation bound = twice the larger map (eq. 10-11)
    ransac: RansacParams = RansacParams()
    refine: RefineParams = RefineParams()


@dataclass
class FloorLink:
    """One floor's transform into another (usually the reference floor)."""

    floor_id: str
    to_floor: str
    transform: SE2
    rms_m: float = 0.0
    method: str = ""


@dataclass
class BuildingFrames:
    """Every floor's transform into the reference floor's frame (the building frame)."""

    reference: str
    to_reference: dict[str, FloorLink] = field(default_factory=dict)

    def get(self, floor_id: str) -> SE2:
        if floor_id == self.reference:
            return SE2()
        try:
            return self.to_reference[floor_id].transform
        except KeyError:
            raise AlignmentError(
                f"floor {floor_id!r} has no transform to the reference floor {self.reference!r}"
            ) from None

    def between(self, floor_from: str, floor_to: str) -> SE2:
        """F -> G through the reference: T_G<-F = (T_ref<-G)^-1 @ T_ref<-F."""
        return self.get(floor_to).inverse() @ self.get(floor_from)


def align_floors(
    b: Building,
    floor_from: str,
    floor_to: str,
    method: str,
    rng: np.random.Generator,
    settings: AlignSettings = AlignSettings(),
) -> AlignResult:
    """Align ``floor_from`` into ``floor_to`` from their common features (and maps for refine)."""
    if method not in METHODS:
        raise AlignmentError(
            f"unknown alignment method {method!r}; use one of {', '.join(METHODS)}"
        )
    b.floor(floor_from), b.floor(floor_to)  # KeyError naming the floor if unknown
    names, src, dst = b.common_features(floor_from, floor_to)
    check_features(names, src, dst, floor_from, floor_to)
    if method == "closed":
        return align_closed(names, src, dst)
    if method == "ransac":
        return align_ransac(names, src, dst, rng, settings.ransac)
    if method == "pso":
        params = settings.pso
        if settings.pso_paper_bounds:
            ext = [abs(v) for f in (floor_from, floor_to) for v in _map_size_m(b, f)]
            bound = paper_translation_bound_m(*ext) if ext else params.translation_bound_m
            params = PsoParams(**{**params.__dict__, "translation_bound_m": bound})
        return align_pso(names, src, dst, rng, params)
    seed = align_ransac(names, src, dst, rng, settings.ransac)
    ref = refine_maps(b.load_map(floor_from), b.load_map(floor_to), seed.transform, settings.refine)
    out = AlignResult(ref.transform, "refine", 0.0, np.zeros(0), names, seed.inliers)
    out.residuals_m = np.linalg.norm(ref.transform.apply(src) - dst, axis=1)
    out.cost_j = float(np.sum(out.residuals_m**2))
    out.iterations = ref.iterations
    out.detail = {
        "seed": "ransac",
        "accepted": ref.accepted,
        "reason": ref.reason,
        "wall_overlap": round(ref.inlier_fraction, 4),
        "wall_rms_m": round(ref.rms_m, 4),
        "shift_from_seed_m": round(
            math.hypot(ref.transform.x - seed.transform.x, ref.transform.y - seed.transform.y), 4
        ),
        "turn_from_seed_deg": round(math.degrees(ref.transform.yaw - seed.transform.yaw), 4),
        "outliers": seed.outliers(),
    }
    return out


def _map_size_m(b: Building, floor_id: str) -> tuple[float, ...]:
    try:
        m = b.load_map(floor_id)
    except (OSError, ValueError):
        return ()
    return (m.width * m.resolution_m, m.height * m.resolution_m)


def align_all(
    b: Building, method: str, rng: np.random.Generator, settings: AlignSettings = AlignSettings()
) -> tuple[BuildingFrames, dict[str, str]]:
    """Every floor into the reference floor: directly where they share >= 2 features, otherwise
    through a floor already aligned that it does share features with. Returns (frames, problems)."""
    frames = BuildingFrames(b.reference_floor)
    todo = [f for f in b.floor_ids_by_level() if f != b.reference_floor]
    errors: dict[str, str] = {}
    progress = True
    while todo and progress:
        progress = False
        for f in list(todo):
            for via in [b.reference_floor, *frames.to_reference]:
                try:
                    r = align_floors(b, f, via, method, rng, settings)
                except AlignmentError as exc:
                    errors[f] = str(exc)
                    continue
                t = frames.get(via) @ r.transform
                frames.to_reference[f] = FloorLink(
                    f,
                    b.reference_floor,
                    t,
                    r.rms_m,
                    method if via == b.reference_floor else f"{method} via {via}",
                )
                todo.remove(f)
                errors.pop(f, None)
                progress = True
                break
    return frames, {f: errors.get(f, "not aligned") for f in todo}


# ---------------------------------------------------------------------------------------------
def sidecar_path(building_path: str | Path) -> Path:
    return Path(building_path).parent / SIDECAR_NAME


def save_alignment(path: str | Path, building: str, frames: BuildingFrames) -> None:
    """Write the transforms to a sidecar YAML (floor -> reference floor)."""
    doc = {
        "building": building,
        "reference_floor": frames.reference,
        "convention": "p_to = R(yaw) p_from + (x, y); x, y in metres, yaw in radians",
        "transforms": {
            f: {
                "to": ln.to_floor,
                "x": float(ln.transform.x),
                "y": float(ln.transform.y),
                "yaw": float(ln.transform.yaw),
                "rms_m": float(ln.rms_m),
                "method": ln.method,
            }
            for f, ln in sorted(frames.to_reference.items())
        },
    }
    Path(path).write_text(yaml.safe_dump(doc, sort_keys=False))


def load_alignment(path: str | Path, b: Building) -> BuildingFrames:
    """Read a sidecar; raise AlignmentError naming the file and field on anything malformed."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise AlignmentError(
            f"{path}: cannot read alignment file: {str(exc).splitlines()[0]}"
        ) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("transforms"), dict):
        raise AlignmentError(
            f"{path}: expected a mapping with 'transforms:' (write one with `liftnav align "
            "BUILDING --all --write`)"
        )
    if doc.get("building") not in (None, b.name):
        raise AlignmentError(f"{path}: building {doc.get('building')!r} is not {b.name!r}")
    ref = str(doc.get("reference_floor", b.reference_floor))
    if ref != b.reference_floor:
        raise AlignmentError(
            f"{path}: reference_floor {ref!r} differs from the building file's "
            f"{b.reference_floor!r}; re-run `liftnav align --all --write`"
        )
    frames = BuildingFrames(ref)
    for f, tr in doc["transforms"].items():
        f = str(f)
        where = f"{path}: transforms.{f}"
        if f not in b.floors:
            raise AlignmentError(f"{where}: unknown floor (floors: {', '.join(b.floors)})")
        if not isinstance(tr, dict) or not all(
            isinstance(tr.get(k), (int, float)) and math.isfinite(tr[k]) for k in ("x", "y", "yaw")
        ):
            raise AlignmentError(f"{where}: needs numbers x, y, yaw, got {tr!r}")
        if str(tr.get("to", ref)) != ref:
            raise AlignmentError(f"{where}: 'to' must be the reference floor {ref!r}")
        frames.to_reference[f] = FloorLink(
            f,
            ref,
            SE2(float(tr["x"]), float(tr["y"]), float(tr["yaw"])),
            float(tr.get("rms_m", 0.0)),
            str(tr.get("method", "sidecar")),
        )
    return frames
