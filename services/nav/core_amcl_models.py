"""AMCL's two probabilistic models, vectorised over particles (and beams).

* ``sample_motion_odometry``: the odometry motion model for a differential drive,
  ``sample_motion_model_odometry`` of Thrun, Burgard & Fox, *Probabilistic Robotics* (2005),
  table 5.6, exactly as Nav2 implements it
  (``nav2_amcl/src/motion_model/differential_motion_model.cpp``):
  the odometry step is split into rot1, trans, rot2; each is perturbed by a zero-mean Gaussian
  whose standard deviation is ``sqrt(alpha_i * ...)``; rotation noise uses the rotation folded
  into [0, pi/2] so that driving backwards is not charged as a half turn.
* ``LikelihoodField``: the likelihood-field range model (*Probabilistic Robotics* table 6.3;
  Nav2 ``sensors/laser/likelihood_field_model.cpp``). The Euclidean distance from every cell to
  the nearest occupied cell is precomputed (``scipy.ndimage.distance_transform_edt``, capped at
  ``max_dist_m`` as AMCL's ``laser_likelihood_max_dist``); a beam end point scores
  ``pz = z_hit * exp(-d^2 / (2 sigma_hit^2)) + z_rand / range_max`` and a particle's weight is
  multiplied by ``1 + sum(pz^3)`` (AMCL's ad-hoc product replacement, robust to correlated beams).
  Beams at or beyond ``range_max`` and non-finite ones are skipped; end points off the map score
  the ``max_dist_m`` value. As in AMCL, unknown (-1) cells are not obstacles: their distance is the
  distance to the nearest occupied cell. For speed the ``pz`` value of every cell is tabulated
  once per map (with a one-cell border for "off the map"), so a particle x beam update is one
  gather.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

OCCUPIED_THRESHOLD = 65  # ROS map_server's occupied_thresh 0.65 on the 0..100 scale


def angle_diff(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray | float:
    """a - b wrapped to [-pi, pi) (AMCL's ``angle_diff``)."""
    return (np.asarray(a) - b + np.pi) % (2 * np.pi) - np.pi


def odometry_delta(
    old_xyyaw: tuple[float, float, float], new_xyyaw: tuple[float, float, float]
) -> tuple[float, float, float]:
    """(rot1, trans, rot2) of an odometry step, with AMCL's 1 cm dead band on rot1."""
    dx = new_xyyaw[0] - old_xyyaw[0]
    dy = new_xyyaw[1] - old_xyyaw[1]
    trans = math.hypot(dx, dy)
    rot1 = 0.0 if trans < 0.01 else float(angle_diff(math.atan2(dy, dx), old_xyyaw[2]))
    rot2 = float(angle_diff(angle_diff(new_xyyaw[2], old_xyyaw[2]), rot1))
    return rot1, trans, rot2


def _fold(rot: float) -> float:
    """min(|rot|, |pi - |rot||): rotation noise is symmetric for forward and backward driving."""
    return min(abs(float(angle_diff(rot, 0.0))), abs(float(angle_diff(rot, math.pi))))


def motion_std(
    rot1: float, trans: float, rot2: float, alphas: tuple[float, float, float, float]
) -> tuple[float, float, float]:
    """Standard deviations of (rot1, trans, rot2) noise, as Nav2's differential model."""
    a1, a2, a3, a4 = alphas
    r1n, r2n = _fold(rot1), _fold(rot2)
    s_rot1 = math.sqrt(a1 * r1n * r1n + a2 * trans * trans)
    s_trans = math.sqrt(a3 * trans * trans + a4 * r1n * r1n + a4 * r2n * r2n)
    s_rot2 = math.sqrt(a1 * r2n * r2n + a2 * trans * trans)
    return s_rot1, s_trans, s_rot2


def sample_motion_odometry(
    poses: np.ndarray,
    old_odom: tuple[float, float, float],
    new_odom: tuple[float, float, float],
    alphas: tuple[float, float, float, float],
    rng: np.random.Generator,
) -> np.ndarray:
    """Move (N, 3) particle poses [x, y, yaw] by the odometry step old -> new, with noise (in
    place)."""
    rot1, trans, rot2 = odometry_delta(old_odom, new_odom)
    s1, st, s2 = motion_std(rot1, trans, rot2, alphas)
    n = len(poses)
    noise = rng.standard_normal((3, n))
    rot1_hat = rot1 - s1 * noise[0]
    trans_hat = trans - st * noise[1]
    rot2_hat = rot2 - s2 * noise[2]
    heading = poses[:, 2] + rot1_hat
    poses[:, 0] += trans_hat * np.cos(heading)
    poses[:, 1] += trans_hat * np.sin(heading)
    poses[:, 2] = angle_diff(heading + rot2_hat, 0.0)
    return poses


def select_beams(
    ranges: np.ndarray, angles: np.ndarray, max_beams: int, range_max_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """AMCL's beam subsampling: every ``(n-1)/(max_beams-1)``-th beam, then drop max-range and
    non-finite readings. Returns (ranges, angles) of the kept beams."""
    ranges = np.asarray(ranges, dtype=np.float64).ravel()
    angles = np.asarray(angles, dtype=np.float64).ravel()
    if ranges.shape != angles.shape:
        raise ValueError(f"ranges {ranges.shape} and angles {angles.shape} differ in length")
    n = len(ranges)
    if n == 0:
        return ranges, angles
    if max_beams >= 2 and n > max_beams:
        idx = np.floor(np.arange(max_beams) * ((n - 1) / (max_beams - 1))).astype(int)
        ranges, angles = ranges[idx], angles[idx]
    keep = np.isfinite(ranges) & np.isfinite(angles) & (ranges < range_max_m) & (ranges > 0.0)
    return ranges[keep], angles[keep]


class LikelihoodField:
    """The likelihood field of one occupancy grid (rows bottom-first, -1 / 0..100)."""

    def __init__(
        self,
        grid: np.ndarray,
        resolution_m: float,
        origin_xy: tuple[float, float],
        max_dist_m: float,
    ) -> None:
        grid = np.asarray(grid)
        if grid.ndim != 2 or grid.size == 0:
            raise ValueError(f"map grid must be a non-empty 2-D array, got shape {grid.shape}")
        if not (resolution_m > 0 and math.isfinite(resolution_m)):
            raise ValueError(f"map resolution_m must be positive, got {resolution_m}")
        if not (max_dist_m > 0):
            raise ValueError(f"likelihood_max_dist_m must be positive, got {max_dist_m}")
        self.resolution_m = float(resolution_m)
        self.origin_xy = (float(origin_xy[0]), float(origin_xy[1]))
        self.height, self.width = grid.shape
        self.max_dist_m = float(max_dist_m)
        occupied = grid >= OCCUPIED_THRESHOLD
        if occupied.any():
            dist = ndimage.distance_transform_edt(~occupied) * self.resolution_m
            self.dist_m = np.minimum(dist, self.max_dist_m).astype(np.float32)
        else:
            self.dist_m = np.full(grid.shape, self.max_dist_m, np.float32)
        self.free_cells = np.flatnonzero(
            (grid >= 0) & (grid < 20)
        )  # map_server's free_thresh 0.196
        self._table: np.ndarray | None = None
        self._table_key: tuple[float, float, float] | None = None

    def distance_at(self, xy: np.ndarray) -> np.ndarray:
        """Distance [m] to the nearest obstacle at (..., 2) world points; ``max_dist_m`` off the
        map."""
        r, c = self._cells(np.asarray(xy, float)[..., 0], np.asarray(xy, float)[..., 1])
        inside = (r >= 0) & (r < self.height) & (c >= 0) & (c < self.width)
        out = np.full(r.shape, self.max_dist_m, np.float64)
        out[inside] = self.dist_m[r[inside], c[inside]]
        return out

    def _cells(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        inv = 1.0 / self.resolution_m
        c = np.floor((x - self.origin_xy[0]) * inv).astype(np.int64)
        r = np.floor((y - self.origin_xy[1]) * inv).astype(np.int64)
        return r, c

    def pz_table(
        self, z_hit: float, z_rand: float, sigma_hit_m: float, range_max_m: float
    ) -> np.ndarray:
        """Per-cell ``pz`` with a one-cell border holding the off-map value (cached per
        parameters)."""
        key = (z_hit, z_rand, sigma_hit_m, range_max_m)
        if self._table is None or self._table_key != key:
            rand = z_rand / range_max_m
            denom = 2.0 * sigma_hit_m * sigma_hit_m
            t = np.empty((self.height + 2, self.width + 2), np.float32)
            off = z_hit * math.exp(-(self.max_dist_m**2) / denom) + rand
            t[...] = off
            t[1:-1, 1:-1] = z_hit * np.exp(-(self.dist_m.astype(np.float64) ** 2) / denom) + rand
            self._table, self._table_key = t.ravel(), key
        return self._table

    def weights(
        self,
        poses: np.ndarray,
        ranges: np.ndarray,
        angles: np.ndarray,
        laser_mount_xyyaw: tuple[float, float, float],
        z_hit: float,
        z_rand: float,
        sigma_hit_m: float,
        range_max_m: float,
    ) -> np.ndarray:
        """AMCL likelihood-field factor ``1 + sum_beams pz^3`` for each of the (N, 3) poses.

        ``ranges``/``angles`` are the already selected beams (``select_beams``), in the laser frame.
        """
        table = self.pz_table(z_hit, z_rand, sigma_hit_m, range_max_m)
        n = len(poses)
        if len(ranges) == 0:
            return np.ones(n)
        mx, my, myaw = laser_mount_xyyaw
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        lx = poses[:, 0] + c * mx - s * my
        ly = poses[:, 1] + s * mx + c * my
        cl, sl = np.cos(poses[:, 2] + myaw), np.sin(poses[:, 2] + myaw)
        inv = 1.0 / self.resolution_m
        # Beam end points in the laser frame, pre-scaled to cells (float32 keeps the gather cheap).
        bx = (ranges * np.cos(angles) * inv).astype(np.float32)
        by = (ranges * np.sin(angles) * inv).astype(np.float32)
        cx = ((lx - self.origin_xy[0]) * inv).astype(np.float32)[:, None]
        cy = ((ly - self.origin_xy[1]) * inv).astype(np.float32)[:, None]
        cl32, sl32 = cl.astype(np.float32)[:, None], sl.astype(np.float32)[:, None]
        col = np.floor(cx + cl32 * bx - sl32 * by)
        row = np.floor(cy + sl32 * bx + cl32 * by)
        np.clip(col, -1, self.width, out=col)
        np.clip(row, -1, self.height, out=row)
        idx = (row.astype(np.int32) + 1) * (self.width + 2) + (col.astype(np.int32) + 1)
        pz = table[idx]
        return 1.0 + np.einsum("ij,ij,ij->i", pz, pz, pz, dtype=np.float64)
