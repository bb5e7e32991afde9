"""Where people stand around an elevator car: the way through the doorway, spots to ride at,
spots to wait at, and whether a robot standing in a car leaves a person a way in and out.

All in a car stop's frame (``CarStop.to_car``: depth beyond the door line, lateral offset).
Way in and out: a 5 cm grid over the car and its doorway, a cell free for a person's centre
when it keeps ``CLEAR_M`` from the car walls, the door jambs and every robot's footprint;
a spot can be reached (and left) when its cell lies in the connected free region that touches
the hall side of the opening (4-connected labelling, ``scipy.ndimage.label``).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from services.hw_bridge.core_people import SQUEEZE_CLEAR_M, RobotBody
from services.hw_bridge.core_robot import rect_distance
from services.hw_bridge.core_sim_floor import CarStop

DOORWAY_MARGIN_M = 0.25  # walkers pass the door line at least this far from a jamb
CLEAR_M = SQUEEZE_CLEAR_M
CELL_M = 0.05
JAMB_M = 0.10  # the car's front wall beside the opening, behind the door line


def via_doorway(
    stop: CarStop, xy: tuple[float, float], target: tuple[float, float]
) -> tuple[float, float]:
    """Where to steer for ``target`` on the other side of the door line: straight there if that
    line passes through the doorway, else first to a point in front of the opening on this side
    (a straight line from beside the door runs into the wall and the walker stalls at the jamb)."""
    d0, lat0 = stop.to_car(*xy)
    d1, lat1 = stop.to_car(*target)
    if (d0 > 0) == (d1 > 0):
        return target
    lat_cross = lat0 + d0 / (d0 - d1) * (lat1 - lat0)
    half = max(stop.door.width_m / 2 - DOORWAY_MARGIN_M, 0.0)
    if abs(lat_cross) <= half:
        return target
    if abs(lat0) > half + 0.05:  # beside the opening: line up with it on this side first
        p = stop.frame.apply(np.array([0.3 if d0 > 0 else -0.4, max(-half, min(half, lat0))]))
    else:  # in line with the opening: straight through it
        p = stop.frame.apply(np.array([-0.4 if d0 > 0 else 0.3, lat0]))
    return float(p[0]), float(p[1])


def in_door_zone(stop: CarStop, x: float, y: float, depth_m: float = 0.5) -> bool:
    """Standing on (or within ``depth_m`` of) the door line in front of the opening: in the way
    of the light curtain, the door panels and anyone passing."""
    d, lat = stop.to_car(x, y)
    return -depth_m < d < 0.3 and abs(lat) < stop.door.width_m / 2 + 0.15


def _rect_distance(
    d: np.ndarray, lat: np.ndarray, body: tuple[float, float, float, float, float]
) -> np.ndarray:
    """Distance from points (car frame) to a rotated rectangle (cd, clat, yaw, half_l, half_w)."""
    cd, cl, yaw, hl, hw = body
    return rect_distance(d, lat, (cd, cl, yaw), hl, hw)


class CarRoom:
    """The free space a robot (or several) leaves a person in one car, and its way out."""

    def __init__(self, stop: CarStop, robots: list[RobotBody]) -> None:
        self.stop = stop
        d = np.arange(-0.3 + CELL_M / 2, stop.depth_m, CELL_M)
        lat = np.arange(-stop.width_m / 2 + CELL_M / 2, stop.width_m / 2, CELL_M)
        self.d0, self.lat0 = float(d[0]), float(lat[0])
        dd, ll = np.meshgrid(d, lat, indexing="ij")
        half_door = stop.door.width_m / 2
        free = (np.abs(ll) <= stop.width_m / 2 - CLEAR_M) & (dd <= stop.depth_m - CLEAR_M)
        # the jambs: the map's wall in front of the line and the car's front wall behind it
        beside = np.maximum(half_door - np.abs(ll), 0.0)  # lateral distance into the opening
        jamb = np.where(dd <= JAMB_M, beside, np.hypot(beside, dd - JAMB_M))
        free &= jamb >= CLEAR_M
        self.bodies = []
        for r in robots:
            cd, cl = stop.to_car(r.x, r.y)
            self.bodies.append((cd, cl, r.yaw - stop.frame.yaw, r.half_length_m, r.half_width_m))
            free &= _rect_distance(dd, ll, self.bodies[-1]) >= CLEAR_M
        labels, _ = ndimage.label(free)
        hall = np.unique(labels[0][labels[0] > 0])  # regions touching the hall side of the opening
        self.free, self.reachable = free, np.isin(labels, hall) & free
        self._to: dict[tuple[int, int], np.ndarray] = {}

    def _cell(self, d: float, lat: float) -> tuple[int, int]:
        i = min(max(int(round((d - self.d0) / CELL_M)), 0), self.free.shape[0] - 1)
        j = min(max(int(round((lat - self.lat0) / CELL_M)), 0), self.free.shape[1] - 1)
        return i, j

    def can_reach(self, d: float, lat: float) -> bool:
        """A person could walk from the hall to (d, lat) in the car and back out."""
        i = int(round((d - self.d0) / CELL_M))
        j = int(round((lat - self.lat0) / CELL_M))
        if not (0 <= i < self.reachable.shape[0] and 0 <= j < self.reachable.shape[1]):
            return False
        return bool(self.reachable[i, j])

    def behind_a_robot(self, d: float, lat: float, radius_m: float) -> bool:
        """(d, lat) lies deeper than a robot and within its width: reached only by squeezing
        past it."""
        for cd, cl, yaw, hl, hw in self.bodies:
            ext_l = hl * abs(math.sin(yaw)) + hw * abs(math.cos(yaw))
            if d > cd and abs(lat - cl) < ext_l + radius_m:
                return True
        return False

    def waypoint(
        self, here: tuple[float, float], there: tuple[float, float]
    ) -> tuple[float, float] | None:
        """Where to steer (car frame) for ``there`` when a robot stands in the straight way: a
        point about 0.4 m along the shortest way through the free space (a wavefront from the
        goal, cached per goal). None when the straight way is clear or there is no way."""
        k = np.linspace(0.0, 1.0, 12)
        sd, sl = here[0] + k * (there[0] - here[0]), here[1] + k * (there[1] - here[1])
        if all((_rect_distance(sd, sl, b) >= CLEAR_M * 0.8).all() for b in self.bodies):
            return None
        goal = self._nearest_free(self._cell(*there))
        start = self._nearest_free(self._cell(*here))
        if goal is None or start is None:
            return None
        dist = self._to.get(goal)
        if dist is None:
            dist = self._to[goal] = _wavefront(self.free, goal)
        i, j = start
        win = dist[max(i - 8, 0) : i + 9, max(j - 8, 0) : j + 9]
        if not np.isfinite(win).any() or not np.isfinite(dist[i, j]):
            return None
        a, b = np.unravel_index(int(np.argmin(win)), win.shape)
        return self.d0 + (a + max(i - 8, 0)) * CELL_M, self.lat0 + (b + max(j - 8, 0)) * CELL_M

    def _nearest_free(self, cell: tuple[int, int]) -> tuple[int, int] | None:
        if self.free[cell]:
            return cell
        ii, jj = np.nonzero(self.free)
        if ii.size == 0:
            return None
        n = int(np.argmin((ii - cell[0]) ** 2 + (jj - cell[1]) ** 2))
        return (
            (int(ii[n]), int(jj[n]))
            if (ii[n] - cell[0]) ** 2 + (jj[n] - cell[1]) ** 2 <= 36
            else None
        )


def _wavefront(free: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """Steps (4-connected) from every free cell to ``goal``; inf where it cannot be reached."""
    dist = np.full(free.shape, np.inf)
    dist[goal] = 0.0
    front = np.zeros(free.shape, bool)
    front[goal] = True
    k = 0
    while front.any():
        k += 1
        front = ndimage.binary_dilation(front) & free & np.isinf(dist)
        dist[front] = k
    return dist


def rider_spots(stop: CarStop, min_depth_m: float) -> list[tuple[float, float]]:
    """Places along the walls of a car people ride at: back corners, back, the sides' middle."""
    half, back = stop.width_m / 2 - 0.3, stop.depth_m - 0.25
    mid = max(min_depth_m + 0.15, stop.depth_m / 2)
    return [(back, half), (back, -half), (back, 0.0), (mid, half), (mid, -half)]


