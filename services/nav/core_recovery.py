"""Recoveries when the robot is stuck (Nav2's recovery behaviours: clear costmaps, spin, back up;
and relocalise in place, ours).

``ProgressMonitor`` declares the robot stuck when it has not moved ``stuck_distance_m`` in
``stuck_timeout_s`` while a goal is active (Nav2's progress checker). ``RecoveryRunner`` then
runs the configured behaviours in order, one per stuck event; each behaviour is a small object
with ``start(now_ns, pose)`` and ``step(now_ns, pose, clearance) -> (v, w, done)``. When every
behaviour has been tried ``max_rounds`` times without progress, the goal fails.
Pure: no clock, no bus; times are the caller's ``now_ns``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shared.geometry import wrap_angle


@dataclass(frozen=True)
class RecoveryParams:
    stuck_timeout_s: float = 8.0
    stuck_distance_m: float = 0.15
    behaviors: tuple[str, ...] = ("relocalize", "clear_costmaps", "rotate", "back_up")
    max_rounds: int = 2
    rotate_angle_rad: float = math.pi / 2
    rotate_speed_rps: float = 0.6
    back_up_distance_m: float = 0.3
    back_up_speed_mps: float = 0.1
    behavior_timeout_s: float = 10.0
    relocalize_sigma_m: float = (
        0.15  # relocalize: particles re-spread this much about the estimate ...
    )
    relocalize_sigma_yaw_rad: float = 0.05
    relocalize_updates: int = 30  # ... and this many AMCL updates standing still (3 s of scans)


@dataclass(frozen=True)
class Clearance:
    """Free distance [m] ahead of and behind the robot, from the local costmap."""

    front_m: float = math.inf
    back_m: float = math.inf


class ProgressMonitor:
    def __init__(self, cfg: RecoveryParams) -> None:
        self.cfg = cfg
        self._anchor: tuple[float, float] | None = None
        self._anchor_ns = 0

    def reset(self, now_ns: int, xy: tuple[float, float]) -> None:
        self._anchor = (float(xy[0]), float(xy[1]))
        self._anchor_ns = now_ns

    def stuck(self, now_ns: int, xy: tuple[float, float]) -> bool:
        if self._anchor is None:
            self.reset(now_ns, xy)
            return False
        if math.dist(self._anchor, xy) >= self.cfg.stuck_distance_m:
            self.reset(now_ns, xy)
            return False
        return (now_ns - self._anchor_ns) / 1e9 >= self.cfg.stuck_timeout_s


class ClearCostmaps:
    """Forget the obstacle layers' memory (done by the caller on ``start``); one step."""

    name = "clear_costmaps"

    def start(self, now_ns: int, pose) -> None:
        pass

    def step(self, now_ns: int, pose, clearance: Clearance) -> tuple[float, float, bool]:
        return 0.0, 0.0, True


class Relocalize:
    """Stand still while AMCL re-converges (the caller re-spreads its particles and requests
    no-motion updates on ``start``): a pose estimate 0.2 m along a corridor put the map's wall
    inside the footprint, the safety stop froze the robot, and a frozen robot never updates AMCL."""

    name = "relocalize"

    def __init__(self, duration_s: float) -> None:
        self.duration_s = duration_s
        self._t0 = 0

    def start(self, now_ns: int, pose) -> None:
        self._t0 = now_ns

    def step(self, now_ns: int, pose, clearance: Clearance) -> tuple[float, float, bool]:
        return 0.0, 0.0, (now_ns - self._t0) / 1e9 >= self.duration_s


class Rotate:
    """Spin in place by ``angle_rad`` (a round base can always turn in place)."""

    name = "rotate"

    def __init__(self, angle_rad: float, speed_rps: float, timeout_s: float) -> None:
        self.angle_rad, self.speed_rps, self.timeout_s = angle_rad, speed_rps, timeout_s
        self._turned = 0.0
        self._last = 0.0
        self._t0 = 0

    def start(self, now_ns: int, pose) -> None:
        self._turned, self._last, self._t0 = 0.0, float(pose[2]), now_ns

    def step(self, now_ns: int, pose, clearance: Clearance) -> tuple[float, float, bool]:
        self._turned += abs(float(wrap_angle(pose[2] - self._last)))
        self._last = float(pose[2])
        if self._turned >= self.angle_rad or (now_ns - self._t0) / 1e9 > self.timeout_s:
            return 0.0, 0.0, True
        return 0.0, self.speed_rps, False


class BackUp:
    """Drive straight back ``distance_m`` while the space behind is free."""

    name = "back_up"

    def __init__(
        self, distance_m: float, speed_mps: float, timeout_s: float, min_clearance_m: float = 0.1
    ) -> None:
        self.distance_m, self.speed_mps, self.timeout_s, self.min_clearance_m = (
            distance_m,
            speed_mps,
            timeout_s,
            min_clearance_m,
        )
        self._start = (0.0, 0.0)
        self._t0 = 0

    def start(self, now_ns: int, pose) -> None:
        self._start, self._t0 = (float(pose[0]), float(pose[1])), now_ns

    def step(self, now_ns: int, pose, clearance: Clearance) -> tuple[float, float, bool]:
        moved = math.dist(self._start, (pose[0], pose[1]))
        if (
            moved >= self.distance_m
            or clearance.back_m < self.min_clearance_m
            or (now_ns - self._t0) / 1e9 > self.timeout_s
        ):
            return 0.0, 0.0, True
        return -self.speed_mps, 0.0, False


def make_behavior(name: str, cfg: RecoveryParams):
    if name == "clear_costmaps":
        return ClearCostmaps()
    if name == "relocalize":
        return Relocalize(cfg.relocalize_updates / 10.0 + 0.5)  # scans come at 10 Hz
    if name == "rotate":
        return Rotate(cfg.rotate_angle_rad, cfg.rotate_speed_rps, cfg.behavior_timeout_s)
    if name == "back_up":
        return BackUp(cfg.back_up_distance_m, cfg.back_up_speed_mps, cfg.behavior_timeout_s)
    raise ValueError(
        f"unknown recovery behavior {name!r}: use relocalize, clear_costmaps, rotate or back_up"
    )


class RecoveryRunner:
    """Runs behaviours in order; ``exhausted`` once all rounds are spent."""

    def __init__(self, cfg: RecoveryParams) -> None:
        self.cfg = cfg
        self.behaviors = [make_behavior(n, cfg) for n in cfg.behaviors]
        self.current = None
        self.attempts = 0

    @property
    def exhausted(self) -> bool:
        return self.attempts >= len(self.behaviors) * self.cfg.max_rounds

    def begin(self, now_ns: int, pose) -> str:
        """Start the next behaviour; returns its name."""
        b = self.behaviors[self.attempts % len(self.behaviors)]
        self.attempts += 1
        b.start(now_ns, pose)
        self.current = b
        return b.name

    def step(self, now_ns: int, pose, clearance: Clearance) -> tuple[float, float, bool]:
        if self.current is None:
            return 0.0, 0.0, True
        v, w, done = self.current.step(now_ns, pose, clearance)
        if done:
            self.current = None
        return v, w, done

    def reset(self) -> None:
        self.current = None
        self.attempts = 0
