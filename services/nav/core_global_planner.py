"""Global planner: Dijkstra on the global costmap (the paper's planner, as ROS navfn), A* as an
option, then path smoothing.

The costmap is max-pooled into a planning grid of ``downsample`` x ``downsample`` cells (the
conservative cost of the block), traversable cells (cost below inscribed, unknown only when
``allow_unknown``) become nodes of an 8-connected graph (no corner cutting), and an edge of
length L [m] between cells of costs a and b weighs ``L (1 + cost_factor (a + b) / (2 * 252))``:
free space costs its length, cells near obstacles cost more, so the path keeps to the middle
of corridors as navfn's does. Dijkstra runs in scipy's compiled ``csgraph.dijkstra`` on the
sparse graph; A* (octile heuristic, admissible because weights >= length) runs on the same
graph in Python. The raw cell path is smoothed by the gradient smoother of PythonRobotics
(data term + smoothness term) keeping every point out of inscribed cost.

A replan with a cost bound (``within_cost``) builds the graph only on the square of that
half-size around the start: a path costs at least its length, so every path cheaper than the
bound lies inside, and a path found there under the bound is the whole map's best. The
navigator's periodic replans are bounded by what is left of the route, so they cost in
proportion to that rather than to the floor (building the graph was most of a 90 ms plan on
GDC floor 3).
Pure: no clock, no bus.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from services.nav.core_costmap import INSCRIBED, NO_INFORMATION, Costmap2D


class PlanningError(ValueError):
    """No plan: start or goal not traversable, or no path between them (the message says which)."""


@dataclass(frozen=True)
class GlobalPlannerParams:
    algorithm: str = "dijkstra"  # dijkstra | astar
    downsample: int = 2  # planning cell = downsample x costmap cell
    cost_factor: float = 3.0
    allow_unknown: bool = False
    unknown_cost: int = 200
    snap_radius_m: float = (
        0.5  # start/goal inside inscribed cost snap to the nearest traversable cell this close
    )
    smooth_iterations: int = 60
    smooth_weight_data: float = 0.2
    smooth_weight_smooth: float = 0.3


@dataclass(frozen=True)
class Plan:
    poses: np.ndarray  # (N, 3) [x, y, yaw] world
    cost: float  # graph cost of the raw path [weighted m]
    length_m: float
    raw_xy: np.ndarray  # (M, 2) cell centres of the raw path


@dataclass(frozen=True)
class PlanningGraph:
    """The sparse graph of one planning grid: node i is cell ``cells[i]`` (row, col)."""

    csr: sparse.csr_matrix
    cells: np.ndarray  # (N, 2)
    index: np.ndarray  # (H, W) node id or -1
    costs: np.ndarray  # (H, W) planning-grid costs
    resolution_m: float
    origin_xy: tuple[float, float]


def pool_max(data: np.ndarray, k: int) -> np.ndarray:
    """Max over k x k blocks (the grid is padded with its edge values to a multiple of k)."""
    if k == 1:
        return data
    h, w = data.shape
    H, W = -(-h // k) * k, -(-w // k) * k
    padded = np.pad(data, ((0, H - h), (0, W - w)), mode="edge")
    return padded.reshape(H // k, k, W // k, k).max(axis=(1, 3))


def build_graph(cm: Costmap2D, cfg: GlobalPlannerParams) -> PlanningGraph:
    k = max(int(cfg.downsample), 1)
    costs = pool_max(cm.data, k).astype(np.int32)
    if cfg.allow_unknown:
        costs = np.where(costs == NO_INFORMATION, cfg.unknown_cost, costs)
    trav = costs < INSCRIBED
    index = np.full(costs.shape, -1, np.int64)
    cells = np.argwhere(trav)
    index[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
    res = cm.resolution_m * k
    rows, cols, wts = [], [], []
    h, w = costs.shape
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = trav[0 : h - dr, max(-dc, 0) : w - max(dc, 0)]
        b = trav[dr:h, max(dc, 0) : w + min(dc, 0) if dc < 0 else w]
        both = a & b
        if (
            dr and dc
        ):  # diagonal: both orthogonal neighbours must be traversable (no corner cutting)
            s1 = trav[dr:h, max(-dc, 0) : w - max(dc, 0)]
            s2 = trav[0 : h - dr, max(dc, 0) : w + min(dc, 0) if dc < 0 else w]
            both &= s1 & s2
        r, c = np.nonzero(both)
        c = c + max(-dc, 0)
        ia = index[r, c]
        ib = index[r + dr, c + dc]
        ca = costs[r, c]
        cb = costs[r + dr, c + dc]
        length = res * math.hypot(dr, dc)
        rows.append(ia)
        cols.append(ib)
        wts.append(length * (1.0 + cfg.cost_factor * (ca + cb) / (2.0 * 252.0)))
    n = len(cells)
    csr = sparse.coo_matrix(
        (np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsr()
    return PlanningGraph(csr, cells, index, costs, res, cm.origin_xy)


def cost_window(cm: Costmap2D, center_xy, half_m: float, k: int) -> Costmap2D:
    """The square of half-size ``half_m`` around ``center_xy`` (clipped to the map), a view of
    ``cm``'s costs, its corners on the planning grid's k x k blocks."""
    res = cm.resolution_m
    c = (center_xy[0] - cm.origin_xy[0]) / res
    r = (center_xy[1] - cm.origin_xy[1]) / res
    n = half_m / res
    r0, c0 = max(int(math.floor((r - n) / k)) * k, 0), max(int(math.floor((c - n) / k)) * k, 0)
    r1 = min(int(math.ceil((r + n) / k)) * k, cm.height)
    c1 = min(int(math.ceil((c + n) / k)) * k, cm.width)
    if r0 >= r1 or c0 >= c1:
        raise PlanningError(
            f"start ({center_xy[0]:.2f}, {center_xy[1]:.2f}) is outside the costmap"
        )
    win = Costmap2D(1, 1, res, (cm.origin_xy[0] + c0 * res, cm.origin_xy[1] + r0 * res))
    win.data = cm.data[r0:r1, c0:c1]
    return win


def _node_at(g: PlanningGraph, xy: tuple[float, float], snap_radius_m: float, what: str) -> int:
    c = int(math.floor((xy[0] - g.origin_xy[0]) / g.resolution_m))
    r = int(math.floor((xy[1] - g.origin_xy[1]) / g.resolution_m))
    h, w = g.index.shape
    if not (0 <= r < h and 0 <= c < w):
        raise PlanningError(f"{what} ({xy[0]:.2f}, {xy[1]:.2f}) is outside the costmap")
    if g.index[r, c] >= 0:
        return int(g.index[r, c])
    k = int(math.ceil(snap_radius_m / g.resolution_m))
    r0, r1, c0, c1 = max(r - k, 0), min(r + k + 1, h), max(c - k, 0), min(c + k + 1, w)
    win = g.index[r0:r1, c0:c1]
    rr, cc = np.nonzero(win >= 0)
    if not len(rr):
        raise PlanningError(
            f"{what} ({xy[0]:.2f}, {xy[1]:.2f}) is in an obstacle or too close to one (no free "
            f"cell within {snap_radius_m} m)"
        )
    d2 = (rr + r0 - r) ** 2 + (cc + c0 - c) ** 2
    i = int(np.argmin(d2))
    return int(win[rr[i], cc[i]])


def dijkstra_path(
    g: PlanningGraph, s: int, t: int, limit: float = np.inf
) -> tuple[list[int], float]:
    """Dijkstra from ``s``; nodes farther than ``limit`` are not expanded."""
    dist, pred = csgraph.dijkstra(
        g.csr, directed=False, indices=s, return_predecessors=True, limit=limit
    )
    if not np.isfinite(dist[t]):
        if np.isfinite(limit):
            raise PlanningError(f"no path within cost {limit:.1f}")
        raise PlanningError("no path: the goal is not connected to the start through free space")
    path = [t]
    while path[-1] != s:
        path.append(int(pred[path[-1]]))
    return path[::-1], float(dist[t])


def astar_path(g: PlanningGraph, s: int, t: int) -> tuple[list[int], float]:
    """A* with the octile-distance heuristic on the same (symmetric) graph."""
    sym = g.csr.maximum(g.csr.T).tocsr()
    indptr, indices, data = sym.indptr, sym.indices, sym.data
    cells = g.cells.astype(float)
    tr, tc = cells[t]
    res = g.resolution_m

    def h(i: int) -> float:
        dr, dc = abs(cells[i, 0] - tr), abs(cells[i, 1] - tc)
        return res * (max(dr, dc) + (math.sqrt(2) - 1) * min(dr, dc))

    best = {s: 0.0}
    parent = {s: s}
    heap = [(h(s), 0.0, s)]
    closed = set()
    while heap:
        _, gs, u = heapq.heappop(heap)
        if u in closed:
            continue
        if u == t:
            path = [t]
            while path[-1] != s:
                path.append(parent[path[-1]])
            return path[::-1], gs
        closed.add(u)
        for j in range(indptr[u], indptr[u + 1]):
            v = int(indices[j])
            nv = gs + float(data[j])
            if nv < best.get(v, math.inf):
                best[v] = nv
                parent[v] = u
                heapq.heappush(heap, (nv + h(v), nv, v))
    raise PlanningError("no path: the goal is not connected to the start through free space")


def smooth_path(xy: np.ndarray, cm: Costmap2D, cfg: GlobalPlannerParams) -> np.ndarray:
    """Gradient smoothing with fixed end points; a point that would enter inscribed cost keeps its
    old place."""
    if len(xy) < 3:
        return xy.copy()
    orig = xy.copy()
    y = xy.copy()
    a, b = cfg.smooth_weight_data, cfg.smooth_weight_smooth
    for _ in range(cfg.smooth_iterations):
        new = y.copy()
        new[1:-1] += a * (orig[1:-1] - y[1:-1]) + b * (y[:-2] + y[2:] - 2 * y[1:-1])
        bad = cm.cost_at(new) >= INSCRIBED
        bad &= cm.cost_at(orig) < INSCRIBED
        new[bad] = y[bad]
        y = new
    return y


def with_headings(xy: np.ndarray, goal_yaw: float) -> np.ndarray:
    d = np.diff(xy, axis=0)
    yaw = np.arctan2(d[:, 1], d[:, 0]) if len(d) else np.zeros(0)
    yaw = np.append(yaw, goal_yaw)
    return np.column_stack([xy, yaw])


def plan(
    cm: Costmap2D,
    start_xy: tuple[float, float],
    goal_xyyaw: tuple[float, float, float],
    cfg: GlobalPlannerParams,
    graph: PlanningGraph | None = None,
    within_cost: float | None = None,
) -> Plan:
    """Plan from ``start_xy`` to ``goal_xyyaw`` on ``cm`` (pass ``graph`` to reuse one built for
    it). With ``within_cost``: the best path if it costs at most that (searched near the start
    only), else PlanningError. A goal the coarse grid finds not connected is tried once more on
    the costmap's own cells: max-pooling closes a doorway a few cells wider than the robot
    (bench faults seed 306: a 0.85 m office door, narrowed by lidar marks from a pose 0.1 m
    off)."""
    try:
        return _plan(cm, start_xy, goal_xyyaw, cfg, graph, within_cost)
    except PlanningError as exc:
        if within_cost is not None or cfg.downsample <= 1 or "not connected" not in str(exc):
            raise
    return _plan(cm, start_xy, goal_xyyaw, replace(cfg, downsample=1), None, None)


def _plan(
    cm: Costmap2D,
    start_xy: tuple[float, float],
    goal_xyyaw: tuple[float, float, float],
    cfg: GlobalPlannerParams,
    graph: PlanningGraph | None,
    within_cost: float | None,
) -> Plan:
    if graph is not None:
        g = graph
    elif within_cost is not None:
        k = max(int(cfg.downsample), 1)
        g = build_graph(cost_window(cm, start_xy, within_cost + cfg.snap_radius_m, k), cfg)
    else:
        g = build_graph(cm, cfg)
    s = _node_at(g, start_xy, cfg.snap_radius_m, "start")
    t = _node_at(g, goal_xyyaw[:2], cfg.snap_radius_m, "goal")
    if cfg.algorithm == "astar":
        nodes, cost = astar_path(g, s, t)
    elif cfg.algorithm == "dijkstra":
        nodes, cost = dijkstra_path(g, s, t, np.inf if within_cost is None else within_cost)
    else:
        raise ValueError(f"unknown planner algorithm {cfg.algorithm!r}: use dijkstra or astar")
    if within_cost is not None and cost > within_cost:
        raise PlanningError(f"no path within cost {within_cost:.1f} (the best costs {cost:.1f})")
    rc = g.cells[nodes].astype(float)
    raw = np.column_stack(
        [
            g.origin_xy[0] + (rc[:, 1] + 0.5) * g.resolution_m,
            g.origin_xy[1] + (rc[:, 0] + 0.5) * g.resolution_m,
        ]
    )
    xy = np.vstack(
        [
            np.asarray(start_xy, float)[None, :],
            raw[1:-1] if len(raw) > 2 else np.zeros((0, 2)),
            np.asarray(goal_xyyaw[:2], float)[None, :],
        ]
    )
    xy = smooth_path(xy, cm, cfg)
    length = float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0
    return Plan(with_headings(xy, goal_xyyaw[2]), cost, length, raw)


def path_blocked(
    cm: Costmap2D, poses: np.ndarray, start_index: int = 0, lookahead_m: float = 4.0
) -> bool:
    """True when a path point within ``lookahead_m`` after ``start_index`` lies in inscribed or
    lethal cost."""
    if len(poses) == 0:
        return False
    xy = poses[start_index:, :2]
    if len(xy) > 1:
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
        xy = xy[along <= lookahead_m]
    c = cm.cost_at(xy, outside=0)
    return bool(np.any((c >= INSCRIBED) & (c != NO_INFORMATION)))
