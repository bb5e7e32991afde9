"""Builds the global and local layered costmaps of one floor from the config's layer lists,
and the small queries the controller asks of them (distance field, clearance, elevator zones).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.nav.config import CostmapParams, LayerSpec, NavConfig
from services.nav.core_costmap import LETHAL, Costmap2D, LayeredCostmap
from services.nav.core_costmap_inflation import InflationLayer, PeopleLayer
from services.nav.core_costmap_layers import DoorZone, ObstacleLayer, StaticLayer, door_zone
from services.nav.core_recovery import Clearance
from shared.building import Building
from shared.distance_field import DistanceField


class CostmapConfigError(ValueError):
    """A layer's parameters do not fit its type."""


def door_zones(building: Building | None, floor_id: str) -> list[DoorZone]:
    if building is None:
        return []
    return [
        door_zone(e.id, e.stops[floor_id], e.car_width_m, e.car_depth_m)
        for e in building.elevators.values()
        if floor_id in e.stops
    ]


def map_with_cars(
    grid: np.ndarray,
    resolution_m: float,
    origin_xy: tuple[float, float],
    building: Building | None,
    floor_id: str,
    wall_m: float = 0.1,
) -> np.ndarray:
    """The floor map with each car stopping here drawn in, for AMCL's likelihood field: interior
    free, walls (``wall_m``) occupied; the door line keeps the map's value. A SLAM map made with
    the doors closed has no car (unknown or solid behind the door), so in the car every beam
    would miss the map and the pose would drift; the building file knows the car's box."""
    if building is None:
        return grid
    out = np.array(grid, copy=True)
    h, w = out.shape
    cols, rows = np.meshgrid(np.arange(w), np.arange(h))
    for e in building.elevators.values():
        door = e.stops.get(floor_id)
        if door is None:
            continue
        (cx, cy), (ax, ay), (nx, ny) = door.center, door.along, door.inward_normal
        reach = math.hypot(e.car_width_m / 2 + wall_m, e.car_depth_m + wall_m) + resolution_m
        c0, c1 = (
            max(int((cx - reach - origin_xy[0]) / resolution_m), 0),
            min(int((cx + reach - origin_xy[0]) / resolution_m) + 1, w),
        )
        r0, r1 = (
            max(int((cy - reach - origin_xy[1]) / resolution_m), 0),
            min(int((cy + reach - origin_xy[1]) / resolution_m) + 1, h),
        )
        if c0 >= c1 or r0 >= r1:
            continue
        px = origin_xy[0] + (cols[r0:r1, c0:c1] + 0.5) * resolution_m - cx
        py = origin_xy[1] + (rows[r0:r1, c0:c1] + 0.5) * resolution_m - cy
        d, lat = px * nx + py * ny, np.abs(px * ax + py * ay)
        half = max(e.car_width_m, door.width_m + 0.1) / 2
        interior = (d > wall_m) & (d < e.car_depth_m) & (lat < half)
        shell = (d > 0) & (d < e.car_depth_m + wall_m) & (lat < half + wall_m)
        doorway = (d <= wall_m) & (lat < door.width_m / 2)
        sub = out[r0:r1, c0:c1]
        sub[shell & ~interior & ~doorway] = 100
        sub[interior] = 0
    return out


def make_layer(spec: LayerSpec, cfg: NavConfig):
    kw = dict(spec.params)
    try:
        if spec.type == "static":
            return StaticLayer(spec.name, **kw)
        if spec.type == "obstacle":
            return ObstacleLayer(spec.name, **kw)
        if spec.type == "inflation":
            kw.setdefault("inscribed_radius_m", cfg.robot_radius_m)
            kw.setdefault(
                "circumscribed_radius_m", max(cfg.robot_radius_m, kw["inscribed_radius_m"])
            )
            return InflationLayer(spec.name, **kw)
        if spec.type == "people":
            return PeopleLayer(spec.name, **kw)
    except TypeError as exc:
        raise CostmapConfigError(f"layer {spec.name!r} ({spec.type}): {exc}") from None
    raise CostmapConfigError(f"layer {spec.name!r}: unknown type {spec.type!r}")


