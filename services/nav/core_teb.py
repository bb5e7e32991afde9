"""Local planner: a timed elastic band (Rösmann, Feiten, Wösch, Hoffmann, Bertram, "Trajectory
modification considering dynamic constraints of autonomous robots", ROBOTIK 2012; and
"Efficient trajectory optimization using a sparse model", ECMR 2013).

The band is a sequence of n poses s_i = (x, y, theta) and n - 1 time intervals dT_i. The first
pose is the robot, the last the local goal (a point of the global path); the poses between and
every dT are optimised together as a sparse nonlinear least-squares problem (scipy
``least_squares`` with the edges' analytic Jacobian, ``core_teb_jacobian``, or finite differences
over the hyper-graph of TEB's edges; bounds keep dT > 0), warm-started from the previous cycle's
band. The edges (residuals, each weighted):

- time optimality:       dT_i
- velocity limits:        v_i = +-|s_{i+1} - s_i| / dT_i in [-v_back, v_max], |w_i| <= w_max
- acceleration limits:    (v_{i+1} - v_i) / ((dT_i + dT_{i+1}) / 2), from the robot's velocity
- non-holonomic kinematics: (cos th_i + cos th_{i+1}) dy - (sin th_i + sin th_{i+1}) dx = 0
- forward drive preference
- obstacles:              distance from the local costmap's lethal cells >= min_obstacle_dist
- people:                 distance from each person's constant-velocity prediction at the pose's
                          time >= min_people_dist (TEB's dynamic obstacles)
- path following:         distance to the global path (TEB's via-points)

After each optimisation the band is resized (a pose inserted where dT > dt_ref + hysteresis,
removed where dT < dt_ref - hysteresis). The command is the first segment's (v, w).
Pure: no clock, no bus.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from scipy import sparse
from scipy.optimize import least_squares

from services.nav.core_teb_jacobian import band_jacobian
from shared.distance_field import DistanceField
from shared.geometry import segment_offsets, wrap_angle


@dataclass(frozen=True)
class TebParams:
    v_max_mps: float = 0.6
    v_back_max_mps: float = 0.15
    w_max_rps: float = 1.0
    acc_lim_mps2: float = 0.5
    acc_lim_w_rps2: float = 1.5
    dt_ref_s: float = 0.3
    dt_hysteresis_s: float = 0.1
    min_poses: int = 5
    max_poses: int = 25
    min_obstacle_dist_m: float = 0.35
    inflation_dist_m: float = 0.6
    min_people_dist_m: float = 0.9
    max_iterations: int = 6
    lsmr_maxiter: int = 40
    w_time: float = 1.0
    w_velocity: float = 10.0
    w_acceleration: float = 2.0
    w_kinematics: float = 100.0
    w_forward: float = 3.0
    w_obstacle: float = 50.0
    w_inflation: float = 3.0
    w_people: float = 30.0
    w_path: float = 3.0
    max_people: int = 6
    # Footprint for the obstacle edges as TEB's circles model: circles of ``circle_radius_m`` at
    # these offsets along the heading; the distances above are then clearances of the circles' rims.
    circle_offsets_m: tuple[float, ...] = (0.0,)
    circle_radius_m: float = 0.0
    jacobian: Literal["analytic", "numeric"] = "analytic"  # numeric: finite differences


@dataclass(frozen=True)
class TebResult:
    v_mps: float
    w_rps: float
    poses: np.ndarray  # (n, 3)
    dts: np.ndarray  # (n - 1,)
    feasible: bool  # the first ``check_horizon`` poses are collision free
    min_obstacle_m: float  # their clearance (footprint points, or centre without a footprint)
    cost: float
    nfev: int


def footprint_points(length_m: float, width_m: float, step_m: float = 0.05) -> np.ndarray:
    """(K, 2) points along the edges of a rectangular footprint centred on the base, one per map
    cell (5 cm): at 10 cm a wall's corner could reach between two points before either saw it."""
    hl, hw = length_m / 2, width_m / 2
    xs = np.linspace(-hl, hl, max(int(round(length_m / step_m)) + 1, 2))
    ys = np.linspace(-hw, hw, max(int(round(width_m / step_m)) + 1, 2))
    return np.vstack(
        [
            np.column_stack([xs, np.full_like(xs, -hw)]),
            np.column_stack([xs, np.full_like(xs, hw)]),
            np.column_stack([np.full_like(ys, -hl), ys]),
            np.column_stack([np.full_like(ys, hl), ys]),
        ]
    )


