"""One floor of the simulated building: its map in its own frame, the elevator cars carved into it,
its true placement in the building, and the prepared ray caster.

Cars: each car an elevator has at this floor is carved into the grid as a free box of
``max(car_width_m, door width + 0.1)`` x ``car_depth_m`` beyond the door line, with 10 cm car
walls on its sides and back and a front wall (the first 10 cm beyond the line) beside the door
opening; a strip on the hallway side
of the door line is cleared (SLAM maps record the closed door as a wall). The door itself is
not in the grid: it is a dynamic segment (see ``door_segments``).

Placement (floor frame -> building/reference frame), first that exists: the floor's
``to_reference`` in the building file, the generator's truth file ``sim_truth.yaml`` beside the
building file (``floors: {<id>: {x, y, yaw}}``), else ``Building.transform_to_reference`` (the
closed-form alignment of the features, which then counts as the truth).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from services.hw_bridge.raycast import GridCaster
from shared.building import Building, Door, FloorMap
from shared.geometry import SE2

CAR_WALL_M = 0.10  # car wall thickness
DOORWAY_CLEAR_M = 0.40  # hallway strip cleared in front of the door line
TRUTH_FILE = "sim_truth.yaml"


@dataclass(frozen=True)
class CarStop:
    """Geometry of one elevator's car at one floor (floor frame)."""

    elevator_id: str
    door: Door
    width_m: float  # inside width used (>= door width)
    depth_m: float
    frame: SE2  # car frame: origin at the door centre, +x into the car (inward normal)

    def to_car(self, x: float, y: float) -> tuple[float, float]:
        """Floor point -> (depth beyond the door line, lateral offset) in the car frame."""
        c, s = (
            math.cos(self.frame.yaw),
            math.sin(self.frame.yaw),
        )  # (plain floats: called for every person, every tick)
        dx, dy = x - self.frame.x, y - self.frame.y
        return c * dx + s * dy, -s * dx + c * dy

    def from_car(self, d: float, lat: float) -> tuple[float, float]:
        """(depth, lateral) in the car frame -> floor point."""
        c, s = math.cos(self.frame.yaw), math.sin(self.frame.yaw)
        return self.frame.x + c * d - s * lat, self.frame.y + s * d + c * lat

    def contains(self, x: float, y: float, margin_m: float = 0.0) -> bool:
        """Inside the car interior (shrunk by ``margin_m``)."""
        d, lat = self.to_car(x, y)
        return margin_m < d < self.depth_m - margin_m and abs(lat) < self.width_m / 2 - margin_m

    def interior_point(self, d_frac: float, lat_frac: float) -> tuple[float, float]:
        """A point inside the car: d_frac, lat_frac in [0, 1] across depth and width."""
        d = 0.25 + d_frac * (self.depth_m - 0.5)
        lat = (lat_frac - 0.5) * (self.width_m - 0.6)
        p = self.frame.apply(np.array([d, lat]))
        return float(p[0]), float(p[1])

    def hall_point(self, dist_m: float, lat_m: float = 0.0) -> tuple[float, float]:
        """A point on the hallway side, ``dist_m`` in front of the door line."""
        return self.from_car(-dist_m, lat_m)


