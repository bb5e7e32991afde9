"""Simulated pedestrians: route planning, social-force walking, elevator rides, legs with a gait.

- Routes: Dijkstra on an 8-connected 0.25 m grid of the cells at least a body radius from any
  wall (scipy.sparse.csgraph), cars excluded; a walker steers at the route point ~1 m ahead.
- Walking: the social force model, one vectorised step for all floors (``core_social``), on
  the floors' wall clearance and occupancy grids (``BuildingGrids``).
- Rides: walk to the hall in front of a door, press the hall button, wait; board when the door
  is open, the car goes the right way, has room and its leaving passengers are out; press the
  car button; ride (held in the car's frame); exit at the destination and walk on.
- Legs (for the lidar): two 6 cm circles 0.2 m apart swinging +-0.25 m along the heading with a
  phase advancing 2 pi per 1.3 m walked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.sparse import coo_matrix, diags
from scipy.sparse.csgraph import dijkstra

from services.hw_bridge.core_robot import rect_distance
from services.hw_bridge.core_sim_floor import FloorSim

ROUTE_CELL_M = 0.25
STRIDE_M = 1.3
CAR_CAPACITY = 6
ROBOT_SOCIAL_MARGIN_M = 0.05  # people keep this beyond a body's radius from a robot, but
SQUEEZE_CLEAR_M = 0.20  # squeezing by (into or out of a car) a centre comes this close to it
TURNING_RAD_S = 0.05  # and to walls, unless the robot is turning faster than this


class RobotBody(NamedTuple):
    """A robot as the crowd sees it: pose in its floor's frame, the footprint's half sizes and
    its yaw rate (a robot turning in place sweeps the circle through its corners)."""

    x: float
    y: float
    yaw: float
    half_length_m: float = 0.3
    half_width_m: float = 0.3
    w: float = 0.0

    @property
    def turning(self) -> bool:
        return abs(self.w) > TURNING_RAD_S

    def gap(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """Distance from points to the body: its footprint, or the swept circle while turning."""
        if self.turning:
            r = math.hypot(self.half_length_m, self.half_width_m)
            return np.maximum(np.hypot(px - self.x, py - self.y) - r, 0.0)
        return rect_distance(
            px, py, (self.x, self.y, self.yaw), self.half_length_m, self.half_width_m
        )

    def outward(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """(N, 2) unit vectors away from the body at the points (along ``gap``'s gradient)."""
        dx, dy = px - self.x, py - self.y
        if not self.turning:
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            lx, ly = c * dx + s * dy, -s * dx + c * dy
            ex = lx - np.clip(lx, -self.half_length_m, self.half_length_m)
            ey = ly - np.clip(ly, -self.half_width_m, self.half_width_m)
            inside = (ex == 0) & (ey == 0)
            ex, ey = np.where(inside, lx, ex), np.where(inside, ly, ey)
            dx, dy = c * ex - s * ey, s * ex + c * ey
        norm = np.maximum(np.hypot(dx, dy), 1e-9)
        return np.stack([dx / norm, dy / norm], axis=1)


@dataclass
class Person:
    id: int
    floor_id: str
    x: float
    y: float
    speed_mps: float
    height_m: float
    shirt_rgb: tuple[int, int, int]
    pants_rgb: tuple[int, int, int]
    skin_rgb: tuple[int, int, int]
    vx: float = 0.0
    vy: float = 0.0
    yaw: float = 0.0
    gait_phase: float = 0.0
    state: str = "pause"  # pause, walk, to_elevator, wait_car, board, ride, exit
    timer_s: float = 0.0
    route: list[tuple[float, float]] = field(default_factory=list)
    route_i: int = 0
    target: tuple[float, float] | None = None  # straight-line target (board, exit)
    elevator: str = ""
    dest_floor: str = ""
    car_xy: tuple[float, float] = (0.0, 0.0)  # position in the car frame while riding
    yielding: bool = False  # boarding, stepped aside for a robot in the doorway
    after_you: bool = False  # waits for someone else to pass the doorway first
    stall_s: float = 0.0  # how long the distance to its current target has not shrunk
    best_to_go_m: float = math.inf  # the closest it got to its current target so far
    replans: int = 0  # re-plans since it last reached something (escalates what it does next)
    route_rest_m: list[float] = field(
        default_factory=list
    )  # route length left after each route point
    gave_up_stop: tuple[str, int] = (
        "",
        -1,
    )  # (car, its departure count): the stop it could not get in or out at
    left_stop: tuple[str, int] = (
        "",
        -1,
    )  # the stop it got out at (it never boards that car there again)
    exit_any: bool = (
        False  # riding: could not get out at its floor, gets out at the next stop it can
    )
    making_way: bool = False  # exiting: stepped back into the car to let a robot out first
    errand_s: float = 0.0  # time spent on the current elevator errand
    let_out_s: float = 0.0  # waiting: how long the open car has held a robot that may come out
    shut_s: float = 0.0  # waiting: how long the car it gave up has stood shut at its floor


class RoutePlanner:
    """Shortest walkable routes on one floor."""

    def __init__(self, floor: FloorSim, radius_m: float) -> None:
        res = floor.resolution_m
        k = max(1, int(round(ROUTE_CELL_M / res)))
        h, w = floor.blocked.shape
        hc, wc = h // k, w // k
        clear_cells = floor.caster.step_cells.reshape(floor.caster.padded_shape)
        b = (clear_cells.shape[0] - h) // 2
        clear = clear_cells[b : b + h, b : b + w]
        # centre sample of each coarse block: walkable if clearance (EDT - 1.5 cells) >= radius
        rows = np.arange(hc) * k + k // 2
        cols = np.arange(wc) * k + k // 2
        sub = clear[np.ix_(rows, cols)]
        carm = floor.car_mask[np.ix_(rows, cols)]
        self.walk = (sub * res >= radius_m) & ~carm
        self.k, self.res, self.origin = k, res, floor.origin_xy
        self.shape = (hc, wc)
        idx = -np.ones(self.shape, np.int64)
        nodes = np.flatnonzero(self.walk.ravel())
        idx.ravel()[nodes] = np.arange(nodes.size)
        self.idx, self.nodes = idx, nodes
        rc = np.stack(np.divmod(nodes, wc), 1)  # each node's cell centre (routes round robots)
        self.node_xy = np.asarray(self.origin, float) + (rc[:, ::-1] + 0.5) * (res * k)
        src, dst, wt = [], [], []
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):  # each undirected edge once
            c0, c1 = max(0, -dc), wc - max(0, dc)
            a = self.walk[0 : hc - dr, c0:c1] & self.walk[dr:hc, c0 + dc : c1 + dc]
            ra, ca = np.nonzero(a)
            ca = ca + c0
            src.append(idx[ra, ca])
            dst.append(idx[ra + dr, ca + dc])
            wt.append(np.full(ra.size, math.hypot(dr, dc)))
        s, d, ww = np.concatenate(src), np.concatenate(dst), np.concatenate(wt)
        n = nodes.size
        self.graph = coo_matrix(
            (np.concatenate([ww, ww]), (np.concatenate([s, d]), np.concatenate([d, s]))),
            shape=(n, n),
        ).tocsr()

    def cell_of(self, x: float, y: float) -> int:
        c = int((x - self.origin[0]) / (self.res * self.k))
        r = int((y - self.origin[1]) / (self.res * self.k))
        if not (0 <= r < self.shape[0] and 0 <= c < self.shape[1]):
            return -1
        if self.idx[r, c] >= 0:
            return int(self.idx[r, c])
        # nearest walkable within 1 m
        rad = int(math.ceil(1.0 / ROUTE_CELL_M))
        r0, r1 = max(0, r - rad), min(self.shape[0], r + rad + 1)
        c0, c1 = max(0, c - rad), min(self.shape[1], c + rad + 1)
        rr, cc = np.nonzero(self.idx[r0:r1, c0:c1] >= 0)
        if rr.size == 0:
            return -1
        j = int(np.argmin((rr + r0 - r) ** 2 + (cc + c0 - c) ** 2))
        return int(self.idx[rr[j] + r0, cc[j] + c0])

    def xy_of(self, node: int) -> tuple[float, float]:
        flat = self.nodes[node]
        r, c = divmod(int(flat), self.shape[1])
        s = self.res * self.k
        return (self.origin[0] + (c + 0.5) * s, self.origin[1] + (r + 0.5) * s)

    def route(
        self,
        start: tuple[float, float],
        goal: tuple[float, float],
        avoid: list[tuple[float, float, float]] = (),
    ) -> list[tuple[float, float]] | None:
        """Cell centres from start to goal; ``avoid``: discs (x, y, radius) the route keeps out
        of where it can (robots: a walker goes round one instead of squeezing past it), else
        the route through them."""
        a, b = self.cell_of(*start), self.cell_of(*goal)
        if a < 0 or b < 0:
            return None
        graph = self.graph
        if avoid:
            xy = self.node_xy
            keep = np.ones(self.nodes.size)
            for x, y, r in avoid:
                keep[np.hypot(xy[:, 0] - x, xy[:, 1] - y) < r] = 0.0
            keep[[a, b]] = 1.0
            mask = diags(keep)
            graph = mask @ self.graph @ mask
        dist, pred = dijkstra(graph, indices=a, return_predecessors=True)
        if not np.isfinite(dist[b]):
            return self.route(start, goal) if avoid else None
        out = [goal]
        n = b
        while n != a and n >= 0:
            out.append(self.xy_of(n))
            n = int(pred[n])
        return out[::-1]

    def reachable_sample(
        self, start: tuple[float, float], rng: np.random.Generator
    ) -> tuple[float, float] | None:
        a = self.cell_of(*start)
        if a < 0:
            return None
        dist = dijkstra(self.graph, indices=a, limit=200.0)
        ok = np.flatnonzero(np.isfinite(dist) & (dist > 8))
        if ok.size == 0:
            return None
        return self.xy_of(int(rng.choice(ok)))


