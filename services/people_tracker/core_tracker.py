"""Multi-sensor people tracking in the floor's map frame, after Linder et al. (ICRA 2016,
"On multi-modal people tracking from mobile platforms in very crowded and dynamic
environments": detection, fusion, tracking, filtering).

- Filtering of detections: a detection inside a wall of the static map (occupied cell) is
  dropped before it can make or feed a track.
- Fusion: camera and leg detections of the same instant are associated by Mahalanobis
  distance and global-nearest-neighbour assignment and merged by their information (inverse
  covariance) sum; each fused detection keeps the set of sensors that saw it.
- Tracking: one constant-velocity Kalman filter per person (filterpy ``KalmanFilter``; process
  noise from a white-noise acceleration, ``Q_discrete_white_noise``), gating by the squared
  Mahalanobis distance against a chi-square bound, GNN assignment
  (``scipy.optimize.linear_sum_assignment``) on the negative log-likelihood, tentative tracks
  confirmed after ``confirm_hits`` hits (``confirm_hits_near_structure`` for a lidar-only track
  born near mapped structure, until a camera hit), deleted when unseen for too long or too
  uncertain.
  No track is born within ``birth_exclusion_m`` of another, and of two tracks that stay closer
  than ``merge_m`` (two detections of one person: a lone leg and a leg pair) the younger goes.
  While a track coasts unseen its velocity decays (people stop; a track must not run away).
  A measurement older than the filter (camera frames come late) is applied with the track's
  motion over the lag compensated and its noise inflated accordingly.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter
from scipy.optimize import linear_sum_assignment

BIG = 1e9


@dataclass(frozen=True)
class Detection:
    """A person measurement in the map frame: position [m], 2x2 covariance [m^2]."""

    x: float
    y: float
    cov: np.ndarray
    sensors: tuple[str, ...]
    confidence: float
    stamp_ns: int


@dataclass(frozen=True)
class TrackerParams:
    accel_noise_mps2: float = 1.5  # std of the white-noise acceleration
    gate_chi2: float = 11.8  # 2 dof, 99.7 %
    init_velocity_std_mps: float = 1.0
    confirm_hits: int = 3
    confirm_hits_near_structure: int = (
        6  # lidar-only tracks born near mapped structure need this many hits
    )
    tentative_timeout_s: float = 0.6
    max_coast_s: float = 2.5  # confirmed track kept this long without a detection
    max_position_std_m: float = 1.2
    birth_min_confidence: float = 0.3
    fuse_gate_chi2: float = 9.2
    max_speed_mps: float = 2.5  # velocities are clipped to this (people walk)
    hit_gain: float = 0.5  # confidence += gain * det_conf * (1 - confidence) on a hit
    birth_exclusion_m: float = (
        0.45  # no new track this close to an existing one (bodies do not overlap)
    )
    merge_m: float = 0.4  # two tracks closer than this for merge_s are one person: the younger goes
    merge_s: float = 0.3
    coast_damp_after_s: float = 0.4  # unseen this long, the velocity decays ...
    coast_velocity_tau_s: float = 1.0  # ... with this time constant
    miss_decay_per_s: float = 0.6  # confidence *= this ** (seconds unseen inside sensor coverage)


@dataclass
class TrackState:
    id: int
    kf: KalmanFilter
    born_ns: int
    last_hit_ns: int
    hits: int = 1
    confirmed: bool = False
    confidence: float = 0.0
    sensors_seen: dict[str, int] = field(default_factory=dict)  # sensor -> last stamp
    close_since_ns: int | None = None  # since when another track is within merge_m
    near_structure: bool = False  # born near mapped structure: lidar alone must see it longer


def cv_matrices(dt_s: float, accel_noise_mps2: float) -> tuple[np.ndarray, np.ndarray]:
    """F and Q of the constant-velocity model, state (x, y, vx, vy)."""
    Fm = np.eye(4)
    Fm[0, 2] = Fm[1, 3] = dt_s
    q1 = Q_discrete_white_noise(2, dt=max(dt_s, 1e-6), var=accel_noise_mps2**2)
    Q = np.zeros((4, 4))
    Q[np.ix_([0, 2], [0, 2])] = q1
    Q[np.ix_([1, 3], [1, 3])] = q1
    return Fm, Q


def fuse_detections(a: list[Detection], b: list[Detection], gate_chi2: float) -> list[Detection]:
    """Merge two sensors' detections of one instant: GNN on Mahalanobis distance, information
    sum."""
    if not a or not b:
        return list(a) + list(b)
    za = np.array([[d.x, d.y] for d in a])
    zb = np.array([[d.x, d.y] for d in b])
    S = np.array([d.cov for d in a])[:, None] + np.array([d.cov for d in b])[None]
    diff = za[:, None] - zb[None]
    m2 = np.einsum("ijk,ijkl,ijl->ij", diff, np.linalg.inv(S), diff)
    cost = np.where(m2 <= gate_chi2, m2, BIG)
    rows, cols = linear_sum_assignment(cost)
    out, used_a, used_b = [], set(), set()
    for i, j in zip(rows, cols, strict=True):
        if cost[i, j] >= BIG:
            continue
        ia, ib = np.linalg.inv(a[i].cov), np.linalg.inv(b[j].cov)
        P = np.linalg.inv(ia + ib)
        z = P @ (ia @ za[i] + ib @ zb[j])
        conf = 1 - (1 - a[i].confidence) * (1 - b[j].confidence)
        sensors = tuple(sorted(set(a[i].sensors) | set(b[j].sensors)))
        out.append(
            Detection(float(z[0]), float(z[1]), P, sensors, conf, max(a[i].stamp_ns, b[j].stamp_ns))
        )
        used_a.add(i)
        used_b.add(j)
    out += [d for k, d in enumerate(a) if k not in used_a]
    out += [d for k, d in enumerate(b) if k not in used_b]
    return out


class PeopleTracker:
    """GNN multi-target tracker of people. Time comes in as stamps; no clock is read."""

    def __init__(
        self,
        params: TrackerParams | None = None,
        in_wall: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        self.p = params or TrackerParams()
        self.in_wall = in_wall
        self.no_birth: Callable[[np.ndarray], np.ndarray] | None = None
        self.near_structure: Callable[[np.ndarray], np.ndarray] | None = None
        self.tracks: list[TrackState] = []
        self.t_ns: int | None = None
        self._last_update_ns: int | None = None
        self._next_id = 1
        self.dropped_in_wall = 0
        self.late_updates = 0

    def set_static_map(self, in_wall: Callable[[np.ndarray], np.ndarray] | None) -> None:
        """``in_wall(xy (N, 2)) -> bool (N,)``: True where a point is inside a wall."""
        self.in_wall = in_wall

    def set_no_birth(self, no_birth: Callable[[np.ndarray], np.ndarray] | None) -> None:
        """``no_birth(xy (N, 2)) -> bool (N,)``: where detections may feed tracks but never start
        one (elevator door lines: panel edges and jambs look like legs; people crossing there are
        already tracked from either side)."""
        self.no_birth = no_birth

    def set_near_structure(self, near: Callable[[np.ndarray], np.ndarray] | None) -> None:
        """``near(xy (N, 2)) -> bool (N,)``: close to mapped structure (walls, furniture, doors).
        A track born there from the lidar alone needs ``confirm_hits_near_structure`` hits
        (corners, jambs and panel edges are the leg detector's false positives; a camera hit is
        independent evidence)."""
        self.near_structure = near

    def reset(self) -> None:
        """Forget every track (e.g. the robot changed floors)."""
        self.tracks.clear()
        self.t_ns = None
        self._last_update_ns = None

    # -- one cycle ---------------------------------------------------------------------------------
    def filter_static(self, dets: list[Detection]) -> list[Detection]:
        if not dets or self.in_wall is None:
            return dets
        bad = self.in_wall(np.array([[d.x, d.y] for d in dets]))
        self.dropped_in_wall += int(np.count_nonzero(bad))
        return [d for d, b in zip(dets, bad, strict=True) if not b]

    def predict(self, stamp_ns: int) -> None:
        """Advance every filter to ``stamp_ns`` (no-op for a stamp in the past)."""
        if self.t_ns is not None and stamp_ns > self.t_ns:
            dt = (stamp_ns - self.t_ns) * 1e-9
            Fm, Q = cv_matrices(dt, self.p.accel_noise_mps2)
            damp = math.exp(-dt / self.p.coast_velocity_tau_s)
            for t in self.tracks:
                t.kf.predict(F=Fm, Q=Q)
                if (stamp_ns - t.last_hit_ns) * 1e-9 > self.p.coast_damp_after_s:
                    t.kf.x[2:] *= damp  # an unseen person more likely stopped than walked on
        if self.t_ns is None or stamp_ns > self.t_ns:
            self.t_ns = stamp_ns

    def update(
        self,
        dets: list[Detection],
        stamp_ns: int,
        coverage: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> list[TrackState]:
        """Predict to ``stamp_ns``, associate ``dets`` (all of that stamp), update, birth, delete.

        ``coverage(xy) -> bool`` says which tracks the sensors could have seen (their confidence
        decays on a miss only there). Returns the confirmed tracks.
        """
        dets = self.filter_static(dets)
        lag_s = 0.0
        if self.t_ns is not None and stamp_ns < self.t_ns:
            lag_s = (self.t_ns - stamp_ns) * 1e-9
            self.late_updates += 1
        self.predict(stamp_ns)
        now = self.t_ns if self.t_ns is not None else stamp_ns
        step_s = (
            0.0 if self._last_update_ns is None else max(0.0, (now - self._last_update_ns) * 1e-9)
        )
        self._last_update_ns = now
        matched_t, matched_d = self._associate(dets, lag_s)
        for ti, di in zip(matched_t, matched_d, strict=True):
            self._hit(self.tracks[ti], dets[di], lag_s)
        seen = set(matched_t)
        unmatched = [t for k, t in enumerate(self.tracks) if k not in seen]
        if unmatched and coverage is not None:
            vis = coverage(np.array([t.kf.x[:2] for t in unmatched]))
            for t, v in zip(unmatched, vis, strict=True):
                if v:
                    t.confidence *= self.p.miss_decay_per_s**step_s
        used = set(matched_d)
        cand = [
            d
            for k, d in enumerate(dets)
            if k not in used and d.confidence >= self.p.birth_min_confidence and lag_s == 0.0
        ]
        if cand and self.no_birth is not None:
            banned = self.no_birth(np.array([[d.x, d.y] for d in cand]))
            cand = [d for d, b in zip(cand, banned, strict=True) if not b]
        near = (
            self.near_structure(np.array([[d.x, d.y] for d in cand]))
            if cand and self.near_structure is not None
            else None
        )
        for k, d in enumerate(cand):
            if not self._near_track(d):
                self._birth(d, now, bool(near[k]) if near is not None else False)
        self._merge(now)
        self._prune(now)
        return self.confirmed()

    def confirmed(self) -> list[TrackState]:
        return [t for t in self.tracks if t.confirmed]

    # -- internals ---------------------------------------------------------------------------------
    def _lagged(self, lag_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Track positions and position covariances as they were ``lag_s`` ago (approximation)."""
        X = np.array([t.kf.x for t in self.tracks])
        P = np.array([t.kf.P for t in self.tracks])
        pos = X[:, :2] - X[:, 2:] * lag_s
        Ppos = P[:, :2, :2] + (lag_s**2) * P[:, 2:, 2:]
        return pos, Ppos

    def _associate(self, dets: list[Detection], lag_s: float) -> tuple[list[int], list[int]]:
        if not self.tracks or not dets:
            return [], []
        pos, Ppos = self._lagged(lag_s)
        Z = np.array([[d.x, d.y] for d in dets])
        R = np.array([d.cov for d in dets])
        S = Ppos[:, None] + R[None]  # (T, D, 2, 2)
        a, b, c = S[..., 0, 0], S[..., 0, 1], S[..., 1, 1]
        det = a * c - b * b
        dx = Z[None, :, 0] - pos[:, None, 0]
        dy = Z[None, :, 1] - pos[:, None, 1]
        m2 = (c * dx * dx - 2 * b * dx * dy + a * dy * dy) / det
        cost = np.where(m2 <= self.p.gate_chi2, m2 + np.log(det), BIG)
        rows, cols = linear_sum_assignment(cost)
        keep = cost[rows, cols] < BIG
        return list(rows[keep]), list(cols[keep])

    def _hit(self, t: TrackState, d: Detection, lag_s: float) -> None:
        z = np.array([d.x, d.y])
        R = d.cov
        if lag_s > 0:  # bring a late measurement forward along the track's velocity
            z = z + t.kf.x[2:] * lag_s
            R = R + (lag_s**2) * t.kf.P[2:, 2:]
        t.kf.update(z, R=R)
        sp = math.hypot(t.kf.x[2], t.kf.x[3])
        if sp > self.p.max_speed_mps:
            t.kf.x[2:] *= self.p.max_speed_mps / sp
        t.hits += 1
        t.last_hit_ns = max(t.last_hit_ns, d.stamp_ns)
        t.confidence += self.p.hit_gain * d.confidence * (1 - t.confidence)
        for s in d.sensors:
            t.sensors_seen[s] = max(t.sensors_seen.get(s, 0), d.stamp_ns)
        need = self.p.confirm_hits
        if t.near_structure and "camera" not in t.sensors_seen:
            need = max(need, self.p.confirm_hits_near_structure)
        if t.hits >= need:
            t.confirmed = True

    def _birth(self, d: Detection, now_ns: int, near_structure: bool = False) -> None:
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.x = np.array([d.x, d.y, 0.0, 0.0])
        kf.P = np.zeros((4, 4))
        kf.P[:2, :2] = d.cov
        kf.P[2, 2] = kf.P[3, 3] = self.p.init_velocity_std_mps**2
        kf.H = np.eye(2, 4)
        t = TrackState(
            self._next_id,
            kf,
            now_ns,
            d.stamp_ns,
            1,
            False,
            self.p.hit_gain * d.confidence,
            {s: d.stamp_ns for s in d.sensors},
            near_structure=near_structure,
        )
        lidar_only = "camera" not in t.sensors_seen
        t.confirmed = 1 >= (
            max(self.p.confirm_hits, self.p.confirm_hits_near_structure)
            if near_structure and lidar_only
            else self.p.confirm_hits
        )
        self._next_id += 1
        self.tracks.append(t)

    def _near_track(self, d: Detection) -> bool:
        return any(
            math.hypot(t.kf.x[0] - d.x, t.kf.x[1] - d.y) < self.p.birth_exclusion_m
            for t in self.tracks
        )

    def _merge(self, now_ns: int) -> None:
        """Delete the younger of two tracks that have stayed within ``merge_m`` for ``merge_s``."""
        n = len(self.tracks)
        if n < 2:
            return
        xy = np.array([t.kf.x[:2] for t in self.tracks])
        d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        drop: set[int] = set()
        for i in range(n):
            ti = self.tracks[i]
            close = False
            for j in range(n):
                if j != i and d[i, j] < self.p.merge_m:
                    close = True
                    tj = self.tracks[j]
                    if j not in drop and (tj.born_ns, -tj.hits) < (
                        ti.born_ns,
                        -ti.hits,
                    ):  # tj older: ti is the duplicate
                        if (
                            ti.close_since_ns is not None
                            and (now_ns - ti.close_since_ns) * 1e-9 >= self.p.merge_s
                        ):
                            drop.add(i)
            if close:
                if ti.close_since_ns is None:
                    ti.close_since_ns = now_ns
            else:
                ti.close_since_ns = None
        if drop:
            self.tracks = [t for k, t in enumerate(self.tracks) if k not in drop]

    def _prune(self, now_ns: int) -> None:
        keep = []
        for t in self.tracks:
            unseen_s = (now_ns - t.last_hit_ns) * 1e-9
            std = math.sqrt(max(t.kf.P[0, 0], t.kf.P[1, 1]))
            limit = self.p.max_coast_s if t.confirmed else self.p.tentative_timeout_s
            if unseen_s <= limit and std <= self.p.max_position_std_m:
                keep.append(t)
        self.tracks = keep


