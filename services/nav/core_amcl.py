"""Adaptive Monte Carlo localization (AMCL), a pure core.

Method: Monte Carlo localization (Fox, Burgard, Dellaert & Thrun, AAAI 1999) with KLD-sampling
(Fox, IJRR 2003) and augmented MCL recovery (Thrun, Burgard & Fox, *Probabilistic Robotics*,
table 8.3), following the structure of Nav2's ``nav2_amcl/src/pf`` and ``sensors``:

* motion update with the odometry model for a differential drive (``core_amcl_models``),
  run only once the robot moved ``update_min_d_m`` or turned ``update_min_a_rad`` since the
  last filter update (the first scan after (re)initialisation always updates);
* sensor update with the likelihood-field model on the distance transform of the current map,
  on at most ``laser_max_beams`` evenly spaced beams;
* low-variance (systematic) resampling every ``resample_interval`` updates, its draws taken in
  random order and stopped by the KLD bound ``pf_resample_limit`` on the number of occupied
  histogram bins (0.5 m x 0.5 m x 10 deg, as ``pf_kdtree``), between min and max particles;
* each draw is replaced, with probability ``max(0, 1 - w_fast / w_slow)``, by a pose drawn
  uniformly over the map's free cells (recovery from kidnapping);
* the estimate is the weighted mean and covariance of the heaviest cluster of connected bins,
  as AMCL's ``pf_cluster_stats``; "converged" is AMCL's test (every particle within
  ``converged_dist_m`` of the mean in x and in y).

Differences from Nav2, on purpose: ``w_avg`` is the prior-weighted mean likelihood
(``sum w_i p_i``, weights summing to 1) rather than ``sum p_i / n^2``, so the recovery averages do
not jump when KLD changes the particle count; the averages are not zeroed after an injection
(``recovery_reset``, Nav2's behaviour, is available) so the filter keeps its memory of how well
a scan should match; the motion threshold is on the Euclidean distance,
not on |dx| or |dy| separately; ``estimate`` carries the last filter estimate forward by the
odometry received since (what AMCL's map->odom transform does), so it is current between updates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from services.nav.core_amcl_models import (
    LikelihoodField,
    angle_diff,
    sample_motion_odometry,
    select_beams,
)

_BIN_YAW_COUNT = 36  # 10 deg histogram bins in yaw, as pf_kdtree


class AmclError(RuntimeError):
    """The filter cannot do what was asked (no map, not initialised, bad input)."""


@dataclass(frozen=True)
class AmclParams:
    """AMCL parameters (names follow Nav2's amcl parameters, with units)."""

    min_particles: int = 500
    max_particles: int = 3000
    # Odometry noise (variances per unit squared). Nav2's default 0.2 everywhere suits badly
    # calibrated odometry; these suit odometry good to a few percent and halve the RMS error
    # on the GDC bench (0.063 -> 0.034 m). Raise them for slipping wheels.
    alpha1: float = 0.05  # rotation noise from rotation
    alpha2: float = 0.02  # rotation noise from translation
    alpha3: float = 0.05  # translation noise from translation
    alpha4: float = 0.02  # translation noise from rotation
    z_hit: float = 0.9
    z_rand: float = 0.1
    sigma_hit_m: float = 0.15
    laser_max_beams: int = 60
    likelihood_max_dist_m: float = 2.0
    update_min_d_m: float = 0.2
    update_min_a_rad: float = 0.2
    resample_interval: int = 1
    kld_err: float = 0.05
    kld_z: float = 0.99  # as AMCL's pop_z (used directly as the normal quantile in the bound)
    recovery_alpha_slow: float = 0.001
    recovery_alpha_fast: float = 0.1
    # Nav2 zeroes w_slow and w_fast after injecting; w_slow then restarts from the (low)
    # likelihood just after a kidnap, and a wrong but plausible mode ends the recovery. Off by
    # default: the textbook Augmented_MCL keeps its long-term average (see tests/nav/test_amcl.py).
    recovery_reset: bool = False
    bin_xy_m: float = 0.5
    bin_yaw_rad: float = 2 * math.pi / _BIN_YAW_COUNT
    converged_dist_m: float = 0.5

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "recovery_reset":
                if not isinstance(v, bool):
                    raise ValueError(f"AmclParams.recovery_reset must be true or false, got {v!r}")
                continue
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise ValueError(f"AmclParams.{f.name} must be a finite number, got {v!r}")
        if not 1 <= self.min_particles <= self.max_particles:
            raise ValueError(
                f"AmclParams needs 1 <= min_particles <= max_particles, got {self.min_particles}, "
                f"{self.max_particles}"
            )
        if min(self.alpha1, self.alpha2, self.alpha3, self.alpha4) < 0:
            raise ValueError("AmclParams.alpha1..alpha4 must be >= 0")
        if self.z_hit < 0 or self.z_rand < 0 or self.z_hit + self.z_rand <= 0:
            raise ValueError(
                f"AmclParams z_hit and z_rand must be >= 0 with a positive sum, got {self.z_hit}, "
                f"{self.z_rand}"
            )
        for name in (
            "sigma_hit_m",
            "likelihood_max_dist_m",
            "kld_err",
            "bin_xy_m",
            "bin_yaw_rad",
            "converged_dist_m",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"AmclParams.{name} must be positive, got {getattr(self, name)}")
        if self.laser_max_beams < 2 or self.resample_interval < 1:
            raise ValueError("AmclParams needs laser_max_beams >= 2 and resample_interval >= 1")
        if not (0 <= self.recovery_alpha_slow <= 1 and 0 <= self.recovery_alpha_fast <= 1):
            raise ValueError("AmclParams recovery alphas must lie in [0, 1] (0 disables recovery)")


def kld_limit(k: np.ndarray | int, cfg: AmclParams) -> np.ndarray:
    """AMCL's ``pf_resample_limit``: particles needed for ``k`` occupied bins (vectorised)."""
    k = np.asarray(k, dtype=np.float64)
    km1 = np.maximum(k - 1.0, 1.0)
    b = 2.0 / (9.0 * km1)
    x = 1.0 - b + np.sqrt(b) * cfg.kld_z
    n = np.ceil(km1 / (2.0 * cfg.kld_err) * x**3)
    n = np.clip(n, cfg.min_particles, cfg.max_particles)
    return np.where(k <= 1, cfg.max_particles, n)


def _compose(
    a: tuple[float, float, float], b: tuple[float, float, float]
) -> tuple[float, float, float]:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (
        a[0] + c * b[0] - s * b[1],
        a[1] + s * b[0] + c * b[1],
        float(angle_diff(a[2] + b[2], 0.0)),
    )


def _inverse(a: tuple[float, float, float]) -> tuple[float, float, float]:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-(c * a[0] + s * a[1]), s * a[0] - c * a[1], float(angle_diff(-a[2], 0.0)))


