"""Occupancy maps of RMF levels: walls, floor polygons and lift shafts rasterised into a ROS
map_server grid (-1 unknown, 0 free, 100 occupied; row 0 at the bottom).

Order of painting: every cell unknown; cells whose centre lies in a floor polygon free; holes
unknown again; walls occupied (``WALL_M`` thick, at least 1.5 cells so that a diagonal wall
stays closed to a ray walking the grid); lift shafts last, as a SLAM map made with the lift
doors closed records them: the shaft interior unknown, its outline (landing door included) a
wall on the shaft side of the door line. The simulator carves the car into that, as it does for
every building.

A level without floor polygons gets its inside from its walls (and doors, closed for the fill):
what the border of the map cannot reach without crossing one is floor. A level without walls
uses its drawing, thresholded as map_server reads an image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from shared.geometry import SE2
from shared.rosmap import FloorMap, occupancy_from_image

WALL_M = 0.1  # wall thickness (building_map_tools draws walls 0.1 m thick)
MARGIN_M = 1.0  # unknown border around the level's geometry


@dataclass(frozen=True)
class Shaft:
    """A lift shaft: a rectangle ``2 half_w_m`` x ``2 half_d_m`` centred on ``pose``."""

    pose: SE2
    half_w_m: float
    half_d_m: float

    def corners(self) -> np.ndarray:
        hw, hd = self.half_w_m, self.half_d_m
        return self.pose.apply(np.array([[-hw, -hd], [hw, -hd], [hw, hd], [-hw, hd]]))


@dataclass
class LevelGeometry:
    """One level in its metric frame."""

    walls: list[tuple[tuple[float, float], tuple[float, float]]] = field(default_factory=list)
    doors: list[tuple[tuple[float, float], tuple[float, float]]] = field(default_factory=list)
    floors: list[np.ndarray] = field(default_factory=list)  # (K, 2) polygons
    holes: list[np.ndarray] = field(default_factory=list)
    shafts: list[Shaft] = field(default_factory=list)
    points: list[tuple[float, float]] = field(
        default_factory=list
    )  # more points the map must cover


def extent(
    geom: LevelGeometry, res_m: float, anchor_top_left: bool
) -> tuple[float, float, int, int]:
    """(origin x, origin y, width, height) of a grid covering the geometry with a margin.

    With ``anchor_top_left`` the grid's top-left corner is the point (0, 0) (the drawing's first
    pixel) wherever the geometry lies right of and below it, so that the map image and the
    drawing share their pixel grid (``export-rmf`` then writes the same frame back)."""
    pts = [np.asarray(p, float).reshape(-1, 2) for p in (*geom.floors, *geom.holes)]
    pts += [s.corners() for s in geom.shafts]
    pts += [np.array([a, b], float) for a, b in (*geom.walls, *geom.doors)]
    if geom.points:
        pts.append(np.array(geom.points, float))
    allp = np.vstack(pts) if pts else np.zeros((1, 2))
    xmin, ymin = allp.min(axis=0)
    xmax, ymax = allp.max(axis=0)
    x0 = math.floor((xmin - MARGIN_M) / res_m) * res_m
    y1 = math.ceil((ymax + MARGIN_M) / res_m) * res_m
    if anchor_top_left:
        x0 = 0.0 if xmin >= 0 else x0
        y1 = 0.0 if ymax <= 0 else y1
    w = int(math.ceil((xmax + MARGIN_M - x0) / res_m - 1e-9))
    h = int(math.ceil((y1 - (ymin - MARGIN_M)) / res_m - 1e-9))
    return x0, y1 - h * res_m, max(w, 1), max(h, 1)


def _centres(fmap: FloorMap) -> tuple[np.ndarray, np.ndarray]:
    xs = fmap.origin[0] + (np.arange(fmap.width) + 0.5) * fmap.resolution_m
    ys = fmap.origin[1] + (np.arange(fmap.height) + 0.5) * fmap.resolution_m
    return xs, ys


def fill_polygon(fmap: FloorMap, poly: np.ndarray, value: int) -> None:
    """Cells whose centre lies inside ``poly`` get ``value`` (scanlines, even-odd rule)."""
    a = np.asarray(poly, float)
    b = np.roll(a, -1, axis=0)
    res, (ox, oy) = fmap.resolution_m, fmap.origin[:2]
    r0 = max(int((a[:, 1].min() - oy) / res) - 1, 0)
    r1 = min(int((a[:, 1].max() - oy) / res) + 2, fmap.height)
    if r0 >= r1:
        return
    ys = oy + (np.arange(r0, r1) + 0.5) * res
    cross = (a[None, :, 1] <= ys[:, None]) != (b[None, :, 1] <= ys[:, None])  # (rows, edges)
    dy = np.where(b[:, 1] != a[:, 1], b[:, 1] - a[:, 1], 1.0)
    xs = a[:, 0] + (ys[:, None] - a[:, 1]) / dy * (b[:, 0] - a[:, 0])
    xs = np.sort(np.where(cross, xs, np.inf), axis=1)
    for i, n in enumerate(cross.sum(axis=1)):
        for xa, xb in zip(xs[i, 0:n:2], xs[i, 1:n:2], strict=True):
            c0 = max(int(math.ceil((xa - ox) / res - 0.5)), 0)
            c1 = min(int(math.floor((xb - ox) / res - 0.5)), fmap.width - 1)
            if c0 <= c1:
                fmap.grid[r0 + i, c0 : c1 + 1] = value


def draw_segment(
    mask: np.ndarray, fmap: FloorMap, a: tuple[float, float], b: tuple[float, float], half_m: float
) -> None:
    """Mark cells whose centre lies within ``half_m`` of the segment a-b."""
    res, (ox, oy) = fmap.resolution_m, fmap.origin[:2]
    ax, ay = a
    bx, by = b
    c0 = max(int((min(ax, bx) - half_m - ox) / res) - 1, 0)
    c1 = min(int((max(ax, bx) + half_m - ox) / res) + 2, fmap.width)
    r0 = max(int((min(ay, by) - half_m - oy) / res) - 1, 0)
    r1 = min(int((max(ay, by) + half_m - oy) / res) + 2, fmap.height)
    if c0 >= c1 or r0 >= r1:
        return
    px, py = np.meshgrid(ox + (np.arange(c0, c1) + 0.5) * res, oy + (np.arange(r0, r1) + 0.5) * res)
    dx, dy = bx - ax, by - ay
    ll = dx * dx + dy * dy
    t = np.clip(((px - ax) * dx + (py - ay) * dy) / ll, 0.0, 1.0) if ll > 0 else np.zeros_like(px)
    d = np.hypot(px - (ax + t * dx), py - (ay + t * dy))
    mask[r0:r1, c0:c1] |= d <= half_m


def wall_half_width(res_m: float) -> float:
    return max(WALL_M / 2, 0.75 * res_m)


def inside_of_walls(fmap: FloorMap, barriers: np.ndarray) -> np.ndarray:
    """Cells the map border cannot reach without crossing a barrier (4-connected)."""
    from scipy import ndimage

    labels, _ = ndimage.label(~barriers)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    return (labels > 0) & ~np.isin(labels, border)


def paint_shaft(fmap: FloorMap, shaft: Shaft) -> None:
    """Shaft interior unknown, its outline a ``WALL_M`` band just inside its edges."""
    corners = shaft.corners()
    res, (ox, oy) = fmap.resolution_m, fmap.origin[:2]
    c0 = max(int((corners[:, 0].min() - ox) / res) - 1, 0)
    c1 = min(int((corners[:, 0].max() - ox) / res) + 2, fmap.width)
    r0 = max(int((corners[:, 1].min() - oy) / res) - 1, 0)
    r1 = min(int((corners[:, 1].max() - oy) / res) + 2, fmap.height)
    if c0 >= c1 or r0 >= r1:
        return
    px, py = np.meshgrid(ox + (np.arange(c0, c1) + 0.5) * res, oy + (np.arange(r0, r1) + 0.5) * res)
    p = shaft.pose.inverse().apply(np.stack([px, py], axis=-1))
    u, v = np.abs(p[..., 0]), np.abs(p[..., 1])
    inside = (u < shaft.half_w_m) & (v < shaft.half_d_m)
    band = max(WALL_M, res)
    outline = inside & ((u > shaft.half_w_m - band) | (v > shaft.half_d_m - band))
    sub = fmap.grid[r0:r1, c0:c1]
    sub[inside] = -1
    sub[outline] = 100


def rasterise(geom: LevelGeometry, res_m: float, anchor_top_left: bool) -> tuple[FloorMap, bool]:
    """The level's map from walls, floors, holes and shafts; also whether its inside was inferred
    from the walls (no floor polygons) and found empty (then everything inside the walls' extent
    is free)."""
    ox, oy, w, h = extent(geom, res_m, anchor_top_left)
    fmap = FloorMap(grid=np.full((h, w), -1, np.int8), resolution_m=res_m, origin=(ox, oy, 0.0))
    walls = np.zeros((h, w), bool)
    half = wall_half_width(res_m)
    for a, b in geom.walls:
        draw_segment(walls, fmap, a, b, half)
    empty_inside = False
    if geom.floors:
        for poly in geom.floors:
            fill_polygon(fmap, poly, 0)
    elif geom.walls:
        barriers = walls.copy()
        for a, b in geom.doors:
            draw_segment(barriers, fmap, a, b, half)
        inside = inside_of_walls(fmap, barriers)
        if not inside.any():
            empty_inside = True
            rows, cols = np.nonzero(walls)
            inside = np.zeros_like(walls)
            inside[rows.min() : rows.max() + 1, cols.min() : cols.max() + 1] = True
        fmap.grid[inside] = 0
    for poly in geom.holes:
        fill_polygon(fmap, poly, -1)
    fmap.grid[walls] = 100
    for shaft in geom.shafts:
        paint_shaft(fmap, shaft)
    return fmap, empty_inside


def from_drawing(
    gray: np.ndarray,
    alpha: np.ndarray | None,
    scale_m_per_px: float,
    shafts: list[Shaft],
    res_m: float,
) -> FloorMap:
    """A level's map from its drawing (top row first; pixel (c, r) spans x in [c, c+1) * scale,
    y in (-(r+1), -r] * scale), resampled to ``res_m`` over the drawing's extent; a target cell
    is occupied if any of five samples in it is. Lift shafts are painted on top."""
    occ = np.flipud(
        occupancy_from_image(gray, False, 0.65, 0.196, "trinary", alpha)
    )  # back to top row first
    hi, wi = occ.shape
    w = int(
        math.ceil(wi * scale_m_per_px / res_m - 1e-9)
    )  # the drawing's extent, top-left at (0, 0)
    h = int(math.ceil(hi * scale_m_per_px / res_m - 1e-9))
    fmap = FloorMap(
        grid=np.full((h, w), -1, np.int8), resolution_m=res_m, origin=(0.0, -h * res_m, 0.0)
    )
    xs, ys = _centres(fmap)

    def sample(dx: float, dy: float) -> np.ndarray:
        px, py = np.meshgrid(xs + dx * res_m, ys + dy * res_m)
        c = np.floor(px / scale_m_per_px).astype(np.int64)
        r = np.floor(-py / scale_m_per_px).astype(np.int64)
        ok = (c >= 0) & (c < wi) & (r >= 0) & (r < hi)
        out = np.full(px.shape, -1, np.int8)
        out[ok] = occ[r[ok], c[ok]]
        return out

    fmap.grid[:] = sample(0.0, 0.0)
    if abs(res_m - scale_m_per_px) > 1e-9:
        for dx, dy in ((-0.3, -0.3), (0.3, -0.3), (-0.3, 0.3), (0.3, 0.3)):
            fmap.grid[sample(dx, dy) == 100] = 100
    for shaft in shafts:
        paint_shaft(fmap, shaft)
    return fmap