def legs(p: Person, leg_sep_m: float = 0.2) -> np.ndarray:
    """(2, 2) leg centres of a person: lateral separation plus the gait swing."""
    c, s = math.cos(p.yaw), math.sin(p.yaw)
    speed = math.hypot(p.vx, p.vy)
    amp = 0.25 * min(speed / 1.2, 1.0)
    swing = amp * math.sin(p.gait_phase)
    half = leg_sep_m / 2
    return np.array(
        [
            [p.x - s * half + c * swing, p.y + c * half + s * swing],
            [p.x + s * half - c * swing, p.y - c * half - s * swing],
        ]
    )


class BuildingGrids:
    """Every floor's wall clearance field and occupancy grid concatenated, so one vectorised
    social-force step serves the people of all floors at once (one step per floor cost ten
    times the numpy call overhead of the arithmetic)."""

    def __init__(self, floors: dict[str, FloorSim]) -> None:
        self.index = {fid: i for i, fid in enumerate(floors)}
        fl = list(floors.values())
        self.clear_cells = np.concatenate([f.caster.step_cells for f in fl])
        self.clear_off = np.cumsum([0] + [f.caster.step_cells.size for f in fl])[:-1]
        self.clear_w = np.array([f.caster.padded_shape[1] for f in fl])
        self.clear_h = np.array([f.caster.padded_shape[0] for f in fl])
        self.border = np.array([(f.caster.padded_shape[0] - f.blocked.shape[0]) // 2 for f in fl])
        self.blocked = np.concatenate([f.blocked.ravel() for f in fl])
        self.car = np.concatenate([f.car_mask.ravel() for f in fl])
        self.blocked_off = np.cumsum([0] + [f.blocked.size for f in fl])[:-1]
        self.h = np.array([f.blocked.shape[0] for f in fl])
        self.w = np.array([f.blocked.shape[1] for f in fl])
        self.origin = np.array([f.origin_xy for f in fl], float)
        self.res = np.array([f.resolution_m for f in fl], float)

    def clearance(self, fi: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """Distance [m] to the nearest wall of points ``xy`` (N, 2) on floors ``fi`` (N,)."""
        res, b = self.res[fi], self.border[fi]
        c = np.minimum(
            np.maximum(((xy[:, 0] - self.origin[fi, 0]) / res).astype(np.int64) + b, 0),
            self.clear_w[fi] - 1,
        )
        r = np.minimum(
            np.maximum(((xy[:, 1] - self.origin[fi, 1]) / res).astype(np.int64) + b, 0),
            self.clear_h[fi] - 1,
        )
        s = self.clear_cells[self.clear_off[fi] + r * self.clear_w[fi] + c]
        return np.where(s > 0, (s + 1.5) * res, 0.0)

    def is_blocked(
        self, fi: np.ndarray, xy: np.ndarray, cars: np.ndarray | None = None
    ) -> np.ndarray:
        """Points in walls or outside the grid; where ``cars`` (N,) is True, car cells count as
        walls too."""
        res = self.res[fi]
        c = np.floor((xy[:, 0] - self.origin[fi, 0]) / res).astype(np.int64)
        r = np.floor((xy[:, 1] - self.origin[fi, 1]) / res).astype(np.int64)
        ok = (c >= 0) & (c < self.w[fi]) & (r >= 0) & (r < self.h[fi])
        out = np.ones(len(fi), bool)
        cell = self.blocked_off[fi[ok]] + r[ok] * self.w[fi[ok]] + c[ok]
        out[ok] = (
            self.blocked[cell] | (self.car[cell] & cars[ok])
            if cars is not None
            else self.blocked[cell]
        )
        return out


def floor_clearance(floor: FloorSim, xy: np.ndarray) -> np.ndarray:
    """Approximate distance [m] to the nearest wall (0 in walls, ~0.1 m resolution near them)."""
    xy = np.asarray(xy, float)
    cs = floor.caster
    b = (cs.padded_shape[0] - floor.blocked.shape[0]) // 2
    c = np.clip(
        ((xy[..., 0] - floor.origin_xy[0]) / floor.resolution_m).astype(np.int64) + b,
        0,
        cs.padded_shape[1] - 1,
    )
    r = np.clip(
        ((xy[..., 1] - floor.origin_xy[1]) / floor.resolution_m).astype(np.int64) + b,
        0,
        cs.padded_shape[0] - 1,
    )
    s = cs.step_cells[r * cs.padded_shape[1] + c]
    return np.where(s > 0, (s + 1.5) * floor.resolution_m, 0.0)