def waiting_spot(
    stop: CarStop,
    xy: tuple[float, float],
    others: list[tuple[float, float]],
    clear_at,
    rng: np.random.Generator,
    radius_m: float,
) -> tuple[float, float]:
    """A free place in the hall to wait at: 1.0-1.8 m out from the door line and beside the way
    out of the car (people let riders out), on the side the person is on, as far from the others
    waiting as it can find; ``clear_at(points) -> clearance`` gives the room to the walls."""
    _, lat0 = stop.to_car(*xy)
    side0 = 1.0 if lat0 >= 0 else -1.0
    lane = stop.door.width_m / 2 + 0.3
    cands = []
    for k in range(10):
        side = side0 if k % 3 != 2 else -side0
        cands.append(
            stop.hall_point(
                float(rng.uniform(1.0, 1.8)), side * float(rng.uniform(lane, lane + 0.6))
            )
        )
    cands.append(
        stop.hall_point(1.6, 0.0)
    )  # in front of the door, when the hall is too narrow beside it
    pts = np.array(cands)
    clear = clear_at(pts)
    best, best_score = cands[-1], -math.inf
    for pt, c in zip(cands, clear, strict=True):
        if c < radius_m + 0.05:
            continue
        room = min([math.dist(pt, o) for o in others] + [1.5])
        score = room - 0.3 * math.dist(pt, xy) - (0.8 if pt is cands[-1] else 0.0)
        if score > best_score:
            best, best_score = pt, score
    return best
