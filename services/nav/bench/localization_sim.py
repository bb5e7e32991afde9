"""A small, deterministic drive simulator for evaluating localization (tests and ``bench_amcl``).

Truth is a differential-drive robot following a route through a floor map; the lidar is ray
cast on the same map (``services.hw_bridge.raycast.cast_grid``) with the error model of
*Probabilistic Robotics* section 6.3 (Gaussian noise on hits, random short readings from
unmapped clutter such as people, dropped returns reported as max range); odometry integrates
the true motion with per-step noise proportional to translation and rotation plus systematic
scale and heading biases, so it drifts as a real wheel odometry does. Routes are found with
Dijkstra (scipy) on a coarse grid of cells with the required clearance.

Pure: randomness from a passed ``numpy.random.Generator``, no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from services.hw_bridge.raycast import cast_grid
from services.nav.core_amcl_models import angle_diff


@dataclass(frozen=True)
class LidarModel:
    beams: int = 360
    fov_rad: float = 2 * math.pi
    range_max_m: float = 12.0
    sigma_m: float = 0.015
    p_short: float = 0.02  # reading cut short by something not in the map
    p_drop: float = 0.02  # no return (reported as range_max)
    mount_xyyaw: tuple[float, float, float] = (0.10, 0.0, 0.0)

    def angles(self) -> np.ndarray:
        if self.fov_rad >= 2 * math.pi - 1e-9:
            return np.linspace(-math.pi, math.pi, self.beams, endpoint=False)
        return np.linspace(-self.fov_rad / 2, self.fov_rad / 2, self.beams)


@dataclass(frozen=True)
class OdomModel:
    trans_noise: float = 0.02  # std per metre driven, fraction
    rot_noise: float = 0.02  # std per radian turned, fraction
    rot_per_m_rad: float = 0.005  # std of heading noise per metre driven [rad/m]
    scale_bias: float = 0.01  # systematic wheel-radius error
    yaw_bias_rad_per_m: float = 0.004  # systematic heading drift [rad/m]


class ScanSimulator:
    """Scans of a floor map from a true robot pose."""

    def __init__(
        self,
        grid: np.ndarray,
        resolution_m: float,
        origin_xy: tuple[float, float],
        lidar: LidarModel = LidarModel(),
    ) -> None:
        self.blocked = np.asarray(grid) >= 65
        self.resolution_m = float(resolution_m)
        self.origin_xy = (float(origin_xy[0]), float(origin_xy[1]))
        self.lidar = lidar
        self._angles = lidar.angles()

    def scan(
        self, pose_xyyaw: tuple[float, float, float], rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """(ranges, angles) in the laser frame; range_max where nothing returned."""
        li = self.lidar
        x, y, yaw = pose_xyyaw
        mx, my, myaw = li.mount_xyyaw
        lx = x + math.cos(yaw) * mx - math.sin(yaw) * my
        ly = y + math.sin(yaw) * mx + math.cos(yaw) * my
        r = cast_grid(
            self.blocked,
            self.resolution_m,
            self.origin_xy,
            lx,
            ly,
            self._angles + yaw + myaw,
            li.range_max_m,
        )
        n = len(r)
        hit = np.isfinite(r)
        r = np.where(hit, r + rng.normal(0.0, li.sigma_m, n), li.range_max_m)
        u = rng.random(n)
        short = u < li.p_short
        r = np.where(short, rng.random(n) * np.minimum(r, li.range_max_m), r)
        drop = (u >= li.p_short) & (u < li.p_short + li.p_drop)
        r = np.where(drop, li.range_max_m, r)
        return np.clip(r, 0.0, li.range_max_m), self._angles.copy()


class DriftingOdometry:
    """Wheel odometry in its own frame, integrating noisy, biased increments of the true motion."""

    def __init__(
        self,
        model: OdomModel = OdomModel(),
        start_xyyaw: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        self.model = model
        self.pose = tuple(float(v) for v in start_xyyaw)

    def step(
        self, d_trans_m: float, d_rot_rad: float, rng: np.random.Generator
    ) -> tuple[float, float, float]:
        m = self.model
        t = d_trans_m * (1.0 + m.scale_bias) + rng.normal(
            0.0, m.trans_noise * abs(d_trans_m) + 1e-9
        )
        r = d_rot_rad + m.yaw_bias_rad_per_m * abs(d_trans_m)
        r += rng.normal(0.0, m.rot_noise * abs(d_rot_rad) + m.rot_per_m_rad * abs(d_trans_m) + 1e-9)
        x, y, yaw = self.pose
        mid = yaw + r / 2
        self.pose = (x + t * math.cos(mid), y + t * math.sin(mid), float(angle_diff(yaw + r, 0.0)))
        return self.pose


def plan_route(
    grid: np.ndarray,
    resolution_m: float,
    origin_xy: tuple[float, float],
    waypoints: list[tuple[float, float]],
    clearance_m: float = 0.45,
    cell_m: float = 0.25,
) -> np.ndarray:
    """(N, 2) polyline through ``waypoints`` keeping ``clearance_m`` from anything not free.

    Dijkstra on an 8-connected coarse grid (``cell_m``); raises ValueError if a leg is unreachable.
    """
    free = np.asarray(grid) == 0
    clear_m = ndimage.distance_transform_edt(free) * resolution_m
    k = max(1, int(round(cell_m / resolution_m)))
    h, w = clear_m.shape[0] // k, clear_m.shape[1] // k
    coarse = clear_m[: h * k, : w * k].reshape(h, k, w, k).min(axis=(1, 3)) >= clearance_m
    ids = np.full((h, w), -1, np.int64)
    ids[coarse] = np.arange(int(coarse.sum()))
    rows, cols, wts = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = ids[0 : h - dr, max(0, -dc) : w - max(0, dc)]  # cell (r, c) ...
        b = ids[dr:h, max(0, dc) : w - max(0, -dc)]  # ... and its neighbour (r + dr, c + dc)
        ok = (a >= 0) & (b >= 0)
        rows.append(a[ok])
        cols.append(b[ok])
        wts.append(np.full(int(ok.sum()), math.hypot(dr, dc)))
    n = int(coarse.sum())
    graph = coo_matrix(
        (np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsr()
    cell = k * resolution_m

    def node_of(xy: tuple[float, float]) -> int:
        c = int((xy[0] - origin_xy[0]) // cell)
        r = int((xy[1] - origin_xy[1]) // cell)
        rr, cc = np.nonzero(coarse)
        j = int(np.argmin((rr - r) ** 2 + (cc - c) ** 2))
        return int(ids[rr[j], cc[j]])

    rr_all, cc_all = np.nonzero(coarse)
    centres = np.stack(
        [origin_xy[0] + (cc_all + 0.5) * cell, origin_xy[1] + (rr_all + 0.5) * cell], axis=1
    )
    pts = [np.asarray(waypoints[0], float)]
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        s, g = node_of(a), node_of(b)
        _, pred = dijkstra(graph, directed=False, indices=s, return_predecessors=True)
        if g != s and pred[g] < 0:
            raise ValueError(f"no route with {clearance_m} m clearance from {a} to {b}")
        leg = [g]
        while leg[-1] != s:
            leg.append(int(pred[leg[-1]]))
        pts.extend(centres[leg[::-1]])
        pts.append(np.asarray(b, float))
    return np.array(pts)


def drive_route(
    route: np.ndarray,
    start_yaw: float,
    speed_mps: float = 0.5,
    dt_s: float = 0.1,
    lookahead_m: float = 0.6,
    max_turn_rps: float = 1.0,
) -> np.ndarray:
    """(T, 3) true poses of a pure-pursuit differential drive along ``route``, one per ``dt_s``."""
    x, y = float(route[0][0]), float(route[0][1])
    yaw = start_yaw
    seg = np.diff(route, axis=0)
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])
    total = cum[-1]
    out = [(x, y, yaw)]
    s = 0.0
    for _ in range(int(20 * total / (speed_mps * dt_s)) + 100):
        d = np.hypot(route[:, 0] - x, route[:, 1] - y)
        # progress: nearest route point not behind the current progress
        ahead = cum >= s - 0.5
        i = int(np.flatnonzero(ahead)[np.argmin(d[ahead])])
        s = max(s, cum[i])
        target_s = min(s + lookahead_m, total)
        j = int(np.searchsorted(cum, target_s))
        j = min(j, len(route) - 1)
        tx, ty = route[j]
        if total - s < lookahead_m and math.hypot(route[-1][0] - x, route[-1][1] - y) < 0.1:
            break
        err = float(angle_diff(math.atan2(ty - y, tx - x), yaw))
        w = max(-max_turn_rps, min(max_turn_rps, 2.0 * err))
        v = speed_mps * max(0.0, math.cos(err)) ** 2
        yaw_mid = yaw + w * dt_s / 2
        x += v * dt_s * math.cos(yaw_mid)
        y += v * dt_s * math.sin(yaw_mid)
        yaw = float(angle_diff(yaw + w * dt_s, 0.0))
        out.append((x, y, yaw))
    return np.array(out)


def room_grid() -> np.ndarray:
    """A 12 x 8 m room at 5 cm, origin (0, 0), walls and asymmetric furniture (rows bottom-first):
    a small world for localization tests (kidnap, global localisation)."""
    g = np.zeros((160, 240), np.int8)
    g[:2, :] = g[-2:, :] = 100
    g[:, :2] = g[:, -2:] = 100

    def box(x0: float, y0: float, x1: float, y1: float) -> None:
        g[int(y0 / 0.05) : int(y1 / 0.05), int(x0 / 0.05) : int(x1 / 0.05)] = 100

    box(2.0, 2.0, 3.0, 3.0)
    box(7.0, 5.0, 7.3, 8.0)  # a partition from the top wall
    box(9.0, 1.5, 10.5, 2.0)
    box(4.5, 5.5, 4.8, 5.8)  # a pillar
    box(0.0, 4.0, 1.2, 4.2)  # a shelf on the left wall
    return g