@dataclass
class FloorCostmaps:
    floor_id: str
    global_cm: LayeredCostmap
    local_cm: LayeredCostmap
    zones: list[DoorZone]

    def layers_of(self, kind: type) -> list:
        return [
            x for cm in (self.global_cm, self.local_cm) for x in cm.layers if isinstance(x, kind)
        ]

    def set_door_open(self, elevator_id: str, is_open: bool) -> bool:
        changed = False
        for layer in self.layers_of(StaticLayer):
            changed |= layer.set_door_open(elevator_id, is_open)
        return changed

    def set_robot_car(self, elevator_id: str) -> bool:
        changed = False
        for layer in self.layers_of(StaticLayer):
            changed |= layer.set_robot_car(elevator_id)
        return changed

    def add_scan(self, sensor_xyyaw, ranges: np.ndarray, angles: np.ndarray) -> None:
        for layer in self.layers_of(ObstacleLayer):
            layer.add_scan(sensor_xyyaw, ranges, angles)

    def set_people(self, people: np.ndarray) -> None:
        for layer in self.layers_of(PeopleLayer):
            layer.set_people(people)

    def clear(self) -> None:
        """The clear-costmaps recovery: forget obstacle memory in both maps."""
        for layer in self.layers_of(ObstacleLayer):
            layer.reset()
        self.global_cm.mark_dirty()
        self.local_cm.mark_dirty()

    def door_open(self, elevator_id: str) -> bool:
        st = self.layers_of(StaticLayer)
        return bool(st and st[0].door_open.get(elevator_id, False))

    def zone_of(self, xy, margin_m: float = 0.0) -> DoorZone | None:
        """The elevator whose car (grown by ``margin_m``) contains ``xy``."""
        for z in self.zones:
            if point_in_convex(grow(z.car_polygon, margin_m), xy):
                return z
        return None


def _costmap(
    spec: CostmapParams,
    cfg: NavConfig,
    grid: np.ndarray,
    res: float,
    origin_xy,
    zones,
    rolling: bool,
) -> LayeredCostmap:
    if rolling:
        h = int(round(spec.height_m / res))
        w = int(round(spec.width_m / res))
        master = Costmap2D(h, w, res, (origin_xy[0], origin_xy[1]))
    else:
        master = Costmap2D(grid.shape[0], grid.shape[1], res, origin_xy)
    layers = [make_layer(s, cfg) for s in spec.layers]
    for layer in layers:
        if isinstance(layer, StaticLayer):
            layer.set_map(grid, res, origin_xy)
            layer.set_doors(zones)
    return LayeredCostmap(master, layers, rolling=rolling)


def build_floor_costmaps(
    cfg: NavConfig,
    floor_id: str,
    grid: np.ndarray,
    resolution_m: float,
    origin_xy,
    building: Building | None,
) -> FloorCostmaps:
    zones = door_zones(building, floor_id)
    g = _costmap(cfg.global_costmap, cfg, grid, resolution_m, origin_xy, zones, rolling=False)
    loc = _costmap(cfg.local_costmap, cfg, grid, resolution_m, origin_xy, zones, rolling=True)
    return FloorCostmaps(floor_id, g, loc, zones)


def distance_field(cm: Costmap2D) -> DistanceField:
    return DistanceField.from_mask(cm.data == LETHAL, cm.resolution_m, cm.origin_xy)


def clearance(field: DistanceField, pose, radius_m: float, probe_m: float = 0.6) -> Clearance:
    """Free travel ahead and behind (a few probes along the heading) before the disc hits an
    obstacle."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    steps = np.arange(0.0, probe_m + 1e-9, 0.05)

    def free(sign: float) -> float:
        pts = np.column_stack([pose[0] + sign * c * steps, pose[1] + sign * s * steps])
        bad = field.at(pts) < radius_m
        return float(steps[np.argmax(bad)]) if bad.any() else math.inf

    return Clearance(front_m=free(1.0), back_m=free(-1.0))


def grow(poly: np.ndarray, margin_m: float) -> np.ndarray:
    if margin_m <= 0:
        return poly
    c = poly.mean(axis=0)
    d = poly - c
    n = np.linalg.norm(d, axis=1, keepdims=True)
    return c + d * (n + margin_m * math.sqrt(2)) / np.maximum(n, 1e-9)


def point_in_convex(poly: np.ndarray, xy) -> bool:
    """True when ``xy`` lies inside the convex polygon (either winding)."""
    p = np.asarray(poly, float)
    e = np.roll(p, -1, axis=0) - p
    r = np.asarray(xy, float)[None, :2] - p
    cross = e[:, 0] * r[:, 1] - e[:, 1] * r[:, 0]
    return bool(np.all(cross >= 0) or np.all(cross <= 0))


def riders_in_cars(zones, points: np.ndarray) -> np.ndarray:
    """The (N, 2) ``points`` standing in a car of ``zones``, off its door strip."""
    keep = [
        any(
            point_in_convex(z.car_polygon, p) and not point_in_convex(grow(z.door_polygon, 0.1), p)
            for z in zones
        )
        for p in points
    ]
    return points[keep].reshape(-1, 2)
