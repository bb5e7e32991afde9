"""Layered costmap (Lu, Hershberger & Smart, "Layered costmaps for context-sensitive
navigation", IROS 2014), as Nav2's ``nav2_costmap_2d``: a master grid of uint8 costs and an
ordered list of layers sharing one small interface (``update_bounds``, ``update_costs``,
``reset``). Each update asks every layer for the region it changed (bounds), resets the
master inside the union, and lets the layers write their costs there in order.

Costs follow Nav2: 0 free, 1..252 graded, 253 inscribed, 254 lethal, 255 no information.
Grids follow the ROS OccupancyGrid convention: ``data[r, c]``, row 0 at the bottom;
cell (r, c) covers x in [ox + c*res, ox + (c+1)*res), y in [oy + r*res, oy + (r+1)*res).
A rolling window (the local costmap) moves its origin with the robot in whole cells.
Pure: no clock, no bus.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

FREE = 0
INSCRIBED = 253
LETHAL = 254
NO_INFORMATION = 255


@dataclass(frozen=True)
class Bounds:
    """A half-open cell window [r0, r1) x [c0, c1) of a grid; empty when r1 <= r0 or c1 <= c0."""

    r0: int = 0
    c0: int = 0
    r1: int = 0
    c1: int = 0

    @staticmethod
    def empty() -> Bounds:
        return Bounds(0, 0, 0, 0)

    def is_empty(self) -> bool:
        return self.r1 <= self.r0 or self.c1 <= self.c0

    def union(self, other: Bounds) -> Bounds:
        if self.is_empty():
            return other
        if other.is_empty():
            return self
        return Bounds(
            min(self.r0, other.r0),
            min(self.c0, other.c0),
            max(self.r1, other.r1),
            max(self.c1, other.c1),
        )

    def expand(self, cells: int) -> Bounds:
        if self.is_empty():
            return self
        return Bounds(self.r0 - cells, self.c0 - cells, self.r1 + cells, self.c1 + cells)

    def clip(self, height: int, width: int) -> Bounds:
        b = Bounds(max(self.r0, 0), max(self.c0, 0), min(self.r1, height), min(self.c1, width))
        return b if not b.is_empty() else Bounds.empty()

    def slices(self) -> tuple[slice, slice]:
        return slice(self.r0, self.r1), slice(self.c0, self.c1)


class Costmap2D:
    """A uint8 cost grid with a resolution [m] and an origin (x, y) [m] of its bottom-left
    corner."""

    def __init__(
        self,
        height: int,
        width: int,
        resolution_m: float,
        origin_xy: tuple[float, float],
        fill: int = FREE,
    ) -> None:
        if height <= 0 or width <= 0 or not resolution_m > 0:
            raise ValueError(
                f"costmap needs positive size and resolution, got {height}x{width} at "
                f"{resolution_m} m"
            )
        self.resolution_m = float(resolution_m)
        self.origin_xy = (float(origin_xy[0]), float(origin_xy[1]))
        self.data = np.full((height, width), fill, dtype=np.uint8)
        self.default = fill

    @property
    def height(self) -> int:
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        return int(self.data.shape[1])

    def full_bounds(self) -> Bounds:
        return Bounds(0, 0, self.height, self.width)

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) world points -> (..., 2) int (row, col); may lie outside the grid."""
        xy = np.asarray(xy, float)
        col = np.floor((xy[..., 0] - self.origin_xy[0]) / self.resolution_m).astype(np.int64)
        row = np.floor((xy[..., 1] - self.origin_xy[1]) / self.resolution_m).astype(np.int64)
        return np.stack([row, col], axis=-1)

    def cell_to_world(self, rc: np.ndarray) -> np.ndarray:
        """(..., 2) (row, col) -> (..., 2) cell centres."""
        rc = np.asarray(rc, float)
        return np.stack(
            [
                self.origin_xy[0] + (rc[..., 1] + 0.5) * self.resolution_m,
                self.origin_xy[1] + (rc[..., 0] + 0.5) * self.resolution_m,
            ],
            axis=-1,
        )

    def in_bounds(self, rc: np.ndarray) -> np.ndarray:
        rc = np.asarray(rc)
        return (
            (rc[..., 0] >= 0)
            & (rc[..., 0] < self.height)
            & (rc[..., 1] >= 0)
            & (rc[..., 1] < self.width)
        )

    def cost_at(self, xy: np.ndarray, outside: int = NO_INFORMATION) -> np.ndarray:
        """Costs at (..., 2) world points; ``outside`` beyond the grid."""
        xy = np.asarray(xy, float)
        rc = self.world_to_cell(xy.reshape(-1, 2))
        ok = self.in_bounds(rc)
        out = np.full(len(rc), outside, dtype=np.uint8)
        out[ok] = self.data[rc[ok, 0], rc[ok, 1]]
        return out.reshape(xy.shape[:-1])

    def world_bounds(self, xmin: float, ymin: float, xmax: float, ymax: float) -> Bounds:
        """Cells covering a world rectangle, clipped to the grid."""
        (r0, c0), (r1, c1) = self.world_to_cell(np.array([[xmin, ymin], [xmax, ymax]]))
        return Bounds(int(r0), int(c0), int(r1) + 1, int(c1) + 1).clip(self.height, self.width)

    def shift_origin(self, new_origin_xy: tuple[float, float]) -> tuple[int, int]:
        """Move the window to the cell-aligned origin nearest ``new_origin_xy``, keeping the overlap
        (Nav2 ``Costmap2D::updateOrigin``). Returns the shift (drow, dcol) in cells."""
        dc = int(math.floor((new_origin_xy[0] - self.origin_xy[0]) / self.resolution_m + 0.5))
        dr = int(math.floor((new_origin_xy[1] - self.origin_xy[1]) / self.resolution_m + 0.5))
        if dr == 0 and dc == 0:
            return 0, 0
        self.data = shift_grid(self.data, dr, dc, self.default)
        self.origin_xy = (
            self.origin_xy[0] + dc * self.resolution_m,
            self.origin_xy[1] + dr * self.resolution_m,
        )
        return dr, dc