@dataclass
class FloorSim:
    id: str
    level: int
    elevation_m: float  # height above the lowest floor
    map: FloorMap
    blocked: np.ndarray  # bool (H, W) rows bottom-first: walls, unknown space, car walls
    car_mask: np.ndarray  # bool (H, W): car interiors and walls (for the camera)
    caster: GridCaster
    to_building: SE2
    cars: dict[str, CarStop] = field(default_factory=dict)
    locations: dict[str, tuple[float, float, float]] = field(default_factory=dict)

    @property
    def resolution_m(self) -> float:
        return self.map.resolution_m

    @property
    def origin_xy(self) -> tuple[float, float]:
        return (self.map.origin[0], self.map.origin[1])

    def is_blocked(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) points -> bool: blocked cell or outside the grid."""
        xy = np.asarray(xy, float)
        c = np.floor((xy[..., 0] - self.origin_xy[0]) / self.resolution_m).astype(np.int64)
        r = np.floor((xy[..., 1] - self.origin_xy[1]) / self.resolution_m).astype(np.int64)
        h, w = self.blocked.shape
        ok = (c >= 0) & (c < w) & (r >= 0) & (r < h)
        out = np.ones(np.shape(c), bool)
        out[ok] = self.blocked[r[ok], c[ok]]
        return out


def car_frame(door: Door) -> SE2:
    nx, ny = door.inward_normal
    cx, cy = door.center
    return SE2(cx, cy, math.atan2(ny, nx))


def carve_car(blocked: np.ndarray, car_mask: np.ndarray, fmap: FloorMap, stop: CarStop) -> None:
    """Carve one car (interior free, walls blocked, doorway cleared) into ``blocked`` in place."""
    res = fmap.resolution_m
    ox, oy = fmap.origin[0], fmap.origin[1]
    reach = (
        math.hypot(stop.width_m / 2 + CAR_WALL_M, stop.depth_m + CAR_WALL_M) + DOORWAY_CLEAR_M + res
    )
    cx, cy = stop.frame.x, stop.frame.y
    h, w = blocked.shape
    c0 = max(int((cx - reach - ox) / res), 0)
    c1 = min(int((cx + reach - ox) / res) + 1, w)
    r0 = max(int((cy - reach - oy) / res), 0)
    r1 = min(int((cy + reach - oy) / res) + 1, h)
    if c0 >= c1 or r0 >= r1:
        return
    cols, rows = np.meshgrid(np.arange(c0, c1), np.arange(r0, r1))
    px = ox + (cols + 0.5) * res
    py = oy + (rows + 0.5) * res
    c, s = math.cos(stop.frame.yaw), math.sin(stop.frame.yaw)
    d = c * (px - cx) + s * (py - cy)  # depth beyond the door line
    lat = -s * (px - cx) + c * (py - cy)
    half_w = stop.width_m / 2
    half_door = stop.door.width_m / 2
    t = CAR_WALL_M
    # The car's front wall is the band [0, t] behind the door line (inside the map's wall, not
    # proud of it in the hallway, where it would stand where the map says there is nothing).
    interior = (d > t) & (d < stop.depth_m) & (np.abs(lat) < half_w)
    shell = (d > 0) & (d < stop.depth_m + t) & (np.abs(lat) < half_w + t)
    doorway = (d > -DOORWAY_CLEAR_M) & (d <= t) & (np.abs(lat) < half_door)
    walls = shell & ~interior & ~doorway
    sub = blocked[r0:r1, c0:c1]
    sub[interior | doorway] = False
    sub[walls] = True
    car_mask[r0:r1, c0:c1] |= interior | walls


def truth_transforms(building: Building) -> dict[str, SE2]:
    """Each floor's true transform to the reference frame (see the module docstring)."""
    truth: dict[str, SE2] = {}
    tf = Path(building.path).parent / TRUTH_FILE
    if tf.exists():
        raw = yaml.safe_load(tf.read_text()) or {}
        for fid, v in (raw.get("floors") or {}).items():
            try:
                truth[str(fid)] = SE2(float(v["x"]), float(v["y"]), float(v["yaw"]))
            except (KeyError, TypeError, ValueError):
                raise ValueError(f"{tf}: floors.{fid} must be {{x, y, yaw}}, got {v!r}") from None
    out = {}
    for fid, f in building.floors.items():
        if f.to_reference is not None:
            out[fid] = f.to_reference
        elif fid in truth:
            out[fid] = truth[fid]
        else:
            out[fid] = building.transform_to_reference(fid)
    return out


def build_floors(building: Building) -> dict[str, FloorSim]:
    """Every floor of the building, cars carved, casters prepared."""
    transforms = truth_transforms(building)
    floors: dict[str, FloorSim] = {}
    for fid in building.floor_ids_by_level():
        f = building.floor(fid)
        fmap = building.load_map(fid)
        blocked = (fmap.grid >= 65) | (fmap.grid < 0)
        car_mask = np.zeros(blocked.shape, bool)
        cars: dict[str, CarStop] = {}
        for e in building.elevators.values():
            door = e.stops.get(fid)
            if door is None:
                continue
            stop = CarStop(
                e.id, door, max(e.car_width_m, door.width_m + 0.1), e.car_depth_m, car_frame(door)
            )
            carve_car(blocked, car_mask, fmap, stop)
            cars[e.id] = stop
        caster = GridCaster.build(blocked, fmap.resolution_m, (fmap.origin[0], fmap.origin[1]))
        floors[fid] = FloorSim(
            fid,
            f.level,
            building.height_of(fid),
            fmap,
            blocked,
            car_mask,
            caster,
            transforms[fid],
            cars,
            dict(f.locations),
        )
    return floors