class Amcl:
    """The particle filter. Not thread-safe; one instance per robot."""

    def __init__(self, config: AmclParams, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._field: LikelihoodField | None = None
        self.floor_id = ""
        self.poses = np.zeros((0, 3))
        self.weights = np.zeros(0)
        self.w_slow = 0.0
        self.w_fast = 0.0
        self.updates = 0
        self._odom_ref: tuple[float, float, float] | None = (
            None  # odometry at the last filter update
        )
        self._odom_last: tuple[float, float, float] | None = None
        self._estimate_cache: tuple | None = None
        self._map_from_odom = (0.0, 0.0, 0.0)

    # -- map and initialisation -----------------------------------------------------------
    @property
    def has_map(self) -> bool:
        return self._field is not None

    @property
    def initialized(self) -> bool:
        return len(self.poses) > 0

    @property
    def field(self) -> LikelihoodField:
        if self._field is None:
            raise AmclError("no map: call set_map first")
        return self._field

    def set_map(
        self, grid: np.ndarray, resolution_m: float, origin_xy: tuple[float, float], floor_id: str
    ) -> None:
        """Use a new map: build its likelihood field and drop every particle (re-initialise
        next)."""
        grid = np.asarray(grid)
        if grid.ndim != 2:
            raise AmclError(f"map grid must be 2-D, got shape {grid.shape}")
        try:
            fld = LikelihoodField(grid, resolution_m, origin_xy, self.config.likelihood_max_dist_m)
        except ValueError as exc:
            raise AmclError(f"map for floor {floor_id!r} unusable: {exc}") from None
        if len(fld.free_cells) == 0:
            raise AmclError(f"map for floor {floor_id!r} has no free cell")
        self._field = fld
        self.floor_id = str(floor_id)
        self._clear()

    def _clear(self) -> None:
        self.poses = np.zeros((0, 3))
        self.weights = np.zeros(0)
        self.w_slow = self.w_fast = 0.0
        self._odom_ref = None
        self._odom_last = None
        self._estimate_cache = None
        self.nomotion_updates = 0

    def initialize(self, pose_xyyaw: tuple[float, float, float], cov3x3: np.ndarray) -> None:
        """Particles drawn from N(pose, cov) (AMCL's initial pose), max_particles of them."""
        self.field  # noqa: B018 (raises without a map)
        pose = np.asarray(pose_xyyaw, float).ravel()
        cov = np.asarray(cov3x3, float)
        if pose.shape != (3,) or not np.isfinite(pose).all():
            raise AmclError(
                f"initial pose must be 3 finite numbers (x, y, yaw), got {pose_xyyaw!r}"
            )
        if cov.shape != (3, 3) or not np.isfinite(cov).all():
            raise AmclError(
                f"initial covariance must be a finite 3x3 matrix, got shape {cov.shape}"
            )
        cov = (cov + cov.T) / 2
        w, v = np.linalg.eigh(cov)
        if w.min() < -1e-9:
            raise AmclError("initial covariance is not positive semi-definite")
        root = v * np.sqrt(np.clip(w, 0.0, None))
        n = self.config.max_particles
        poses = pose + self._rng.standard_normal((n, 3)) @ root.T
        poses[:, 2] = angle_diff(poses[:, 2], 0.0)
        self._clear()
        self.poses = poses
        self.weights = np.full(n, 1.0 / n)

    def request_nomotion_update(self, count: int = 1) -> None:
        """Run the next ``count`` scans' updates even without motion (ROS AMCL's
        ``request_nomotion_update``): a robot standing still after a re-initialisation (a floor
        switch) lets its cloud settle on what the laser sees instead of waiting to move."""
        self.nomotion_updates = max(int(count), 0)

    def initialize_global(self) -> None:
        """max_particles poses uniform over the map's free cells, yaw uniform (AMCL's global
        localization)."""
        self.field  # noqa: B018 (raises without a map)
        self._clear()
        n = self.config.max_particles
        self.poses = self._random_poses(n)
        self.weights = np.full(n, 1.0 / n)

    def _random_poses(self, n: int) -> np.ndarray:
        fld = self.field
        cells = fld.free_cells[self._rng.integers(0, len(fld.free_cells), n)]
        r, c = np.divmod(cells, fld.width)
        u = self._rng.random((n, 3))
        out = np.empty((n, 3))
        out[:, 0] = fld.origin_xy[0] + (c + u[:, 0]) * fld.resolution_m
        out[:, 1] = fld.origin_xy[1] + (r + u[:, 1]) * fld.resolution_m
        out[:, 2] = (u[:, 2] * 2.0 - 1.0) * math.pi
        return out

    # -- the filter -------------------------------------------------------------------------
    def update(
        self,
        odom_xyyaw: tuple[float, float, float],
        ranges: np.ndarray,
        angles: np.ndarray,
        laser_mount_xyyaw: tuple[float, float, float],
        range_max_m: float,
    ) -> bool:
        """Feed one scan with the odometry pose at its time. Returns True when a filter update
        ran."""
        if not self.initialized:
            raise AmclError(
                "filter not initialised: call initialize or initialize_global after set_map"
            )
        odom = tuple(float(v) for v in np.asarray(odom_xyyaw, float).ravel())
        if len(odom) != 3 or not all(math.isfinite(v) for v in odom):
            raise AmclError(f"odometry pose must be 3 finite numbers, got {odom_xyyaw!r}")
        if not (range_max_m > 0 and math.isfinite(range_max_m)):
            raise AmclError(f"range_max_m must be positive, got {range_max_m}")
        try:
            r, a = select_beams(ranges, angles, self.config.laser_max_beams, range_max_m)
        except ValueError as exc:
            raise AmclError(str(exc)) from None
        self._odom_last = odom
        cfg = self.config
        if self._odom_ref is not None:
            dd = math.hypot(odom[0] - self._odom_ref[0], odom[1] - self._odom_ref[1])
            da = abs(float(angle_diff(odom[2], self._odom_ref[2])))
            if dd < cfg.update_min_d_m and da < cfg.update_min_a_rad:
                if self.nomotion_updates <= 0:
                    return False
                self.nomotion_updates -= 1
            sample_motion_odometry(
                self.poses,
                self._odom_ref,
                odom,
                (cfg.alpha1, cfg.alpha2, cfg.alpha3, cfg.alpha4),
                self._rng,
            )
        self._odom_ref = odom
        self._sensor_update(r, a, laser_mount_xyyaw, range_max_m)
        self.updates += 1
        if self.updates % cfg.resample_interval == 0:
            self._resample()
        self._estimate_cache = None
        est = self._cluster_estimate()
        self._map_from_odom = _compose(est[0], _inverse(odom))
        return True

    def _sensor_update(
        self,
        ranges: np.ndarray,
        angles: np.ndarray,
        mount: tuple[float, float, float],
        range_max_m: float,
    ) -> None:
        cfg = self.config
        p = self.field.weights(
            self.poses, ranges, angles, mount, cfg.z_hit, cfg.z_rand, cfg.sigma_hit_m, range_max_m
        )
        w = self.weights * p
        total = float(w.sum())
        if not (total > 0 and math.isfinite(total)):
            self.weights = np.full(len(self.poses), 1.0 / len(self.poses))
            return
        self.weights = w / total
        w_avg = total  # prior weights sum to 1: the expected likelihood of this scan
        self.w_slow = (
            w_avg
            if self.w_slow == 0.0
            else self.w_slow + cfg.recovery_alpha_slow * (w_avg - self.w_slow)
        )
        self.w_fast = (
            w_avg
            if self.w_fast == 0.0
            else self.w_fast + cfg.recovery_alpha_fast * (w_avg - self.w_fast)
        )

    def _bin_keys(self, poses: np.ndarray) -> np.ndarray:
        cfg = self.config
        ix = np.floor(poses[:, 0] / cfg.bin_xy_m).astype(np.int64) + (1 << 20)
        iy = np.floor(poses[:, 1] / cfg.bin_xy_m).astype(np.int64) + (1 << 20)
        nyaw = max(1, round(2 * math.pi / cfg.bin_yaw_rad))
        ia = np.floor((poses[:, 2] + math.pi) / (2 * math.pi) * nyaw).astype(np.int64) % nyaw
        return (ix << 28) | (iy << 7) | ia

    def _resample(self) -> None:
        """Systematic resampling in random order, stopped by the KLD bound; random injection."""
        cfg = self.config
        rng = self._rng
        m = cfg.max_particles
        cdf = np.cumsum(self.weights)
        cdf /= cdf[-1]
        idx = np.searchsorted(cdf, (rng.random() + np.arange(m)) / m, side="right")
        np.minimum(idx, len(cdf) - 1, out=idx)
        rng.shuffle(idx)
        new = self.poses[idx]
        w_diff = 0.0 if self.w_slow <= 0 else max(0.0, 1.0 - self.w_fast / self.w_slow)
        if w_diff > 0.0:
            inject = rng.random(m) < w_diff
            if inject.any():
                new[inject] = self._random_poses(int(inject.sum()))
            if self.config.recovery_reset:
                self.w_slow = self.w_fast = 0.0  # Nav2's reset, against spiralling into randomness
        keys = self._bin_keys(new)
        _, first = np.unique(keys, return_index=True)
        is_first = np.zeros(m, bool)
        is_first[first] = True
        k = np.cumsum(is_first)
        counts = np.arange(1, m + 1)
        stop = np.flatnonzero(counts > kld_limit(k, cfg))
        n = int(stop[0]) + 1 if len(stop) else m
        n = max(n, cfg.min_particles)
        self.poses = new[:n].copy()
        self.weights = np.full(n, 1.0 / n)

    # -- estimate ---------------------------------------------------------------------------
    def _cluster_estimate(self) -> tuple[tuple[float, float, float], np.ndarray, bool]:
        """Heaviest cluster of 26-connected histogram bins: its mean pose and covariance."""
        if self._estimate_cache is not None:
            return self._estimate_cache
        poses, w = self.poses, self.weights
        keys = self._bin_keys(poses)
        uniq, inv = np.unique(keys, return_inverse=True)
        k = len(uniq)
        nyaw = max(1, round(2 * math.pi / self.config.bin_yaw_rad))
        ix, iy, ia = uniq >> 28, (uniq >> 7) & ((1 << 21) - 1), uniq & 127
        rows, cols = [], []
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for da in (-1, 0, 1):
                    if dx == dy == da == 0:
                        continue
                    nk = ((ix + dx) << 28) | ((iy + dy) << 7) | ((ia + da) % nyaw)
                    pos = np.searchsorted(uniq, nk)
                    pos = np.minimum(pos, k - 1)
                    hit = uniq[pos] == nk
                    rows.append(np.flatnonzero(hit))
                    cols.append(pos[hit])
        r = np.concatenate(rows)
        c = np.concatenate(cols)
        graph = coo_matrix((np.ones(len(r)), (r, c)), shape=(k, k))
        _, label_of_bin = connected_components(graph, directed=False)
        labels = label_of_bin[inv]
        cw = np.bincount(labels, weights=w)
        best = labels == int(np.argmax(cw))
        pw = w[best] / w[best].sum()
        p = poses[best]
        mx, my = float(pw @ p[:, 0]), float(pw @ p[:, 1])
        cs, sn = float(pw @ np.cos(p[:, 2])), float(pw @ np.sin(p[:, 2]))
        yaw = math.atan2(sn, cs)
        cov = np.zeros((3, 3))
        dxy = p[:, :2] - (mx, my)
        cov[:2, :2] = (dxy * pw[:, None]).T @ dxy
        cov[2, 2] = -2.0 * math.log(max(math.hypot(cs, sn), 1e-12))
        # AMCL's pf_update_converged: every particle near the mean of the whole set.
        all_mean = w @ poses[:, :2]
        d = np.abs(poses[:, :2] - all_mean)
        converged = bool((d <= self.config.converged_dist_m).all())
        self._estimate_cache = ((mx, my, yaw), cov, converged)
        return self._estimate_cache

    @property
    def estimate_odom(self) -> tuple[float, float, float] | None:
        """The odometry pose ``estimate`` is carried forward to (None before the first scan
        since the filter was initialised)."""
        return self._odom_last if self._odom_ref is not None else None

    def estimate(self) -> tuple[tuple[float, float, float], np.ndarray, int, bool]:
        """(pose (x, y, yaw), cov 3x3, particle count, converged), carried forward to the latest
        odometry."""
        if not self.initialized:
            raise AmclError("filter not initialised: no estimate")
        pose, cov, converged = self._cluster_estimate()
        if self._odom_ref is not None and self._odom_last is not None:
            pose = _compose(self._map_from_odom, self._odom_last)
        return pose, cov.copy(), len(self.poses), converged
