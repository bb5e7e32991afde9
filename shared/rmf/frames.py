"""Coordinate conversions of an RMF building into liftnav's per-floor frames (pure functions).

Each level keeps its own metric frame, as liftnav wants each floor's map in its own frame:
``(x, y)_m = scale * (x_px, -y_px)`` for ``reference_image`` files (the drawing's y runs down;
Open-RMF's building_map_tools flips it the same way), the file's metres for
``cartesian_meters``. The scale [m/px] is the mean of the level's measurements
(``distance / pixel length``); a level without any takes it from the fiducials it shares with
the reference level, as building_map_tools does (``Transform.set_from_fiducials``).

Level -> reference level (liftnav's ``to_reference``): the level's own ``transform`` where the
file gives one; the identity for ``cartesian_meters`` (every level is drawn in one frame);
else the closed-form least-squares rigid fit (``shared.geometry.fit_rigid_2d``) of the named
fiducials both levels carry. building_map_tools instead averages pairwise bearings and
distances; the least-squares fit is the exact minimiser of the squared residuals.

Lifts (building_map_tools ``lift.py``): the cabin centre ``(x, y)`` is in the pixels of the
lift's ``reference_floor_name``, ``yaw`` in its metric frame, ``width`` along the cabin's x and
``depth`` along its y. A door's side is the cabin edge its ``(x, y)`` is nearest to; the
landing (shaft) door stands on that edge pushed out by the 5 cm cabin-shaft gap, centred at
the door's x (front/back) or y (left/right), ``width`` wide. That landing door is liftnav's door
line: the two corners, left then right as seen from the hallway facing the car.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from shared.building import Door
from shared.geometry import SE2, fit_rigid_2d, wrap_angle
from shared.rmf.model import Level, Lift, LiftDoor, RmfBuilding, param
from shared.rosmap import Problem

GAP_M = 0.05  # building_map_tools' cabin-shaft gap per side; the landing door is on the shaft edge
DEFAULT_SCALE_M_PER_PX = 0.05  # a level nothing gives a scale for
FIT_WARN_M = 0.05  # fiducials that disagree by more than this after the fit are reported


class Warnings(list):
    """The conversion's warnings: ``Problem``s of severity "warning" about one file."""

    def __init__(self, path: object) -> None:
        super().__init__()
        self.path = str(path)

    def add(self, where: str, msg: str, fix: str) -> None:
        self.append(Problem(self.path, where, msg, fix, "warning"))


# -- scales and points --------------------------------------------------------------------------
def measured_scale(level: Level) -> float | None:
    """Mean ``distance / pixel length`` of the level's measurements [m/px]; None without any."""
    vals = []
    for m in level.measurements:
        a, b = level.vertices[m.a], level.vertices[m.b]
        d = param(m.params, "distance")
        length_px = math.hypot(b.x - a.x, b.y - a.y)
        if isinstance(d, (int, float)) and d > 0 and length_px > 0:
            vals.append(float(d) / length_px)
    return sum(vals) / len(vals) if vals else None


def _fiducial_px(level: Level) -> dict[str, tuple[float, float]]:
    out: dict[str, tuple[float, float]] = {}
    for f in level.fiducials:
        if f.name and f.name not in out:
            out[f.name] = (f.x, f.y)
    return out


def _scale_from_fiducials(level: Level, ref: Level, ref_scale: float) -> tuple[float | None, int]:
    """building_map_tools' scale of a level without measurements: the reference level's scale
    over the mean ratio of fiducial distances (level / reference); (None, n) below 2 shared."""
    fl, fr = _fiducial_px(level), _fiducial_px(ref)
    common = sorted(set(fl) & set(fr))
    ratios = [
        math.dist(fl[a], fl[b]) / math.dist(fr[a], fr[b])
        for a, b in itertools.combinations(common, 2)
        if math.dist(fr[a], fr[b]) > 0
    ]
    return (ref_scale / (sum(ratios) / len(ratios)) if ratios else None), len(common)


