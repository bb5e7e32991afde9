"""A lane graph over a floor map, for ``export-rmf``: Open-RMF fleet adapters plan on lanes, not
on occupancy grids.

Terminals (the floor's locations and lift waiting points) are joined along shortest paths of
the map: Dijkstra on a coarse grid (``COARSE_M`` cells, passable where the clearance to anything
not free is at least ``CLEARANCE_M``) from every terminal at once; the pairs are a minimum
spanning tree of the terminals by path length (every reachable terminal joined) plus each
terminal's nearest neighbour. Each path is cut into straight lanes, greedily as long as the
straight line keeps the clearance on the full-resolution map; corners within ``MERGE_M`` of a
vertex already made reuse it.
"""

from __future__ import annotations

import math

import numpy as np

from shared.rosmap import FloorMap

CLEARANCE_M = 0.3  # lanes keep this far from walls and unknown space (about a robot's half width)
COARSE_M = 0.2  # cell of the search grid
MERGE_M = 0.5  # a corner this close to an existing vertex reuses it


def clearance_m(fmap: FloorMap) -> np.ndarray:
    """Distance [m] of every cell to the nearest cell that is not free (0 there)."""
    from scipy import ndimage

    return ndimage.distance_transform_edt(fmap.grid == 0) * fmap.resolution_m


def line_clear(
    fmap: FloorMap, clear: np.ndarray, a: np.ndarray, b: np.ndarray, clearance: float = CLEARANCE_M
) -> bool:
    n = max(int(math.dist(a, b) / (fmap.resolution_m / 2)), 2)
    rc = fmap.world_to_cell(a + np.linspace(0.0, 1.0, n)[:, None] * (b - a))
    return bool(fmap.in_bounds(rc).all() and (clear[rc[:, 0], rc[:, 1]] >= clearance).all())


def _coarse(fmap: FloorMap, clear: np.ndarray):
    """Coarse passable grid: (ok mask, origin, cell size, 8-connected sparse graph of ok cells)."""
    from scipy import sparse

    k = max(int(round(COARSE_M / fmap.resolution_m)), 1)
    cell = k * fmap.resolution_m
    h, w = fmap.height // k, fmap.width // k
    ok = clear[k // 2 : h * k : k, k // 2 : w * k : k][:h, :w] >= CLEARANCE_M
    idx = np.arange(h * w).reshape(h, w)
    rows, cols, vals = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        sa = (slice(0, h - dr), slice(max(0, -dc), w - max(0, dc)))
        sb = (slice(dr, h), slice(max(0, dc), w - max(0, -dc)))
        both = ok[sa] & ok[sb]
        ia, ib = idx[sa][both], idx[sb][both]
        rows += [ia, ib]
        cols += [ib, ia]
        vals += [np.full(ia.size, cell * math.hypot(dr, dc))] * 2
    g = sparse.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(h * w, h * w)
    )
    return ok, (fmap.origin[0], fmap.origin[1]), cell, g


def _snap(ok: np.ndarray, origin, cell: float, p: np.ndarray) -> int | None:
    """Index of the passable coarse cell nearest to p (within 1 m), None if there is none."""
    r, c = int((p[1] - origin[1]) / cell), int((p[0] - origin[0]) / cell)
    k = int(math.ceil(1.0 / cell))
    best, best_d = None, math.inf
    for rr in range(max(r - k, 0), min(r + k + 1, ok.shape[0])):
        for cc in range(max(c - k, 0), min(c + k + 1, ok.shape[1])):
            if ok[rr, cc]:
                d = math.hypot(
                    origin[0] + (cc + 0.5) * cell - p[0], origin[1] + (rr + 0.5) * cell - p[1]
                )
                if d < best_d:
                    best, best_d = rr * ok.shape[1] + cc, d
    return best


def _pairs(dist: np.ndarray) -> list[tuple[int, int]]:
    """Minimum spanning tree of the finite distances, plus each terminal's nearest neighbour."""
    n = len(dist)
    edges = sorted(
        (dist[i, j], i, j) for i in range(n) for j in range(i + 1, n) if np.isfinite(dist[i, j])
    )
    parent = list(range(n))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    out = set()
    for _, i, j in edges:
        if root(i) != root(j):
            parent[root(i)] = root(j)
            out.add((i, j))
    for i in range(n):
        d = np.where(np.arange(n) == i, np.inf, dist[i])
        j = int(np.argmin(d))
        if np.isfinite(d[j]):
            out.add((min(i, j), max(i, j)))
    return sorted(out)


def lane_graph(fmap: FloorMap, terminals: np.ndarray) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """(vertices, lanes): the terminals first (in order), then the corners the lanes need."""
    from scipy.sparse.csgraph import dijkstra

    clear = clearance_m(fmap)
    ok, origin, cell, g = _coarse(fmap, clear)
    verts = [np.asarray(t, float) for t in terminals]
    nodes = [_snap(ok, origin, cell, t) for t in verts]
    live = [i for i, nd in enumerate(nodes) if nd is not None]
    lanes: set[tuple[int, int]] = set()
    if len(live) < 2:
        return np.array(verts).reshape(-1, 2), []
    dist, pred = dijkstra(g, indices=[nodes[i] for i in live], return_predecessors=True)
    tdist = dist[:, [nodes[i] for i in live]]
    w = ok.shape[1]
    for a, b in _pairs(tdist):
        path = [nodes[live[b]]]
        while path[-1] != nodes[live[a]] and path[-1] >= 0:
            path.append(int(pred[a, path[-1]]))
        pts = [verts[live[b]]] + [
            np.array([origin[0] + (p % w + 0.5) * cell, origin[1] + (p // w + 0.5) * cell])
            for p in path[1:-1]
        ]
        chain = _cut(fmap, clear, pts + [verts[live[a]]], verts, live[b], live[a])
        lanes |= {(min(u, v), max(u, v)) for u, v in zip(chain, chain[1:], strict=False) if u != v}
    return np.array(verts), sorted(lanes)


def _cut(
    fmap: FloorMap,
    clear: np.ndarray,
    pts: list[np.ndarray],
    verts: list[np.ndarray],
    start: int,
    end: int,
) -> list[int]:
    """Vertex indices of straight lanes along the path ``pts`` from terminal ``start`` to ``end``
    (corners appended to ``verts``, or merged into a vertex already there)."""
    chain, cur, i = [start], verts[start], 0
    while i < len(pts) - 1:
        j = len(pts) - 1
        while j > i + 1 and not line_clear(fmap, clear, cur, pts[j]):
            j -= 1
        if j == len(pts) - 1:
            chain.append(end)
            break
        k = next(
            (
                k
                for k, v in enumerate(verts)
                if k != chain[-1]
                and math.dist(v, pts[j]) < MERGE_M
                and line_clear(fmap, clear, cur, v)
                and line_clear(fmap, clear, v, pts[j + 1])
            ),
            None,
        )
        if k is None:
            verts.append(pts[j])
            k = len(verts) - 1
        chain.append(k)
        cur, i = verts[k], j
    return chain


def components(n: int, edges: list[tuple[int, int]]) -> list[set[int]]:
    """Connected groups of ``n`` vertices joined by ``edges``, the largest first."""
    parent = list(range(n))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, c in edges:
        parent[root(a)] = root(c)
    groups: dict[int, set[int]] = {}
    for i in range(n):
        groups.setdefault(root(i), set()).add(i)
    return sorted(groups.values(), key=len, reverse=True)