def sensor_covariance(
    range_m: float, bearing_rad: float, along_std_m: float, across_std_m: float
) -> np.ndarray:
    """2x2 covariance with ``along_std_m`` along the sensor's line of sight and ``across_std_m``
    across."""
    c, s = math.cos(bearing_rad), math.sin(bearing_rad)
    Rm = np.array([[c, -s], [s, c]])
    return Rm @ np.diag([along_std_m**2, across_std_m**2]) @ Rm.T


def camera_noise(
    range_m: float,
    bearing_rad: float,
    base_std_m: float = 0.08,
    quad_coeff: float = 0.01,
    across_per_m: float = 0.015,
) -> np.ndarray:
    """RGBD person noise: depth error grows with range squared (structured light / stereo),
    lateral error with range (box centre jitter)."""
    along = base_std_m + quad_coeff * range_m**2
    across = base_std_m + across_per_m * range_m
    return sensor_covariance(range_m, bearing_rad, along, across)


def legs_noise(
    range_m: float,
    bearing_rad: float,
    n_legs: int,
    std_pair_m: float = 0.08,
    std_lone_m: float = 0.15,
) -> np.ndarray:
    """Leg detections: isotropic; a lone leg is further from the body centre."""
    s = std_pair_m if n_legs >= 2 else std_lone_m
    return np.diag([s * s, s * s])