def level_scales(rmf: RmfBuilding, warns: Warnings) -> dict[str, float]:
    """Metres per file unit of every level (1.0 for cartesian_meters)."""
    if rmf.coordinate_system == "cartesian_meters":
        return {n: 1.0 for n in rmf.levels}
    ref = rmf.levels[rmf.reference_level]
    ref_scale = measured_scale(ref)
    if ref_scale is None:
        ref_scale = DEFAULT_SCALE_M_PER_PX
        warns.add(
            f"levels.{ref.name}.measurements",
            f"reference level has no measurements: assumed {ref_scale} m per pixel",
            "add a measurement (a line of known length) in the traffic editor",
        )
    scales: dict[str, float] = {}
    for name, lv in rmf.levels.items():
        s = ref_scale if name == ref.name else measured_scale(lv)
        if s is None:
            s, n = _scale_from_fiducials(lv, ref, ref_scale)
            where, fix = f"levels.{name}.measurements", "add a measurement in the traffic editor"
            if s is not None:
                warns.add(
                    where,
                    f"no measurements: {s:.5f} m/px from {n} fiducials shared with {ref.name}",
                    fix,
                )
            else:
                s = ref_scale
                warns.add(
                    where,
                    f"no measurements and {n} fiducials shared with {ref.name}: "
                    f"assumed its scale, {s:.5f} m/px",
                    fix,
                )
        scales[name] = s
    return scales


def to_metric(rmf: RmfBuilding, scale: float, x: float, y: float) -> tuple[float, float]:
    """File coordinates of one level -> metres in that level's frame."""
    return (x * scale, rmf.y_flip * y * scale)


def vertex_m(rmf: RmfBuilding, scale: float, level: Level, i: int) -> tuple[float, float]:
    v = level.vertices[i]
    return to_metric(rmf, scale, v.x, v.y)


def fiducials_m(rmf: RmfBuilding, scale: float, level: Level) -> dict[str, tuple[float, float]]:
    """Named fiducials of a level in its metric frame (the first of a repeated name)."""
    return {n: to_metric(rmf, scale, x, y) for n, (x, y) in _fiducial_px(level).items()}


# -- level alignment ------------------------------------------------------------------------------
@dataclass(frozen=True)
class LevelFit:
    transform: SE2 | None  # level frame -> reference level frame; None: unknown
    method: str  # "reference" | "transform" | "shared_frame" | "fiducials" | "none"
    rms_m: float = 0.0
    n_fiducials: int = 0


def fiducial_fit(
    rmf: RmfBuilding, scales: dict[str, float], name: str, warns: Warnings
) -> LevelFit:
    """The closed-form rigid fit of a level's named fiducials onto the reference level's."""
    ref = rmf.levels[rmf.reference_level]
    ref_f = fiducials_m(rmf, scales[ref.name], ref)
    own = fiducials_m(rmf, scales[name], rmf.levels[name])
    common = sorted(set(own) & set(ref_f))
    if len(common) < 2:
        warns.add(
            f"levels.{name}.fiducials",
            f"shares {len(common)} named fiducials with reference level {ref.name} "
            "(2 needed): no to_reference (map_mux aligns the floor from its features and "
            "door corners)",
            "add the same named fiducials on both levels",
        )
        return LevelFit(None, "none", n_fiducials=len(common))
    src = np.array([own[n] for n in common])
    dst = np.array([ref_f[n] for n in common])
    t = fit_rigid_2d(src, dst)
    resid = np.linalg.norm(t.apply(src) - dst, axis=1)
    for n, r in zip(common, resid, strict=True):
        if r > FIT_WARN_M:
            warns.add(
                f"levels.{name}.fiducials.{n}",
                f"disagrees by {r:.2f} m with level {ref.name} after the rigid fit",
                "check that it marks the same point on both levels",
            )
    return LevelFit(t, "fiducials", float(np.sqrt(np.mean(resid**2))), len(common))