def shift_grid(data: np.ndarray, dr: int, dc: int, fill: int) -> np.ndarray:
    """A copy of ``data`` whose cell (r, c) holds old (r + dr, c + dc); uncovered cells get
    ``fill``."""
    h, w = data.shape
    out = np.full_like(data, fill)
    if abs(dr) >= h or abs(dc) >= w:
        return out
    src_r = slice(max(dr, 0), h + min(dr, 0))
    dst_r = slice(max(-dr, 0), h + min(-dr, 0))
    src_c = slice(max(dc, 0), w + min(dc, 0))
    dst_c = slice(max(-dc, 0), w + min(-dc, 0))
    out[dst_r, dst_c] = data[src_r, src_c]
    return out


class Layer(Protocol):
    """What every costmap layer provides (Nav2 ``nav2_costmap_2d::Layer``)."""

    name: str

    def match_size(self, master: Costmap2D) -> None:
        """The master was (re)built: size internal grids like it."""

    def on_shift(self, master: Costmap2D, dr: int, dc: int) -> None:
        """The rolling master moved by (dr, dc) cells."""

    def update_bounds(
        self, robot_xyyaw: tuple[float, float, float], master: Costmap2D, bounds: Bounds
    ) -> Bounds:
        """Grow ``bounds`` (what the layers before it changed) by what this layer changed."""

    def update_costs(self, master: Costmap2D, bounds: Bounds) -> None:
        """Write this layer's costs into ``master`` inside ``bounds``."""

    def reset(self) -> None:
        """Forget what the layer has accumulated (clear costmaps recovery)."""


class LayeredCostmap:
    """A master grid and its ordered layers. ``rolling`` keeps the window centred on the robot."""

    def __init__(self, master: Costmap2D, layers: list[Layer], rolling: bool = False) -> None:
        self.master = master
        self.layers = list(layers)
        self.rolling = rolling
        self.last_bounds = Bounds.empty()
        self.updates = 0
        for layer in self.layers:
            layer.match_size(master)
        self._full = True

    def layer(self, name: str) -> Layer:
        for layer in self.layers:
            if layer.name == name:
                return layer
        raise KeyError(
            f"no costmap layer named {name!r}; layers: {', '.join(x.name for x in self.layers)}"
        )

    def has_layer(self, name: str) -> bool:
        return any(x.name == name for x in self.layers)

    def update(self, robot_xyyaw: tuple[float, float, float]) -> Bounds:
        """One update cycle (Nav2 ``LayeredCostmap::updateMap``); returns the rewritten bounds."""
        m = self.master
        if self.rolling:
            half_w = m.width * m.resolution_m / 2
            half_h = m.height * m.resolution_m / 2
            dr, dc = m.shift_origin((robot_xyyaw[0] - half_w, robot_xyyaw[1] - half_h))
            if dr or dc:
                for layer in self.layers:
                    layer.on_shift(m, dr, dc)
                self._full = True
        bounds = m.full_bounds() if self._full else Bounds.empty()
        for layer in self.layers:
            bounds = layer.update_bounds(robot_xyyaw, m, bounds)
        bounds = bounds.clip(m.height, m.width)
        if not bounds.is_empty():
            m.data[bounds.slices()] = m.default
            for layer in self.layers:
                layer.update_costs(m, bounds)
        self._full = False
        self.last_bounds = bounds
        self.updates += 1
        return bounds

    def reset(self) -> None:
        """Clear every layer's memory and rebuild the whole grid on the next update."""
        for layer in self.layers:
            layer.reset()
        self._full = True

    def mark_dirty(self) -> None:
        self._full = True