def footprint_clearance(field: DistanceField, poses: np.ndarray, footprint: np.ndarray) -> float:
    """Smallest obstacle distance of any footprint point over the (N, 3) poses."""
    return float(field.at(_placed(poses, footprint)).min())


def footprint_depths(field: DistanceField, poses: np.ndarray, footprint: np.ndarray) -> np.ndarray:
    """(N, K): how deep each footprint point lies inside an obstacle [m] at each (N, 3) pose."""
    P = np.asarray(poses, float).reshape(-1, 3)
    return field.depth_at(_placed(P, footprint)).reshape(len(P), len(footprint))


def _placed(poses: np.ndarray, footprint: np.ndarray) -> np.ndarray:
    """(N * K, 2) map points of the (K, 2) footprint at each of the (N, 3) poses."""
    P = np.asarray(poses, float).reshape(-1, 3)
    c, s = np.cos(P[:, 2]), np.sin(P[:, 2])
    x = P[:, None, 0] + c[:, None] * footprint[None, :, 0] - s[:, None] * footprint[None, :, 1]
    y = P[:, None, 1] + s[:, None] * footprint[None, :, 0] + c[:, None] * footprint[None, :, 1]
    return np.column_stack([x.ravel(), y.ravel()])


def _penalty(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return np.maximum(x - hi, 0.0) + np.maximum(lo - x, 0.0)


def _segment_distance(p: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance from each point of (N, 2) ``p`` to the polyline (M, 2) ``path``."""
    d = segment_offsets(p, path)
    return np.hypot(d[:, 0], d[:, 1])


class TimedElasticBand:
    def __init__(self, cfg: TebParams) -> None:
        self.cfg = cfg
        self.poses: np.ndarray | None = None
        self.dts: np.ndarray | None = None
        self.last_problem = None

    def reset(self) -> None:
        self.poses = None
        self.dts = None

    # -- band initialisation and warm start ------------------------------------------------------
    def _init_band(
        self, start: np.ndarray, goal: np.ndarray, path_xy: np.ndarray, v_max: float
    ) -> None:
        # follow the path from its point nearest the robot
        k = int(np.argmin(np.hypot(*(path_xy - start[:2]).T)))
        pts = np.vstack([start[:2], path_xy[k + 1 :], goal[:2]])
        seg = np.hypot(*np.diff(pts, axis=0).T)
        along = np.concatenate([[0.0], np.cumsum(seg)])
        total = along[-1]
        step = max(v_max * self.cfg.dt_ref_s, 0.05)
        n = int(np.clip(math.ceil(total / step) + 1, self.cfg.min_poses, self.cfg.max_poses))
        s = np.linspace(0.0, total, n)
        x = np.interp(s, along, pts[:, 0])
        y = np.interp(s, along, pts[:, 1])
        yaw = np.empty(n)
        d = np.diff(np.column_stack([x, y]), axis=0)
        yaw[:-1] = np.arctan2(d[:, 1], d[:, 0])
        yaw[0], yaw[-1] = start[2], goal[2]
        self.poses = np.column_stack([x, y, yaw])
        self.dts = np.full(n - 1, max(total / max(n - 1, 1) / max(v_max, 1e-3), 0.05))

    def _warm_start(
        self, start: np.ndarray, goal: np.ndarray, path_xy: np.ndarray, v_max: float
    ) -> None:
        P, dts = self.poses, self.dts
        if (
            P is None
            or dts is None
            or np.hypot(*(P[-1, :2] - goal[:2])) > 1.0
            or np.min(np.hypot(*(P[:, :2] - start[:2]).T)) > 0.5
        ):
            self._init_band(start, goal, path_xy, v_max)
            return
        k = int(np.argmin(np.hypot(*(P[:-1, :2] - start[:2]).T)))
        P = P[k:].copy()
        dts = dts[k:].copy()
        P[0] = start
        P[-1] = goal
        if len(P) < self.cfg.min_poses:
            self._init_band(start, goal, path_xy, v_max)
            return
        self.poses, self.dts = P, dts

    def _resize(self) -> None:
        """TEB's autoResize: split intervals above dt_ref + hysteresis, merge those below
        dt_ref - hysteresis."""
        c = self.cfg
        P = [p.copy() for p in self.poses]
        T = list(self.dts)
        i = 0
        while i < len(T):
            if T[i] > c.dt_ref_s + c.dt_hysteresis_s and len(P) < c.max_poses:
                mid = P[i].copy()
                mid[:2] = (P[i][:2] + P[i + 1][:2]) / 2
                mid[2] = P[i][2] + float(wrap_angle(P[i + 1][2] - P[i][2])) / 2
                P.insert(i + 1, mid)
                T[i : i + 1] = [T[i] / 2, T[i] / 2]
                i += 2
            elif T[i] < c.dt_ref_s - c.dt_hysteresis_s and len(P) > c.min_poses and i < len(T) - 1:
                del P[i + 1]
                T[i : i + 2] = [T[i] + T[i + 1]]
            else:
                i += 1
        self.poses, self.dts = np.array(P), np.maximum(np.array(T), 0.02)

    # -- the optimisation ------------------------------------------------------------------------
    def _sparsity(self, n: int, n_people: int) -> sparse.csr_matrix:
        m_int = n - 2

        def cols_pose(i: int) -> list[int]:
            return [] if i <= 0 or i >= n - 1 else [3 * (i - 1), 3 * (i - 1) + 1, 3 * (i - 1) + 2]

        def col_dt(j: int) -> int:
            return 3 * m_int + j

        rows: list[list[int]] = []
        for j in range(n - 1):  # time
            rows.append([col_dt(j)])
        for j in range(n - 1):  # v, w
            rows.append(cols_pose(j) + cols_pose(j + 1) + [col_dt(j)])
            rows.append(cols_pose(j) + cols_pose(j + 1) + [col_dt(j)])
        for j in range(n - 1):  # acceleration (linear, angular)
            c = cols_pose(j) + cols_pose(j + 1) + [col_dt(j)]
            if j > 0:
                c += cols_pose(j - 1) + [col_dt(j - 1)]
            rows.append(c)
            rows.append(c)
        for j in range(n - 1):  # kinematics, forward
            rows.append(cols_pose(j) + cols_pose(j + 1))
            rows.append(cols_pose(j) + cols_pose(j + 1))
        for i in range(1, n - 1):  # obstacle and inflation per footprint circle, path
            rows += [cols_pose(i)] * (2 * len(self.cfg.circle_offsets_m) + 1)
        for _ in range(n_people):
            for i in range(1, n - 1):
                rows.append(cols_pose(i))
        r = [k for k, cs in enumerate(rows) for _ in cs]
        c = [x for cs in rows for x in cs]
        return sparse.csr_matrix((np.ones(len(r)), (r, c)), shape=(len(rows), 3 * m_int + n - 1))

    def step(
        self,
        start_xyyaw,
        start_vel,
        goal_xyyaw,
        path_xy: np.ndarray,
        field: DistanceField,
        people: np.ndarray,
        v_max: float | None = None,
        robot_radius_m: float = 0.25,
        check_horizon: int = 6,
        footprint: np.ndarray | None = None,
        footprint_margin_m: float = 0.02,
    ) -> TebResult:
        """One planning cycle from the robot pose and velocity (v, w) to the local goal along
        ``path_xy``.

        Feasibility looks at the first ``check_horizon`` poses: with ``footprint`` ((K, 2) outline
        points in the base frame) every point must keep ``footprint_margin_m`` from obstacle cells,
        else the centre must keep ``robot_radius_m``."""
        c = self.cfg
        vmax = c.v_max_mps if v_max is None else max(min(v_max, c.v_max_mps), 0.05)
        start = np.asarray(start_xyyaw, float)
        goal = np.asarray(goal_xyyaw, float)
        path_xy = np.asarray(path_xy, float).reshape(-1, 2)
        if len(path_xy) == 0:
            path_xy = goal[None, :2]
        self._warm_start(start, goal, path_xy, vmax)
        P, dts = self.poses, self.dts
        n = len(P)
        ppl = nearest_people(people, start, c.max_people)
        problem = _BandProblem(
            cfg=c,
            sw={k: math.sqrt(getattr(c, k)) for k in _WEIGHTS},
            n=n,
            start=start,
            goal=goal,
            path_xy=path_xy,
            field=field,
            people=ppl,
            t_fixed=np.concatenate([[0.0], np.cumsum(dts)])[1:-1],
            v0=float(start_vel[0]),
            w0=float(start_vel[1]),
            vmax=vmax,
        )
        m = n - 2
        z0 = np.concatenate([P[1:-1].ravel(), dts])
        lo = np.concatenate([np.full(3 * m, -np.inf), np.full(n - 1, 0.02)])
        hi = np.concatenate([np.full(3 * m, np.inf), np.full(n - 1, 2.0)])
        z0 = np.clip(z0, lo + 1e-9, hi - 1e-9)
        sparsity = self._sparsity(n, len(ppl))
        # kept for inspection (tests check both Jacobians against finite differences)
        self.last_problem = (problem.residuals, z0, sparsity, problem.jacobian)
        numeric = c.jacobian == "numeric"
        sol = least_squares(
            problem.residuals,
            z0,
            jac="2-point" if numeric else problem.jacobian,
            jac_sparsity=sparsity if numeric else None,
            bounds=(lo, hi),
            method="trf",
            max_nfev=c.max_iterations,
            x_scale=1.0,
            xtol=1e-4,
            ftol=1e-4,
            tr_options={"maxiter": self.cfg.lsmr_maxiter},
        )
        Q, T = problem.unpack(sol.x)
        Q[:, 2] = wrap_angle(Q[:, 2])
        self.poses, self.dts = Q, T.copy()
        v, w = band_command(Q, T, c, vmax)
        feasible, min_obs = band_feasibility(
            field, Q[: min(check_horizon, n)], robot_radius_m, footprint, footprint_margin_m
        )
        result = TebResult(
            v, w, Q.copy(), T.copy(), feasible, min_obs, float(sol.cost), int(sol.nfev)
        )
        self._resize()
        return result


_WEIGHTS = (
    "w_time",
    "w_velocity",
    "w_acceleration",
    "w_kinematics",
    "w_forward",
    "w_obstacle",
    "w_inflation",
    "w_people",
    "w_path",
)


def nearest_people(people: np.ndarray, start: np.ndarray, max_people: int) -> np.ndarray:
    """The (K, 4) people rows (x, y, vx, vy), only the ``max_people`` nearest ``start`` kept."""
    ppl = np.asarray(people, float).reshape(-1, 4)
    if len(ppl) > max_people:
        order = np.argsort(np.hypot(*(ppl[:, :2] - start[:2]).T))
        ppl = ppl[order[:max_people]]
    return ppl


@dataclass(frozen=True)
class _BandProblem:
    """The least-squares problem of one cycle: the band's inner poses and every dT as ``z``."""

    cfg: TebParams
    sw: dict[str, float]  # square roots of the edge weights
    n: int  # poses in the band
    start: np.ndarray
    goal: np.ndarray
    path_xy: np.ndarray
    field: DistanceField
    people: np.ndarray  # (K, 4) x, y, vx, vy
    t_fixed: np.ndarray  # the inner poses' times for the people prediction
    v0: float
    w0: float
    vmax: float

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = self.n - 2
        Q = np.empty((self.n, 3))
        Q[0], Q[-1] = self.start, self.goal
        Q[1:-1] = z[: 3 * m].reshape(m, 3)
        return Q, z[3 * m :]

    def jacobian(self, z: np.ndarray) -> sparse.csr_matrix:
        return band_jacobian(self, z)

    def residuals(self, z: np.ndarray) -> np.ndarray:
        c, sw = self.cfg, self.sw
        Q, T = self.unpack(z)
        d = np.diff(Q[:, :2], axis=0)
        cth, sth = np.cos(Q[:, 2]), np.sin(Q[:, 2])
        proj = cth[:-1] * d[:, 0] + sth[:-1] * d[:, 1]
        inner = Q[1:-1, :2]
        parts = [sw["w_time"] * T, *self._motion_edges(Q, T, d, proj)]
        kin = (cth[:-1] + cth[1:]) * d[:, 1] - (sth[:-1] + sth[1:]) * d[:, 0]
        parts.append(
            np.ravel(
                np.column_stack(
                    [sw["w_kinematics"] * kin, sw["w_forward"] * np.maximum(-proj, 0.0)]
                )
            )
        )
        dobs = self._circle_clearance(Q)
        parts.append(
            np.ravel(
                np.column_stack(
                    [
                        sw["w_obstacle"] * np.maximum(c.min_obstacle_dist_m - dobs, 0.0),
                        sw["w_inflation"] * np.maximum(c.inflation_dist_m - dobs, 0.0),
                        sw["w_path"] * _segment_distance(inner, self.path_xy)[:, None],
                    ]
                )
            )
        )
        for px, py, pvx, pvy in self.people:
            qx, qy = px + pvx * self.t_fixed, py + pvy * self.t_fixed
            dp = np.hypot(inner[:, 0] - qx, inner[:, 1] - qy)
            parts.append(sw["w_people"] * np.maximum(c.min_people_dist_m - dp, 0.0))
        return np.concatenate(parts)

    def _motion_edges(
        self, Q: np.ndarray, T: np.ndarray, d: np.ndarray, proj: np.ndarray
    ) -> list[np.ndarray]:
        """The velocity and acceleration edges, each (v, w) pair interleaved."""
        c, sw = self.cfg, self.sw
        dist = np.hypot(d[:, 0], d[:, 1])
        v = np.where(proj >= 0, dist, -dist) / T
        w = wrap_angle(np.diff(Q[:, 2])) / T
        vv = np.concatenate([[self.v0], v])
        ww = np.concatenate([[self.w0], w])
        tt = np.concatenate([[T[0]], T])
        half = 0.5 * (tt[:-1] + tt[1:])
        acc = np.diff(vv) / half
        accw = np.diff(ww) / half
        return [
            np.ravel(
                np.column_stack(
                    [
                        sw["w_velocity"] * _penalty(v, -c.v_back_max_mps, self.vmax),
                        sw["w_velocity"] * _penalty(w, -c.w_max_rps, c.w_max_rps),
                    ]
                )
            ),
            np.ravel(
                np.column_stack(
                    [
                        sw["w_acceleration"] * _penalty(acc, -c.acc_lim_mps2, c.acc_lim_mps2),
                        sw["w_acceleration"] * _penalty(accw, -c.acc_lim_w_rps2, c.acc_lim_w_rps2),
                    ]
                )
            ),
        ]

    def _circle_clearance(self, Q: np.ndarray) -> np.ndarray:
        """(n - 2, circles) clearance of each footprint circle's rim at the inner poses."""
        inner = Q[1:-1, :2]
        ci, si = np.cos(Q[1:-1, 2]), np.sin(Q[1:-1, 2])
        offsets = tuple(self.cfg.circle_offsets_m) or (0.0,)
        centres = [
            self.field.at(np.column_stack([inner[:, 0] + o * ci, inner[:, 1] + o * si]))
            for o in offsets
        ]
        return np.column_stack(centres) - self.cfg.circle_radius_m


def band_command(Q: np.ndarray, T: np.ndarray, cfg: TebParams, vmax: float) -> tuple[float, float]:
    """The (v, w) command of an optimised band, within the velocity limits."""
    k = 2 if len(Q) > 3 else 1  # the command averages the first two intervals (less jitter)
    d = np.diff(Q[: k + 1, :2], axis=0)
    proj = np.cos(Q[:k, 2]) * d[:, 0] + np.sin(Q[:k, 2]) * d[:, 1]
    v = float(np.sum(np.where(proj >= 0, 1.0, -1.0) * np.hypot(d[:, 0], d[:, 1])) / np.sum(T[:k]))
    w = float(np.sum(wrap_angle(np.diff(Q[: k + 1, 2]))) / np.sum(T[:k]))
    v = float(np.clip(v, -cfg.v_back_max_mps, vmax))
    w = float(np.clip(w, -cfg.w_max_rps, cfg.w_max_rps))
    return v, w


def band_feasibility(
    field: DistanceField,
    head: np.ndarray,
    robot_radius_m: float,
    footprint: np.ndarray | None,
    footprint_margin_m: float,
) -> tuple[bool, float]:
    """(feasible, clearance) of the band's first poses ``head``, and of poses between them where
    they lie apart (TEB's interpolation: a band may put one pose before a wall and the next one
    behind it)."""
    head = _densify(np.asarray(head, float).reshape(-1, 3))
    if footprint is None:
        min_obs = float(field.at(head[:, :2]).min())
        return min_obs >= robot_radius_m, min_obs
    # TEB's isTrajectoryFeasible with the polygon footprint: every outline point clear
    min_obs = footprint_clearance(field, head, footprint)
    # In a tight spot (a door barely wider than the robot) a plan that does not bring the
    # footprint closer than it already is stays allowed, so the robot can drive out of it.
    now_obs = footprint_clearance(field, head[:1], footprint)
    return min_obs >= min(footprint_margin_m, now_obs - 0.005), min_obs


def _densify(poses: np.ndarray, step_m: float = 0.05) -> np.ndarray:
    """``poses`` with poses added every ``step_m`` (at most) along each segment."""
    if len(poses) < 2:
        return poses
    d = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    dyaw = wrap_angle(np.diff(poses[:, 2]))
    out = [poses[:1]]
    for i, k in enumerate(np.maximum(np.ceil(d / step_m).astype(int), 1)):
        t = (np.arange(1, k + 1) / k)[:, None]
        seg = poses[i] + t * np.array([*(poses[i + 1, :2] - poses[i, :2]), dyaw[i]])
        out.append(seg)
    return np.vstack(out)


def limit_command(
    v: float,
    w: float,
    v_prev: float,
    w_prev: float,
    cfg: TebParams,
    period_s: float,
    v_max: float | None = None,
) -> tuple[float, float]:
    """Clip (v, w) to the velocity limits and to what the acceleration limits allow in one
    period."""
    vmax = cfg.v_max_mps if v_max is None else min(v_max, cfg.v_max_mps)
    v = float(np.clip(v, -cfg.v_back_max_mps, vmax))
    w = float(np.clip(w, -cfg.w_max_rps, cfg.w_max_rps))
    dv = cfg.acc_lim_mps2 * period_s
    dw = cfg.acc_lim_w_rps2 * period_s
    return float(np.clip(v, v_prev - dv, v_prev + dv)), float(np.clip(w, w_prev - dw, w_prev + dw))


def scaled(cfg: TebParams, factor: float) -> TebParams:
    """The same limits with velocities scaled (near people, in the elevator zone)."""
    f = float(np.clip(factor, 0.05, 1.0))
    return replace(cfg, v_max_mps=cfg.v_max_mps * f, v_back_max_mps=cfg.v_back_max_mps * f)
