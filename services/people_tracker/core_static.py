"""The static map as the people pipeline uses it: where a detection is structure, not a person.

- ``grid_wall_test``: occupied (and optionally unknown) cells of the static map, widened by a
  margin (Linder et al. 2016's filtering stage: a person's centre is never that close to a wall).
- ``carve_cars``: the elevator cars cut out of a floor map. A SLAM map is made with the doors
  closed, so the car behind the door line is a wall there (the generated building's shafts are
  solid); without the cut every person inside an open car would be "in a wall" and the
  task planner's car summary would count nobody. Same geometry as the simulator's
  ``hw_bridge.core_sim_floor.carve_car``: ``car_width_m`` x ``car_depth_m`` beyond the door line
  plus the doorway through the wall, car walls 10 cm thick.
- ``door_zone_test``: near a door line (panel edges, jambs).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

DOORWAY_CLEAR_M = 0.4  # the hallway strip in front of the door line (the door frame's depth)
CAR_WALL_M = 0.10


def carve_cars(
    grid: np.ndarray, resolution_m: float, origin_xy: tuple[float, float], cars: list[tuple]
) -> np.ndarray:
    """A copy of ``grid`` with each car cut in: interior and doorway free, 10 cm car walls occupied.

    ``cars``: (door centre, inward normal, along, door width, car width, car depth) per car [m]."""
    g = np.array(grid, copy=True)
    h, w = g.shape
    ox, oy = origin_xy
    t = CAR_WALL_M
    for (cx, cy), (nx, ny), (ax, ay), door_m, width_m, depth_m in cars:
        reach = math.hypot(width_m / 2 + t, depth_m + t) + DOORWAY_CLEAR_M + resolution_m
        c0, c1 = (
            max(int((cx - reach - ox) / resolution_m), 0),
            min(int((cx + reach - ox) / resolution_m) + 1, w),
        )
        r0, r1 = (
            max(int((cy - reach - oy) / resolution_m), 0),
            min(int((cy + reach - oy) / resolution_m) + 1, h),
        )
        if c0 >= c1 or r0 >= r1:
            continue
        cols, rows = np.meshgrid(np.arange(c0, c1), np.arange(r0, r1))
        px, py = ox + (cols + 0.5) * resolution_m - cx, oy + (rows + 0.5) * resolution_m - cy
        d, lat = nx * px + ny * py, ax * px + ay * py
        interior = (d > 0) & (d < depth_m) & (np.abs(lat) < width_m / 2)
        doorway = (d > -DOORWAY_CLEAR_M) & (d <= 0) & (np.abs(lat) < door_m / 2)
        shell = (d > -t) & (d < depth_m + t) & (np.abs(lat) < width_m / 2 + t)
        sub = g[r0:r1, c0:c1]
        sub[interior | doorway] = 0
        sub[shell & ~interior & ~doorway] = 100
    return g


def car_geometry(building, floor_id: str) -> list[tuple]:
    """``carve_cars``' list for the elevators stopping at ``floor_id`` (car at least door width
    + 0.1 m, as the simulator)."""
    out = []
    for e in building.elevators.values():
        d = e.stops.get(floor_id)
        if d is not None:
            out.append(
                (
                    d.center,
                    d.inward_normal,
                    d.along,
                    d.width_m,
                    max(e.car_width_m, d.width_m + 0.1),
                    e.car_depth_m,
                )
            )
    return out


def grid_wall_test(
    grid: np.ndarray,
    resolution_m: float,
    origin_xy: tuple[float, float],
    threshold: int,
    margin_m: float = 0.0,
    unknown_is_wall: bool = False,
    small_blob_cells: int = 0,
    small_blob_margin_m: float = 0.0,
) -> Callable[[np.ndarray], np.ndarray]:
    """``in_wall(xy) -> bool``: True on occupied cells and within ``margin_m`` of one (a person's
    centre cannot be that close to a wall: what the detector saw there is the wall itself, a
    pillar or a table leg of the static map). With ``unknown_is_wall``, unknown cells (-1) count
    as walls: space the map never saw is not where the robot meets people. Outside the grid
    counts as not a wall. Small occupied blobs (at most ``small_blob_cells`` cells: chair and
    table legs, posts, the leg detector's classic false positives) get the wider
    ``small_blob_margin_m``."""
    from scipy import ndimage

    g = np.asarray(grid)
    occ = g >= threshold
    walls = occ | ((g < 0) if unknown_is_wall else False)
    small = np.zeros_like(occ)
    if small_blob_cells > 0 and small_blob_margin_m > margin_m and occ.any():
        lab, n = ndimage.label(occ, structure=np.ones((3, 3)))
        sizes = np.bincount(lab.ravel(), minlength=n + 1)
        small_ids = np.flatnonzero(sizes <= small_blob_cells)
        small = np.isin(lab, small_ids[small_ids > 0])
    if margin_m > 0 and walls.any():
        walls = ndimage.distance_transform_edt(~walls) * resolution_m < margin_m
    if small.any():
        walls |= ndimage.distance_transform_edt(~small) * resolution_m < small_blob_margin_m
    h, w = walls.shape
    ox, oy = origin_xy

    def in_wall(xy: np.ndarray) -> np.ndarray:
        c = np.floor((xy[:, 0] - ox) / resolution_m).astype(np.int64)
        r = np.floor((xy[:, 1] - oy) / resolution_m).astype(np.int64)
        ok = (c >= 0) & (c < w) & (r >= 0) & (r < h)
        out = np.zeros(len(xy), bool)
        out[ok] = walls[r[ok], c[ok]]
        return out

    return in_wall


def door_zone_test(
    doors: list[tuple[tuple[float, float], tuple[float, float]]], margin_m: float
) -> Callable[[np.ndarray], np.ndarray]:
    """True within ``margin_m`` of any door line segment (left corner to right corner, jambs
    included)."""
    segs = np.array(doors, float).reshape(-1, 2, 2)

    def near(xy: np.ndarray) -> np.ndarray:
        if len(segs) == 0:
            return np.zeros(len(xy), bool)
        a, b = segs[:, 0][None], segs[:, 1][None]
        ab = b - a
        t = np.clip(
            np.sum((xy[:, None] - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-12), 0, 1
        )
        proj = a + t[..., None] * ab
        return np.min(np.hypot(*(xy[:, None] - proj).transpose(2, 0, 1)), axis=1) < margin_m

    return near
