"""Global planner: its path cost equals scipy's shortest path on the same graph, built here
independently cell by cell; A* equals Dijkstra; paths avoid obstacles; failures name the cause."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import lil_matrix
from scipy.sparse.csgraph import shortest_path

from services.nav.core_costmap import INSCRIBED, LETHAL, Costmap2D
from services.nav.core_global_planner import (
    GlobalPlannerParams,
    PlanningError,
    build_graph,
    path_blocked,
    plan,
    pool_max,
)

RES = 0.1


def random_costmap(seed: int, h: int = 30, w: int = 40) -> Costmap2D:
    rng = np.random.default_rng(seed)
    cm = Costmap2D(h, w, RES, (0.0, 0.0))
    cm.data[...] = rng.integers(0, 200, (h, w)).astype(np.uint8)
    blocks = rng.random((h, w)) < 0.15
    cm.data[blocks] = LETHAL
    cm.data[1, 1] = cm.data[h - 2, w - 2] = 0
    return cm


def reference_cost(cm: Costmap2D, cfg: GlobalPlannerParams, start_rc, goal_rc) -> float:
    """The planner's graph, written the slow way: 8-neighbours, no corner cutting."""
    h, w = cm.data.shape
    c = cm.data.astype(float)
    trav = c < INSCRIBED
    idx = lambda r, q: r * w + q  # noqa: E731
    g = lil_matrix((h * w, h * w))
    for r in range(h):
        for q in range(w):
            if not trav[r, q]:
                continue
            for dr, dq in ((0, 1), (1, 0), (1, 1), (1, -1), (0, -1), (-1, 0), (-1, -1), (-1, 1)):
                r2, q2 = r + dr, q + dq
                if not (0 <= r2 < h and 0 <= q2 < w) or not trav[r2, q2]:
                    continue
                if dr and dq and not (trav[r + dr, q] and trav[r, q + dq]):
                    continue
                length = RES * math.hypot(dr, dq)
                g[idx(r, q), idx(r2, q2)] = length * (
                    1 + cfg.cost_factor * (c[r, q] + c[r2, q2]) / (2 * 252)
                )
    d = shortest_path(g.tocsr(), method="D", directed=True, indices=idx(*start_rc))
    return float(d[idx(*goal_rc)])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_dijkstra_cost_equals_scipy_shortest_path(seed):
    cm = random_costmap(seed)
    cfg = GlobalPlannerParams(downsample=1, smooth_iterations=0)
    start, goal = (1, 1), (28, 38)
    expected = reference_cost(cm, cfg, start, goal)
    if not math.isfinite(expected):
        with pytest.raises(PlanningError, match="no path"):
            plan(cm, (0.15, 0.15), (3.85, 2.85, 0.0), cfg)
        return
    p = plan(cm, (0.15, 0.15), (3.85, 2.85, 0.0), cfg)
    assert p.cost == pytest.approx(expected, rel=1e-9)


def test_astar_matches_dijkstra_cost():
    cm = random_costmap(4)
    d = plan(cm, (0.15, 0.15), (3.85, 2.85, 0.0), GlobalPlannerParams(downsample=1))
    a = plan(
        cm, (0.15, 0.15), (3.85, 2.85, 0.0), GlobalPlannerParams(downsample=1, algorithm="astar")
    )
    assert a.cost == pytest.approx(d.cost, rel=1e-9)


def test_path_goes_around_a_wall_and_stays_out_of_inscribed_cost():
    cm = Costmap2D(40, 40, RES, (0.0, 0.0))
    cm.data[20, 0:32] = LETHAL  # a wall with a gap on the right
    cm.data[19, 0:32] = INSCRIBED
    cm.data[21, 0:32] = INSCRIBED
    p = plan(cm, (0.5, 0.5), (0.5, 3.5, math.pi / 2), GlobalPlannerParams(downsample=1))
    assert (cm.cost_at(p.poses[:, :2]) < INSCRIBED).all()
    assert p.poses[:, 0].max() > 3.2  # went through the gap
    assert p.length_m > 6.0  # not through the wall (straight line: 3 m)
    assert p.poses[-1, 2] == pytest.approx(math.pi / 2)
    assert np.allclose(p.poses[0, :2], (0.5, 0.5)) and np.allclose(p.poses[-1, :2], (0.5, 3.5))


