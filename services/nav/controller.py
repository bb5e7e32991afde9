"""Turns the global path into (v, w) each control cycle: the timed elastic band on the way,
rotation in place when the path lies behind, a proportional pose controller for the last
``final_approach_m``, rotation to the goal's yaw at the end, and a safety stop when the
command's prediction would bring the footprint too near a lethal cell. The prediction runs
until the robot could have stopped after the next command: the longest recent interval between
control cycles (a replan, a busy machine) plus the braking time, at least 0.3 s, from the
measured speed while the robot is still slowing down. A footprint already in contact (pose
error can put it inside a wall) may only move out. Pure.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from services.nav.config import NavConfig
from services.nav.core_teb import (
    TimedElasticBand,
    footprint_clearance,
    footprint_depths,
    footprint_points,
    limit_command,
)
from shared.distance_field import DistanceField
from shared.geometry import wrap_angle


@dataclass(frozen=True)
class DriveCommand:
    v_mps: float
    w_rps: float
    phase: str  # "teb", "rotate", "approach", "align", "done", "blocked"
    done: bool = False
    teb_ms: float = 0.0
    teb_feasible: bool = True


def along_path(poses: np.ndarray) -> np.ndarray:
    if len(poses) < 2:
        return np.zeros(len(poses))
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(poses[:, :2], axis=0).T))])


def nearest_index(poses: np.ndarray, xy, start: int = 0, window_m: float = 3.0) -> int:
    """Index of the path point nearest ``xy``, searching forward from ``start`` within
    ``window_m`` of path."""
    if len(poses) == 0:
        return 0
    s = along_path(poses)
    hi = int(np.searchsorted(s, s[min(start, len(s) - 1)] + window_m, side="right"))
    seg = poses[start : max(hi, start + 1), :2]
    return start + int(np.argmin(np.hypot(*(seg - np.asarray(xy[:2])).T)))


def footprint_point_gaps(
    poses: np.ndarray, points: np.ndarray, half_length_m: float, half_width_m: float
) -> np.ndarray:
    """(N, M) distances from the rectangular footprint at each of the (N, 3) poses to each of
    the (M, 2) points (0 for a point inside it)."""
    P, B = np.asarray(poses, float).reshape(-1, 3), np.asarray(points, float).reshape(-1, 2)
    dx, dy = B[None, :, 0] - P[:, None, 0], B[None, :, 1] - P[:, None, 1]
    c, s = np.cos(P[:, 2])[:, None], np.sin(P[:, 2])[:, None]
    bx, by = np.abs(c * dx + s * dy) - half_length_m, np.abs(-s * dx + c * dy) - half_width_m
    return np.hypot(np.maximum(bx, 0.0), np.maximum(by, 0.0))


def footprint_body_distance(
    poses: np.ndarray, bodies: np.ndarray, half_length_m: float, half_width_m: float
) -> float:
    """Smallest distance from the rectangular footprint at any of the (N, 3) poses to any of the
    (M, 2) points (0 for a point inside it)."""
    return float(footprint_point_gaps(poses, bodies, half_length_m, half_width_m).min())


def turn_rate(gain: float, err_rad: float, floor_rps: float, wmax_rps: float) -> float:
    """A proportional turn towards ``err_rad``, at least ``floor_rps``, at most ``wmax_rps``."""
    return math.copysign(min(max(gain * abs(err_rad), floor_rps), wmax_rps), err_rad)


def local_goal(
    path: np.ndarray, s: np.ndarray, idx: int, distance_m: float, goal_yaw: float
) -> tuple[int, tuple[float, float, float]]:
    """(index, pose) of the band's local goal ``distance_m`` along ``path`` (arc lengths ``s``)
    from ``idx``; at the path's end it faces along the last segment."""
    gi = int(np.searchsorted(s, s[idx] + distance_m))
    if gi >= len(path) - 1:
        gi = len(path) - 1
        prev = max(gi - 1, 0)
        gyaw = (
            math.atan2(path[gi, 1] - path[prev, 1], path[gi, 0] - path[prev, 0])
            if gi > 0
            else goal_yaw
        )
    else:
        gyaw = float(path[gi, 2])
    return gi, (float(path[gi, 0]), float(path[gi, 1]), gyaw)