def level_fits(rmf: RmfBuilding, scales: dict[str, float], warns: Warnings) -> dict[str, LevelFit]:
    """Every level's transform into the reference level (see the module docstring)."""
    out: dict[str, LevelFit] = {}
    for name, lv in rmf.levels.items():
        if name == rmf.reference_level:
            out[name] = LevelFit(SE2(), "reference")
        elif lv.transform is not None:
            t = {
                k: float(lv.transform.get(k, 0.0))
                for k in ("translation_x", "translation_y", "yaw")
            }
            out[name] = LevelFit(SE2(t["translation_x"], t["translation_y"], t["yaw"]), "transform")
        elif rmf.coordinate_system == "cartesian_meters":
            out[name] = LevelFit(SE2(), "shared_frame")
        else:
            out[name] = fiducial_fit(rmf, scales, name, warns)
    return out


# -- lifts ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CabinDoor:
    """A lift door in the cabin frame: the landing door's corners and the car it opens into."""

    name: str
    side: str  # front (+y) | back (-y) | right (+x) | left (-x)
    left: tuple[float, float]
    right: tuple[float, float]
    offset_m: float  # door centre off the middle of its cabin side
    car_width_m: float  # cabin extent along the door
    car_depth_m: float  # cabin extent across it


def cabin_door(lift: Lift, door: LiftDoor) -> CabinDoor:
    """Landing-door corners of one lift door in the cabin frame (building_map_tools' side rule)."""
    w, d = lift.width_m, lift.depth_m
    if abs(abs(door.x) - w / 2) <= abs(abs(door.y) - d / 2):  # on the right (+x) or left side
        sx = 1.0 if door.x > 0 else -1.0
        side = "right" if sx > 0 else "left"
        c, axis, off, size = (sx * (w / 2 + GAP_M), door.y), (0.0, 1.0), door.y, (d, w)
    else:  # front (+y) or back
        sy = 1.0 if door.y > 0 else -1.0
        side = "front" if sy > 0 else "back"
        c, axis, off, size = (door.x, sy * (d / 2 + GAP_M)), (1.0, 0.0), door.x, (w, d)
    h = door.width_m / 2
    p1 = (c[0] - axis[0] * h, c[1] - axis[1] * h)
    p2 = (c[0] + axis[0] * h, c[1] + axis[1] * h)
    # left/right seen from the hallway: the inward normal (p2 - p1 turned +90 deg) points inside
    nx, ny = -(p2[1] - p1[1]), p2[0] - p1[0]
    if nx * -c[0] + ny * -c[1] < 0:
        p1, p2 = p2, p1
    return CabinDoor(door.name, side, p1, p2, off, size[0], size[1])


def cabin_pose(rmf: RmfBuilding, scales: dict[str, float], lift: Lift) -> SE2:
    """Cabin frame -> metric frame of the lift's reference level."""
    x, y = to_metric(rmf, scales[lift.reference_level], lift.x, lift.y)
    return SE2(x, y, lift.yaw_rad)


def level_from_lift_frame(fits: dict[str, LevelFit], lift: Lift, level: str) -> SE2 | None:
    """Lift reference level frame -> ``level``'s frame, None where a transform is unknown."""
    if level == lift.reference_level:
        return SE2()
    a, b = fits[lift.reference_level].transform, fits[level].transform
    if a is None or b is None:
        return None
    return b.inverse() @ a


def door_axis_mismatch(cd: CabinDoor, door: LiftDoor) -> bool:
    """The file's motion_axis_orientation does not run along the side the door stands on."""
    want = 0.0 if cd.side in ("front", "back") else math.pi / 2
    return abs(float(wrap_angle(2 * (door.motion_axis_rad - want)))) > 0.2  # modulo pi


def rectangles_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Two convex quadrilaterals overlap (separating axis test on their edge normals)."""
    for poly in (a, b):
        for i in range(4):
            e = poly[(i + 1) % 4] - poly[i]
            n = np.array([-e[1], e[0]])
            pa, pb = a @ n, b @ n
            if pa.max() <= pb.min() + 1e-9 or pb.max() <= pa.min() + 1e-9:
                return False
    return True


def stop_door(pose_in_level: SE2, cd: CabinDoor) -> Door:
    """A cabin-frame door as a liftnav ``Door`` in a level's frame."""
    left = pose_in_level.apply(np.array(cd.left))
    right = pose_in_level.apply(np.array(cd.right))
    return Door((float(left[0]), float(left[1])), (float(right[0]), float(right[1])))