def test_goal_in_obstacle_and_unreachable_goal_are_explained():
    cm = Costmap2D(20, 20, RES, (0.0, 0.0))
    cm.data[:, 10] = LETHAL
    with pytest.raises(PlanningError, match="no path"):
        plan(cm, (0.5, 0.5), (1.5, 0.5, 0.0), GlobalPlannerParams(downsample=1))
    cm.data[5:15, 2:8] = LETHAL
    with pytest.raises(PlanningError, match="in an obstacle"):
        plan(
            cm, (0.05, 0.05), (0.5, 1.0, 0.0), GlobalPlannerParams(downsample=1, snap_radius_m=0.1)
        )
    with pytest.raises(PlanningError, match="outside the costmap"):
        plan(cm, (0.5, 0.5), (5.0, 0.5, 0.0), GlobalPlannerParams(downsample=1))


def test_downsampling_is_conservative():
    d = np.zeros((5, 5), np.uint8)
    d[4, 4] = LETHAL
    d[0, 1] = 100
    p = pool_max(d, 2)
    assert p.shape == (3, 3) and p[2, 2] == LETHAL and p[0, 0] == 100
    cm = Costmap2D(5, 5, RES, (0.0, 0.0))
    cm.data[...] = d
    g = build_graph(cm, GlobalPlannerParams(downsample=2))
    assert g.index[2, 2] == -1 and g.resolution_m == pytest.approx(0.2)


def test_a_doorway_the_coarse_grid_closes_is_planned_on_the_costmaps_own_cells():
    cm = Costmap2D(40, 40, 0.05, (0.0, 0.0))
    cm.data[:, 21] = LETHAL
    cm.data[21, 21] = 0  # a gap of one cell: every 2 x 2 block over it holds a wall cell
    cfg = GlobalPlannerParams(downsample=2)
    assert build_graph(cm, cfg).index[10, 10] == -1
    p = plan(cm, (0.3, 1.0), (1.7, 1.0, 0.0), cfg)
    assert p.length_m > 1.4 and np.all(cm.cost_at(p.poses[:, :2]) < INSCRIBED)
    with pytest.raises(PlanningError, match="no path within cost"):  # bounded: no second try
        plan(cm, (0.3, 1.0), (1.7, 1.0, 0.0), cfg, within_cost=5.0)
    cm.data[21, 21] = LETHAL
    with pytest.raises(PlanningError, match="not connected"):
        plan(cm, (0.3, 1.0), (1.7, 1.0, 0.0), cfg)


def test_path_blocked_sees_a_new_obstacle_ahead():
    cm = Costmap2D(40, 40, RES, (0.0, 0.0))
    p = plan(cm, (0.5, 0.5), (3.5, 0.5, 0.0), GlobalPlannerParams(downsample=1))
    assert not path_blocked(cm, p.poses)
    cm.data[4:7, 20:23] = LETHAL
    assert path_blocked(cm, p.poses)
    assert not path_blocked(cm, p.poses, lookahead_m=1.0)  # beyond the look-ahead


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("k", [1, 2])
def test_a_bounded_replan_near_the_start_finds_the_whole_maps_best_path(seed, k):
    cfg = GlobalPlannerParams(downsample=k)
    cm = random_costmap(seed, h=80, w=120)
    cm.data[38:42, 20:100] = 0  # a corridor: the goal a few metres along it
    start, goal = (2.55, 4.05, 0.0), (5.55, 4.05, 0.0)
    full = plan(cm, start[:2], goal, cfg)
    near = plan(cm, start[:2], goal, cfg, within_cost=full.cost + 1e-6)
    assert near.cost == pytest.approx(full.cost)
    assert near.poses[-1, :2] == pytest.approx(full.poses[-1, :2])
    assert np.allclose(near.raw_xy[0], full.raw_xy[0])  # the same planning cells
    with pytest.raises(PlanningError, match="no path within cost"):
        plan(cm, start[:2], goal, cfg, within_cost=0.9 * full.cost)
    far = (11.5, 7.5, 0.0)  # outside the square around the start: the caller plans in full
    with pytest.raises(PlanningError):
        plan(cm, start[:2], far, cfg, within_cost=2.0)
