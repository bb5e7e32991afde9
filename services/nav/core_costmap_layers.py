"""Static and obstacle layers of the layered costmap (Nav2 ``StaticLayer``, ``ObstacleLayer``).

- ``StaticLayer``: costs from the floor's map, with each elevator stop's door line and car
  passable only while that door is open (the robot must not plan through a closed door, and
  the car is a room that exists only while its door is open). Door and car geometry come from
  the building file (``Door.car_polygon``).
- ``ObstacleLayer``: lidar marking and clearing (polar: a cell seen nearer than its beam's
  return is free), kept in the layer's own grid and merged with ``max`` as Nav2's
  ``updateWithMax``.
Pure: no clock, no bus.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from services.nav.core_costmap import FREE, LETHAL, NO_INFORMATION, Bounds, Costmap2D, shift_grid


def polygon_mask(
    poly_xy: np.ndarray, cm: Costmap2D | tuple[int, int, float, tuple[float, float]]
) -> tuple[Bounds, np.ndarray]:
    """Cells of a grid whose centres lie inside a convex polygon (any winding): (bounds, mask of the
    bounds)."""
    if isinstance(cm, Costmap2D):
        h, w, res, (ox, oy) = cm.height, cm.width, cm.resolution_m, cm.origin_xy
    else:
        h, w, res, (ox, oy) = cm
    poly = np.asarray(poly_xy, float)
    c0 = int(np.floor((poly[:, 0].min() - ox) / res))
    c1 = int(np.floor((poly[:, 0].max() - ox) / res)) + 1
    r0 = int(np.floor((poly[:, 1].min() - oy) / res))
    r1 = int(np.floor((poly[:, 1].max() - oy) / res)) + 1
    b = Bounds(r0, c0, r1, c1).clip(h, w)
    if b.is_empty():
        return b, np.zeros((0, 0), bool)
    xs = ox + (np.arange(b.c0, b.c1) + 0.5) * res
    ys = oy + (np.arange(b.r0, b.r1) + 0.5) * res
    X, Y = np.meshgrid(xs, ys)
    signs = []
    for i in range(len(poly)):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % len(poly)]
        signs.append((x1 - x0) * (Y - y0) - (y1 - y0) * (X - x0))
    s = np.stack(signs)
    mask = np.all(s >= 0, axis=0) | np.all(s <= 0, axis=0)
    return b, mask


@dataclass(frozen=True)
class DoorZone:
    """Geometry of one elevator stop on this floor: the door strip and the car interior."""

    elevator_id: str
    door_polygon: np.ndarray  # (4, 2): the door line thickened across the wall
    car_polygon: np.ndarray  # (4, 2): the car interior beyond the wall


def door_zone(
    elevator_id: str,
    door,
    car_width_m: float,
    car_depth_m: float,
    wall_before_m: float = 0.15,
    wall_after_m: float = 0.45,
    car_wall_m: float = 0.1,
) -> DoorZone:
    """Door strip (door width, from ``wall_before_m`` in front of the line to ``wall_after_m``
    beyond it: whatever the map drew across the doorway) and car interior (car width, from the
    car's front wall, ``car_wall_m`` thick, to the car depth). The interior reaches the front
    wall beside the doorway: a car that began at ``wall_after_m`` left a phantom wall there, and a
    robot standing a little off the door's axis could not turn its corners out (the first
    ``make demo`` of c275dac stood in car A at floor 9 until the door closed, twice)."""
    lx, ly = door.left
    rx, ry = door.right
    nx, ny = door.inward_normal
    strip = np.array(
        [
            [lx - nx * wall_before_m, ly - ny * wall_before_m],
            [rx - nx * wall_before_m, ry - ny * wall_before_m],
            [rx + nx * wall_after_m, ry + ny * wall_after_m],
            [lx + nx * wall_after_m, ly + ny * wall_after_m],
        ]
    )
    car = np.asarray(door.car_polygon(car_width_m, car_depth_m), float).copy()
    car[0:2] += np.array([nx, ny]) * min(car_wall_m, car_depth_m * 0.5)
    return DoorZone(elevator_id, strip, car)


class StaticLayer:
    """Costs of the floor map; door zones lethal while closed, free while open."""

    def __init__(
        self,
        name: str = "static",
        lethal_threshold: int = 65,
        unknown_cost: int = NO_INFORMATION,
        car_free_when_open: bool = True,
    ) -> None:
        self.name = name
        self.lethal_threshold = lethal_threshold
        self.unknown_cost = unknown_cost
        self.car_free_when_open = car_free_when_open
        self.base: np.ndarray | None = None  # uint8 costs of the map alone
        self.grid: np.ndarray | None = None
        self.costs: np.ndarray | None = None  # base with the doors applied
        self.resolution_m = 0.0
        self.origin_xy = (0.0, 0.0)
        self.zones: dict[str, DoorZone] = {}
        self.door_open: dict[str, bool] = {}
        self.robot_car = (
            ""  # the car the robot stands in: free whatever its door does (it turns in there)
        )
        self._dirty_world: list[tuple[float, float, float, float]] = []
        self._full = False

    # -- inputs ----------------------------------------------------------------------------------
    def set_map(
        self, grid: np.ndarray, resolution_m: float, origin_xy: tuple[float, float]
    ) -> None:
        """A new map (int8, -1 unknown, 0..100, row 0 at the bottom)."""
        g = np.asarray(grid)
        base = np.zeros(g.shape, np.uint8)
        base[g >= self.lethal_threshold] = LETHAL
        base[g < 0] = self.unknown_cost
        self.base = base
        self.grid = g  # the map as given (goal checks tell unknown from occupied)
        self.resolution_m = float(resolution_m)
        self.origin_xy = (float(origin_xy[0]), float(origin_xy[1]))
        self._apply_doors()
        self._full = True

    def set_doors(self, zones: list[DoorZone]) -> None:
        self.zones = {z.elevator_id: z for z in zones}
        self.door_open = {z.elevator_id: False for z in zones}
        self._apply_doors()
        self._full = True

    def set_door_open(self, elevator_id: str, is_open: bool) -> bool:
        """Open or close one door; True when that changed the costs."""
        if elevator_id not in self.zones or self.door_open.get(elevator_id) == is_open:
            return False
        self.door_open[elevator_id] = is_open
        self._apply_doors()
        z = self.zones[elevator_id]
        pts = np.vstack([z.door_polygon, z.car_polygon])
        self._dirty_world.append(
            (pts[:, 0].min(), pts[:, 1].min(), pts[:, 0].max(), pts[:, 1].max())
        )
        return True

    def set_robot_car(self, elevator_id: str) -> bool:
        """The robot is in this car ("" none): a closed door no longer makes the car lethal
        (the robot would be wedged in a lethal cell and stop turning); True when costs changed."""
        if elevator_id == self.robot_car:
            return False
        for eid in (self.robot_car, elevator_id):
            if eid in self.zones:
                z = self.zones[eid]
                self._dirty_world.append(
                    (
                        z.car_polygon[:, 0].min(),
                        z.car_polygon[:, 1].min(),
                        z.car_polygon[:, 0].max(),
                        z.car_polygon[:, 1].max(),
                    )
                )
        self.robot_car = elevator_id
        self._apply_doors()
        return True

    def _apply_doors(self) -> None:
        if self.base is None:
            return
        costs = self.base.copy()
        shape = (costs.shape[0], costs.shape[1], self.resolution_m, self.origin_xy)
        for eid, z in self.zones.items():
            bd, md = polygon_mask(z.door_polygon, shape)
            bc, mc = polygon_mask(z.car_polygon, shape)
            if self.door_open.get(eid, False):
                if not bc.is_empty() and self.car_free_when_open:
                    costs[bc.slices()][mc] = FREE
                if not bd.is_empty():
                    costs[bd.slices()][md] = FREE
            else:
                if (
                    not bc.is_empty()
                ):  # the car the robot is in stays free (a shaft mapped unknown is lethal)
                    costs[bc.slices()][mc] = (
                        FREE if eid == self.robot_car and self.car_free_when_open else LETHAL
                    )
                if not bd.is_empty():
                    costs[bd.slices()][md] = LETHAL
        self.costs = costs

    # -- layer interface -------------------------------------------------------------------------
    def match_size(self, master: Costmap2D) -> None:
        self._full = True

    def on_shift(self, master: Costmap2D, dr: int, dc: int) -> None:
        pass  # the master is rebuilt in full after a shift

    def update_bounds(self, robot_xyyaw, master: Costmap2D, bounds: Bounds) -> Bounds:
        if self.costs is None:
            return bounds
        if self._full:
            self._full = False
            self._dirty_world.clear()
            return master.full_bounds()
        for xmin, ymin, xmax, ymax in self._dirty_world:
            bounds = bounds.union(master.world_bounds(xmin, ymin, xmax, ymax))
        self._dirty_world.clear()
        return bounds

    def update_costs(self, master: Costmap2D, bounds: Bounds) -> None:
        if self.costs is None or bounds.is_empty():
            return
        if abs(master.resolution_m - self.resolution_m) > 1e-9:
            raise ValueError(
                f"static layer: map resolution {self.resolution_m} m differs from the costmap's "
                f"{master.resolution_m} m"
            )
        off_c = int(round((master.origin_xy[0] - self.origin_xy[0]) / self.resolution_m))
        off_r = int(round((master.origin_xy[1] - self.origin_xy[1]) / self.resolution_m))
        win = master.data[bounds.slices()]
        win[...] = self.unknown_cost
        h, w = self.costs.shape
        r0, r1 = max(bounds.r0 + off_r, 0), min(bounds.r1 + off_r, h)
        c0, c1 = max(bounds.c0 + off_c, 0), min(bounds.c1 + off_c, w)
        if r1 > r0 and c1 > c0:
            master.data[r0 - off_r : r1 - off_r, c0 - off_c : c1 - off_c] = self.costs[r0:r1, c0:c1]

    def reset(self) -> None:
        self._full = True


def speckles(ranges: np.ndarray, angles: np.ndarray, gap_m: float) -> np.ndarray:
    """Returns with no neighbouring beam's endpoint within max(gap_m, 3 r dtheta): isolated points
    (ROS laser_filters' speckle filter), e.g. dust or a spurious short reading."""
    r = np.where(np.isfinite(ranges), ranges, np.nan)
    x, y = r * np.cos(angles), r * np.sin(angles)
    dtheta = np.abs(np.diff(angles)).mean() if len(angles) > 1 else 0.0
    gap = np.maximum(gap_m, 3.0 * np.nan_to_num(r) * dtheta)
    d = np.hypot(np.diff(x), np.diff(y))
    d = np.nan_to_num(d, nan=np.inf)
    near_prev = np.concatenate([[False], d <= gap[1:]])
    near_next = np.concatenate([d <= gap[:-1], [False]])
    return np.isfinite(r) & ~near_prev & ~near_next


@dataclass(frozen=True)
class _PendingScan:
    sensor: np.ndarray  # (x, y, yaw) in the costmap's frame
    angles: np.ndarray  # beam angles in the sensor's frame, increasing
    reach: np.ndarray  # how far each beam saw free space [m]
    hits: np.ndarray  # (K, 2) returns to mark

    def seen_free(self, master: Costmap2D) -> np.ndarray:
        """(N, 2) (row, col) of the cells in the field of view whose centre lies at least one
        cell nearer the sensor than its beam's reach (a ray stops short of its return's cell)."""
        a, reach = self.angles, self.reach
        if not len(a):
            return np.zeros((0, 2), np.int64)
        res = master.resolution_m
        x, y, yaw = self.sensor
        span = float(reach.max())
        lo = master.world_to_cell(np.array([x - span, y - span]))
        hi = master.world_to_cell(np.array([x + span, y + span]))
        r0, c0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
        r1, c1 = min(int(hi[0]) + 1, master.height), min(int(hi[1]) + 1, master.width)
        if r0 >= r1 or c0 >= c1:
            return np.zeros((0, 2), np.int64)
        rows, cols = np.mgrid[r0:r1, c0:c1]
        dx = master.origin_xy[0] + (cols + 0.5) * res - x
        dy = master.origin_xy[1] + (rows + 0.5) * res - y
        bearing = (np.arctan2(dy, dx) - yaw + np.pi) % (2 * np.pi) - np.pi
        if len(a) > 1:
            half = (a[-1] - a[0]) / (len(a) - 1) / 2
            k = np.clip(np.searchsorted(a, bearing), 1, len(a) - 1)
            k -= (bearing - a[k - 1]) < (a[k] - bearing)  # the nearer beam of the two
        else:
            half, k = res / span, np.zeros(bearing.shape, np.int64)  # one cell wide at its reach
        in_view = (bearing >= a[0] - half) & (bearing <= a[-1] + half)
        free = in_view & (np.hypot(dx, dy) < reach[k] - res)
        return np.column_stack([rows[free], cols[free]])


class ObstacleLayer:
    """Lidar marking and clearing into the layer's own grid. Clearing is polar: a cell whose
    centre is at least a cell nearer the sensor than its bearing's beam reached is seen free.
    That is Nav2's ray casting done per cell instead of per ray step, so its cost is the cells
    within the raytrace range, not beams x steps (1081 beams x 140 steps: 15 ms a scan)."""

    def __init__(
        self,
        name: str = "obstacle",
        obstacle_max_range_m: float = 5.0,
        raytrace_max_range_m: float = 6.0,
        speckle_gap_m: float = 0.15,
        wall_tolerance_m: float = 0.0,
    ) -> None:
        self.name = name
        # A return within this distance of a lethal cell already in the master (a mapped wall) is
        # that wall seen through a few cm of localization error: it is not marked again, so walls
        # do not thicken and narrow doors do not close in the planner's grid (0: mark everything).
        self.wall_tolerance_m = wall_tolerance_m
        self.speckle_gap_m = (
            speckle_gap_m  # a return with no neighbour within this gap is a speckle (0: keep all)
        )
        self.obstacle_max_range_m = obstacle_max_range_m
        self.raytrace_max_range_m = raytrace_max_range_m
        self.grid: np.ndarray | None = None
        self._pending: list[_PendingScan] = []
        self._full = False

    def add_scan(
        self, sensor_xyyaw: tuple[float, float, float], ranges: np.ndarray, angles: np.ndarray
    ) -> None:
        """Queue one scan: sensor pose in the costmap's frame, ranges [m] (inf/NaN = no return),
        beam angles [rad] in the sensor's frame."""
        r = np.asarray(ranges, float)
        rel = np.asarray(angles, float)
        a = rel + sensor_xyyaw[2]
        hit = np.isfinite(r) & (r > 0) & (r <= self.obstacle_max_range_m)
        if self.speckle_gap_m > 0 and len(r) > 2:
            hit &= ~speckles(r, a, self.speckle_gap_m)
        reach = np.where(
            np.isfinite(r) & (r > 0),
            np.minimum(r, self.raytrace_max_range_m),
            self.raytrace_max_range_m,
        )
        hits = np.stack(
            [sensor_xyyaw[0] + r[hit] * np.cos(a[hit]), sensor_xyyaw[1] + r[hit] * np.sin(a[hit])],
            axis=-1,
        )
        order = np.argsort(rel, kind="stable")
        self._pending.append(
            _PendingScan(np.array(sensor_xyyaw, float), rel[order], reach[order], hits)
        )

    def match_size(self, master: Costmap2D) -> None:
        self.grid = np.full(master.data.shape, NO_INFORMATION, np.uint8)
        self._full = True

    def on_shift(self, master: Costmap2D, dr: int, dc: int) -> None:
        if self.grid is not None:
            self.grid = shift_grid(self.grid, dr, dc, NO_INFORMATION)

    def update_bounds(self, robot_xyyaw, master: Costmap2D, bounds: Bounds) -> Bounds:
        if self.grid is None or self.grid.shape != master.data.shape:
            self.match_size(master)
        if self._full:
            self._full = False
            bounds = master.full_bounds()
        for scan in self._pending:
            free = scan.seen_free(master)
            self.grid[free[:, 0], free[:, 1]] = FREE
            hrc = master.world_to_cell(scan.hits)
            hrc = hrc[master.in_bounds(hrc)]
            self.grid[hrc[:, 0], hrc[:, 1]] = LETHAL
            allrc = np.vstack([free, hrc, master.world_to_cell(scan.sensor[None, :2])])
            allrc = allrc[master.in_bounds(allrc)]
            if len(allrc):
                bounds = bounds.union(
                    Bounds(
                        int(allrc[:, 0].min()),
                        int(allrc[:, 1].min()),
                        int(allrc[:, 0].max()) + 1,
                        int(allrc[:, 1].max()) + 1,
                    )
                )
        self._pending.clear()
        return bounds

    def update_costs(self, master: Costmap2D, bounds: Bounds) -> None:
        if self.grid is None or bounds.is_empty():
            return
        sl = bounds.slices()
        layer = self.grid[sl]
        old = master.data[sl]
        take = (layer != NO_INFORMATION) & ((old == NO_INFORMATION) | (old < layer))
        k = int(round(self.wall_tolerance_m / master.resolution_m))
        if k > 0 and take.any():
            walls = ndimage.binary_dilation(
                old == LETHAL, structure=np.ones((3, 3), bool), iterations=k
            )
            take &= ~(walls & (layer == LETHAL))
        old[take] = layer[take]

    def reset(self) -> None:
        if self.grid is not None:
            self.grid[...] = NO_INFORMATION
        self._pending.clear()
        self._full = True
