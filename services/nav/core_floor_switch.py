"""Floor switch: carry the robot's pose (and its uncertainty) from one floor's map frame into
another's after an elevator ride, then re-initialise AMCL there.

Every floor map is in its own SLAM frame, so the pose on the old floor means nothing on the new
one until it is carried across. Two ways:

* ``door`` (preferred when the ride's elevator is known): the car is a rigid box that moves only
  vertically, so the robot's pose relative to the car's door line is the same on both floors.
  With D_f the door frame of the elevator's stop on floor f (origin at the door centre, x along
  the inward normal into the car), ``pose_to = D_to . D_from^-1 . pose_from``. Its error is that
  of the two door annotations only (a few cm), independent of how well the floors align
  elsewhere. The covariance is rotated into the new frame and inflated by the annotation
  uncertainty plus half the difference of the two annotated door widths (a width mismatch
  means at least one corner is off).
* ``transform``: through the building frame, ``pose_to = T_to^-1 . T_from . pose_from`` where
  T_f takes floor f's frame into the reference frame (``Building.transform_to_reference``, or
  map_mux's ``FloorTransform`` messages). The covariance is inflated by the alignment residuals
  (``rms_m`` of each transform) in x and y and by ``rms / lever_arm_m`` in yaw: a feature fit
  with residual r over features about ``lever_arm_m`` apart is uncertain by about r / lever in
  angle.

Both add ``min_sigma_xy_m`` / ``min_sigma_yaw_rad`` so that AMCL's particle cloud is never too
tight to absorb unmodelled error. The filter is then re-initialised with N(pose, cov) on the new
map (``relocalize``); the likelihood field pulls it in within the first metres of driving.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from services.nav.core_amcl import Amcl
from shared.building import Building, Door
from shared.geometry import SE2, fit_rigid_2d, wrap_angle
from shared.msgs import FloorTransform


class FloorSwitchError(ValueError):
    """The pose cannot be carried (unknown floor, elevator not serving both floors, ...)."""


@dataclass(frozen=True)
class FloorSwitchConfig:
    door_annotation_sigma_m: float = 0.05  # std of one annotated door corner [m]
    lever_arm_m: float = 5.0  # typical feature spread for the yaw part of an alignment residual [m]
    min_sigma_xy_m: float = 0.10
    min_sigma_yaw_rad: float = 0.05


@dataclass(frozen=True)
class CarriedPose:
    pose: tuple[float, float, float]
    cov: np.ndarray
    method: str  # "door" or "transform"
    from_floor: str
    to_floor: str


def door_frame(door: Door) -> SE2:
    """Frame at the door centre with x pointing into the car (the inward normal)."""
    nx, ny = door.inward_normal
    cx, cy = door.center
    return SE2(cx, cy, math.atan2(ny, nx))


def _rotate_cov(cov: np.ndarray, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    r = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return r @ cov @ r.T


def _check(pose: tuple[float, float, float], cov: np.ndarray) -> tuple[SE2, np.ndarray]:
    p = np.asarray(pose, float).ravel()
    c = np.asarray(cov, float)
    if p.shape != (3,) or not np.isfinite(p).all():
        raise FloorSwitchError(f"pose must be 3 finite numbers (x, y, yaw), got {pose!r}")
    if c.shape != (3, 3) or not np.isfinite(c).all():
        raise FloorSwitchError(f"covariance must be a finite 3x3 matrix, got shape {c.shape}")
    return SE2(float(p[0]), float(p[1]), float(p[2])), (c + c.T) / 2


def _inflate(cov: np.ndarray, var_xy: float, var_yaw: float, cfg: FloorSwitchConfig) -> np.ndarray:
    out = cov.copy()
    out[0, 0] += var_xy
    out[1, 1] += var_xy
    out[2, 2] += var_yaw
    out[0, 0] = max(out[0, 0], cfg.min_sigma_xy_m**2)
    out[1, 1] = max(out[1, 1], cfg.min_sigma_xy_m**2)
    out[2, 2] = max(out[2, 2], cfg.min_sigma_yaw_rad**2)
    return out


def carry_by_door(
    pose_xyyaw, cov, door_from: Door, door_to: Door, cfg: FloorSwitchConfig = FloorSwitchConfig()
):
    """Pose relative to the car door preserved: ``D_to . D_from^-1 . pose``. Returns (pose, cov)."""
    p, c = _check(pose_xyyaw, cov)
    d_from, d_to = door_frame(door_from), door_frame(door_to)
    t = d_to @ d_from.inverse()
    out = t @ p
    width_gap = abs(door_from.width_m - door_to.width_m) / 2
    var_xy = 2 * cfg.door_annotation_sigma_m**2 + width_gap**2
    var_yaw = (
        4 * cfg.door_annotation_sigma_m**2 / max(min(door_from.width_m, door_to.width_m), 0.1) ** 2
    )
    return out.as_tuple(), _inflate(_rotate_cov(c, t.yaw), var_xy, var_yaw, cfg)


def carry_by_transform(
    pose_xyyaw,
    cov,
    from_to_ref: SE2,
    to_to_ref: SE2,
    rms_m: float,
    cfg: FloorSwitchConfig = FloorSwitchConfig(),
):
    """Through the common frame: ``T_to^-1 . T_from . pose``, inflated by the residual. Returns
    (pose, cov)."""
    p, c = _check(pose_xyyaw, cov)
    if not (rms_m >= 0 and math.isfinite(rms_m)):
        raise FloorSwitchError(f"alignment rms_m must be >= 0, got {rms_m}")
    t = to_to_ref.inverse() @ from_to_ref
    out = t @ p
    return out.as_tuple(), _inflate(
        _rotate_cov(c, t.yaw), rms_m**2, (rms_m / cfg.lever_arm_m) ** 2, cfg
    )


def _fit_rms(building: Building, floor_id: str) -> float:
    """Residual [m] of the feature fit behind ``transform_to_reference`` (0 for the reference)."""
    if floor_id == building.reference_floor or building.floor(floor_id).to_reference is not None:
        return 0.0
    _, src, dst = building.common_features(floor_id, building.reference_floor)
    t = fit_rigid_2d(src, dst)
    return float(np.sqrt(np.mean(np.sum((t.apply(src) - dst) ** 2, axis=1))))


def _transform_of(
    floor_id: str, building: Building, transforms: Mapping[str, FloorTransform | SE2] | None
) -> tuple[SE2, float, str]:
    """(floor -> common frame, residual rms [m], name of the common frame)."""
    if transforms is not None and floor_id in transforms:
        t = transforms[floor_id]
        if isinstance(t, FloorTransform):
            return SE2(t.x, t.y, t.yaw), float(t.rms_m), t.to_floor or building.reference_floor
        return t, 0.0, building.reference_floor
    try:
        return (
            building.transform_to_reference(floor_id),
            _fit_rms(building, floor_id),
            building.reference_floor,
        )
    except KeyError as exc:
        raise FloorSwitchError(str(exc).strip("'\"")) from None


def carry_pose_detailed(
    pose_xyyaw,
    cov,
    from_floor: str,
    to_floor: str,
    building: Building,
    elevator_id: str | None = None,
    transforms: Mapping[str, FloorTransform | SE2] | None = None,
    cfg: FloorSwitchConfig = FloorSwitchConfig(),
) -> CarriedPose:
    """Carry a pose from ``from_floor``'s frame into ``to_floor``'s: by the car door when the
    elevator is named and serves both floors, else through the building transforms."""
    for f in (from_floor, to_floor):
        if f not in building.floors:
            raise FloorSwitchError(
                f"unknown floor {f!r} in building {building.name!r}; floors: "
                f"{', '.join(building.floors)}"
            )
    if from_floor == to_floor:
        p, c = _check(pose_xyyaw, cov)
        return CarriedPose(p.as_tuple(), c, "same_floor", from_floor, to_floor)
    if elevator_id is not None:
        e = building.elevators.get(elevator_id)
        if e is None:
            raise FloorSwitchError(
                f"unknown elevator {elevator_id!r}; elevators: {', '.join(building.elevators)}"
            )
        if not (e.serves(from_floor) and e.serves(to_floor)):
            raise FloorSwitchError(
                f"elevator {elevator_id!r} does not serve both floors {from_floor!r} and "
                f"{to_floor!r}"
            )
        pose, c = carry_by_door(pose_xyyaw, cov, e.stops[from_floor], e.stops[to_floor], cfg)
        return CarriedPose(pose, c, "door", from_floor, to_floor)
    t_from, rms_from, frame_from = _transform_of(from_floor, building, transforms)
    t_to, rms_to, frame_to = _transform_of(to_floor, building, transforms)
    if frame_from != frame_to:
        raise FloorSwitchError(
            f"transforms of floors {from_floor!r} and {to_floor!r} lead to different frames "
            f"({frame_from!r}, {frame_to!r})"
        )
    pose, c = carry_by_transform(pose_xyyaw, cov, t_from, t_to, math.hypot(rms_from, rms_to), cfg)
    return CarriedPose(pose, c, "transform", from_floor, to_floor)


def carry_pose(
    pose_xyyaw,
    cov,
    from_floor,
    to_floor,
    building,
    elevator_id=None,
    transforms=None,
    cfg: FloorSwitchConfig = FloorSwitchConfig(),
):
    """``carry_pose_detailed`` returning just (pose, cov)."""
    c = carry_pose_detailed(
        pose_xyyaw, cov, from_floor, to_floor, building, elevator_id, transforms, cfg
    )
    return c.pose, c.cov


def relocalize(
    amcl: Amcl,
    grid: np.ndarray,
    resolution_m: float,
    origin_xy: tuple[float, float],
    carried: CarriedPose,
) -> None:
    """Load the new floor's map into the filter and re-initialise it at the carried pose."""
    amcl.set_map(grid, resolution_m, origin_xy, carried.to_floor)
    amcl.initialize(carried.pose, carried.cov)


def pose_error(est_xyyaw, truth_xyyaw) -> tuple[float, float]:
    """(position error [m], |yaw error| [rad]) between two poses in the same frame."""
    return (
        math.hypot(est_xyyaw[0] - truth_xyyaw[0], est_xyyaw[1] - truth_xyyaw[1]),
        abs(float(wrap_angle(est_xyyaw[2] - truth_xyyaw[2]))),
    )