class CycleGaps:
    """The longest interval between control cycles over the last ``window_s`` of the clock:
    for how long a command may stand before the next one replaces it."""

    def __init__(self, window_s: float = 5.0, cap_s: float = 1.0) -> None:
        self.window_s, self.cap_s = window_s, cap_s
        self._gaps: deque[tuple[int, float]] = deque()
        self._last_ns: int | None = None

    def note(self, now_ns: int) -> None:
        if self._last_ns is not None and now_ns > self._last_ns:
            self._gaps.append((now_ns, min((now_ns - self._last_ns) / 1e9, self.cap_s)))
        self._last_ns = now_ns
        while self._gaps and (now_ns - self._gaps[0][0]) / 1e9 > self.window_s:
            self._gaps.popleft()

    def longest(self) -> float:
        return max((g for _, g in self._gaps), default=0.0)


class TebController:
    def __init__(self, cfg: NavConfig) -> None:
        self.cfg = cfg
        self.teb = TimedElasticBand(cfg.teb)
        self.footprint = footprint_points(cfg.robot_length_m, cfg.robot_width_m)
        self.infeasible = 0
        self.gaps = CycleGaps()
        # the goal whose position was reached (kept across band resets)
        self._reached: tuple | None = None
        # +1 / -1 once a blocked turn to the goal's yaw goes the long way round, kept until
        # aligned (tried afresh each cycle, the two ways would alternate); NaN: both blocked
        self._align_dir = 0.0
        # set by the navigator each cycle: the robot stands in a car, where riders stand behind
        # it (out of the lidar's view): no wiggling out of a believed contact and no creeping
        # backwards there, either pushes into them
        self.in_car = False
        # set by the navigator each cycle: the lidar's points round the robot (M, 2), placed
        # relative to the pose estimate by odometry (``core_scan_guard``): the safety stop keeps
        # its margins from them too, whatever the estimate's error against the map
        self.scan_points = np.zeros((0, 2))

    def reset(self, new_goal: bool = False) -> None:
        self.teb.reset()
        self.infeasible = 0
        self._align_dir = 0.0
        if new_goal:  # the same spot sent again (the planner's "move deeper") is driven to again
            self._reached = None

    def command(
        self,
        pose,
        vel,
        path: np.ndarray,
        idx: int,
        goal,
        tolerance_m: float,
        yaw_tolerance_rad: float,
        field: DistanceField,
        people: np.ndarray,
        speed_factor: float,
        period_s: float,
        bodies: np.ndarray | None = None,
        turn_factor: float | None = None,
        riders: np.ndarray | None = None,
    ) -> DriveCommand:
        """``turn_factor`` scales ``w_max`` for turns in place (default: as driving)."""
        c = self.cfg.controller
        t = self.cfg.teb
        vmax = t.v_max_mps * speed_factor
        wmax = t.w_max_rps * max(speed_factor, 0.5)
        turn_wmax = wmax if turn_factor is None else t.w_max_rps * turn_factor
        x, y, yaw = pose
        d_goal = math.hypot(goal[0] - x, goal[1] - y)
        teb_ms, feasible = 0.0, True
        latched = self._reached == tuple(goal) and d_goal <= tolerance_m + c.goal_latch_m
        if d_goal <= tolerance_m or latched:
            self._reached = tuple(goal)
            err = float(wrap_angle(goal[2] - yaw))
            if abs(err) <= yaw_tolerance_rad:
                self._align_dir = 0.0
                return DriveCommand(0.0, 0.0, "done", done=True)
            v, w, phase = 0.0, turn_rate(c.rotate_gain, err, 0.15, turn_wmax), "align"
            if abs(self._align_dir) == 1.0:
                w = self._align_dir * max(abs(w), 0.3 * turn_wmax)
        elif d_goal <= c.final_approach_m:
            v, w, phase = self._approach(pose, goal, d_goal, vmax, wmax, turn_wmax)
        else:
            v, w, phase, teb_ms, feasible = self._follow(
                pose, vel, path, idx, goal, field, people, vmax, wmax, turn_wmax
            )
            if self.in_car and v < 0.0:
                v = 0.0  # a band that backs up in a car turns in place instead (riders behind)
        v, w = limit_command(v, w, vel[0], vel[1], t, period_s, v_max=vmax)
        w = float(np.clip(w, -wmax, wmax)) if v != 0.0 else float(np.clip(w, -turn_wmax, turn_wmax))
        for scale in (1.0, 0.6, 0.3):  # slower where the full speed could not stop in time
            if self.safe(
                pose, v * scale, w * scale, field, bodies=bodies, riders=riders, v_now=vel[0]
            ):
                v, w = v * scale, w * scale
                break
        else:
            if (
                phase == "align"
                and self._align_dir == 0.0
                and self.safe(pose, 0.0, -w, field, bodies=bodies, riders=riders, v_now=vel[0])
            ):
                # the long way round is clear: stop this cycle, turn that way from the next on
                self._align_dir = -math.copysign(1.0, w)
                return DriveCommand(0.0, 0.0, "align")
            if phase == "align":
                self._align_dir = math.nan  # both ways blocked: no more reversals for this goal
            v, w, phase = *self.escape(pose, field), "blocked"
            if not self.safe(pose, v, w, field, bodies=bodies, riders=riders, v_now=vel[0]):
                v, w = 0.0, 0.0
        return DriveCommand(v, w, phase, teb_ms=teb_ms, teb_feasible=feasible)

    def _approach(
        self, pose, goal, d_goal: float, vmax: float, wmax: float, turn_wmax: float
    ) -> tuple[float, float, str]:
        """The last ``final_approach_m``: turn towards the goal, then a proportional drive to it."""
        c = self.cfg.controller
        x, y, yaw = pose
        alpha = float(wrap_angle(math.atan2(goal[1] - y, goal[0] - x) - yaw))
        self.teb.reset()
        if abs(alpha) > 0.6:
            return 0.0, turn_rate(c.rotate_gain, alpha, 0.2, turn_wmax), "rotate"
        v = min(vmax, 0.8 * d_goal + 0.05) * math.cos(alpha)
        w = float(np.clip(c.rotate_gain * alpha, -wmax, wmax))
        return v, w, "approach"

    def _follow(
        self,
        pose,
        vel,
        path: np.ndarray,
        idx: int,
        goal,
        field: DistanceField,
        people: np.ndarray,
        vmax: float,
        wmax: float,
        turn_wmax: float,
    ) -> tuple[float, float, str, float, bool]:
        """On the way: rotation in place when the path lies behind, else the timed elastic band to
        the local goal; (v, w, phase, teb_ms, feasible)."""
        c = self.cfg.controller
        x, y, yaw = pose
        s = along_path(path)
        ahead = int(np.searchsorted(s, s[idx] + 0.5)) if len(s) else 0
        ahead = min(ahead, len(path) - 1)
        alpha = float(wrap_angle(math.atan2(path[ahead, 1] - y, path[ahead, 0] - x) - yaw))
        if abs(alpha) > c.rotate_in_place_rad:
            self.teb.reset()
            return 0.0, turn_rate(c.rotate_gain, alpha, 0.3, turn_wmax), "rotate", 0.0, True
        gi, lg = local_goal(path, s, idx, c.local_goal_distance_m, goal[2])
        t0 = time.perf_counter()
        res = self.teb.step(
            pose,
            vel,
            lg,
            path[idx : gi + 1, :2],
            field,
            people,
            v_max=vmax,
            check_horizon=4,
            footprint=self.footprint,
            footprint_margin_m=self.cfg.footprint_margin_m,
        )
        teb_ms = (time.perf_counter() - t0) * 1e3
        self.infeasible = 0 if res.feasible else self.infeasible + 1
        if res.feasible:
            return res.v_mps, res.w_rps, "teb", teb_ms, True
        # stop and keep optimising the band (warm start); re-seed it every third try
        if self.infeasible % 3 == 0:
            self.teb.reset()
        return 0.0, 0.0, "blocked", teb_ms, False

    def escape(self, pose, field: DistanceField) -> tuple[float, float]:
        """Wedged (every wanted motion closes in on an obstacle): the small creep among a few
        (v, w) that opens the footprint's clearance most; in contact (the footprint inside a
        lethal cell, where clearance reads 0 whichever way it moves), the creep that takes it
        out furthest; standing still if none does. In a car only forwards or turning."""
        now_d = footprint_clearance(field, np.array([pose]), self.footprint)
        best, best_d = (0.0, 0.0), now_d + 0.005
        speeds = (0.0, 0.08) if self.in_car else (-0.08, 0.0, 0.08)
        creeps = [(v, w) for v in speeds for w in (-0.3, 0.0, 0.3) if v or w]
        for v, w in creeps:
            d = footprint_clearance(field, _arc(pose, v, w, np.array([0.3])), self.footprint)
            if d > best_d and self._clear_of_points(pose, _arc(pose, v, w, np.array([0.3])), v):
                best, best_d = (v, w), d
        if best != (0.0, 0.0) or now_d > 0.0:
            return best
        best_depth = footprint_depths(field, np.array([pose]), self.footprint).max() - 0.005
        for v, w in creeps:
            preds = _arc(pose, v, w, np.linspace(0.1, 0.6, 6))
            depth = footprint_depths(field, preds[-1:], self.footprint).max()
            if (
                depth < best_depth
                and self._leaves_contact(pose, preds, field)
                and self._clear_of_points(pose, preds, v)
            ):
                best, best_depth = (v, w), depth
        return best

    def _leaves_contact(self, pose, preds: np.ndarray, field: DistanceField) -> bool:
        """Whether a footprint in contact comes out along ``preds``: no footprint point ever
        gets deeper into an obstacle (none that is free goes in), and the deepest ends at least
        5 mm less deep."""
        if self.in_car:
            return False
        depths = footprint_depths(field, np.vstack([np.asarray(pose)[None], preds]), self.footprint)
        now = depths[0].max()
        if now <= 0.0:
            return False
        return bool(np.all(np.diff(depths, axis=0) <= 1e-4) and depths[-1].max() < now - 0.005)

    def note_cycle(self, now_ns: int) -> None:
        """Called every control cycle: the intervals set how far ahead the safety stop looks."""
        self.gaps.note(now_ns)

    def stop_horizon_s(self, v: float) -> float:
        """How long a command at ``v`` acts: until the next command (the longest recent cycle
        interval) and then the braking to a stop; at least 0.3 s."""
        brake = abs(v) / (2.0 * self.cfg.controller.brake_decel_mps2)
        return max(0.3, self.gaps.longest() + brake)

    def safe(
        self,
        pose,
        v: float,
        w: float,
        field: DistanceField,
        horizon_s: float | None = None,
        bodies: np.ndarray | None = None,
        riders: np.ndarray | None = None,
        v_now: float | None = None,
    ) -> bool:
        """The safety stop: the footprint over ``horizon_s`` (default: ``stop_horizon_s(v)``)
        keeps ``safety_margin_m`` (``reverse_margin_m`` backing) from lethal cells,
        ``person_clearance_m`` from every tracked person's centre (``bodies``, (N, 2): the lidar
        marks legs, a body is wider) and ``rider_clearance_m`` from every rider's (``riders``),
        or at least gets no closer than it is now; a footprint in contact may only come out
        (``_leaves_contact``). ``v_now``: the measured speed; a robot still slowing down to ``v``
        covers more ground than ``v`` would, and the prediction covers that ground."""
        if v == 0.0 and w == 0.0:
            return True
        preds = self._predict(pose, v, w, horizon_s, v_now)
        now_d = footprint_clearance(field, np.array([pose]), self.footprint)
        pred_d = footprint_clearance(field, preds, self.footprint)
        margin = self.cfg.reverse_margin_m if v < 0.0 else self.cfg.safety_margin_m
        if not (pred_d >= margin or pred_d > now_d):
            if now_d > 0.0 or not self._leaves_contact(pose, preds, field):
                return False
        if not self._clear_of_points(pose, preds, v):
            return False
        hl, hw = self.cfg.robot_length_m / 2, self.cfg.robot_width_m / 2
        for points, keep in (
            (bodies, self.cfg.person_clearance_m),
            (riders, self.cfg.rider_clearance_m),
        ):
            if points is None or len(points) == 0 or keep <= 0:
                continue
            now_b = footprint_body_distance(np.array([pose]), points, hl, hw)
            pred_b = footprint_body_distance(preds, points, hl, hw)
            if not (pred_b >= keep or pred_b > now_b):
                return False
        return True

    def _clear_of_points(self, pose, preds: np.ndarray, v: float) -> bool:
        """The footprint along ``preds`` keeps the safety stop's margin from the lidar's points
        (``scan_points``), or gets no closer to them than it is now. Points within 1 cm of the
        footprint now (noise on something it touches) are left to the costmap's contact rule."""
        pts = self.scan_points
        if len(pts) == 0:
            return True
        hl, hw = self.cfg.robot_length_m / 2, self.cfg.robot_width_m / 2
        gaps = footprint_point_gaps(np.asarray(pose, float)[None], pts, hl, hw)[0]
        clear = gaps > 0.01
        if not clear.any():
            return True
        pts, now_d = pts[clear], float(gaps[clear].min())
        pred_d = footprint_body_distance(preds, pts, hl, hw)
        margin = self.cfg.reverse_margin_m if v < 0.0 else self.cfg.safety_margin_m
        return pred_d >= margin or pred_d > now_d

    def _predict(self, pose, v: float, w: float, horizon_s, v_now) -> np.ndarray:
        """The poses the command at (v, w) leads through, every 0.15 s of its horizon."""
        if horizon_s is None:
            horizon, v_pred = self._stop_travel(v, v_now)
        else:
            horizon, v_pred = horizon_s, v
        w_pred = w * v_pred / v if v != 0.0 else w  # the same arc, covered faster
        hs = np.linspace(0.0, horizon, max(2, math.ceil(horizon / 0.15)) + 1)[1:]
        return _arc(pose, v_pred, w_pred, hs)

    def _stop_travel(self, v: float, v_now: float | None) -> tuple[float, float]:
        """(horizon [s], mean speed over it) of a command at ``v`` until the robot could have
        stopped after the next one: from ``v_now`` the base slows to ``v`` at the braking rate
        until the next command (the longest recent cycle interval), then brakes to a stop."""
        horizon = self.stop_horizon_s(v)
        if v_now is None or v * v_now <= 0.0 or abs(v_now) <= abs(v):
            return horizon, v  # not slowing down: the plain prediction holds
        a, gap = self.cfg.controller.brake_decel_mps2, self.gaps.longest()
        v0, v1 = abs(v_now), abs(v)
        t_slow = (v0 - v1) / a
        if t_slow >= gap:  # still slowing when the next command comes
            v_gap = v0 - a * gap
            dist = v0 * gap - a * gap * gap / 2
        else:
            v_gap = v1
            dist = (v0 + v1) / 2 * t_slow + v1 * (gap - t_slow)
        dist += v_gap * v_gap / (2 * a)
        horizon = max(0.3, gap + v_gap / a)
        return horizon, math.copysign(dist / horizon, v)


def _arc(pose, v: float, w: float, hs: np.ndarray) -> np.ndarray:
    """(len(hs), 3) poses after ``hs`` seconds at constant (v, w) from ``pose``."""
    x, y, yaw = pose
    return np.column_stack(
        [
            x + v * hs * np.cos(yaw + w * hs / 2),
            y + v * hs * np.sin(yaw + w * hs / 2),
            yaw + w * hs,
        ]
    )
