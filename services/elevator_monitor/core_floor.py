"""Barometric floor state: the paper's "state-correlated" floor monitor (Sec. III.B, Fig. 4, IV).

Method: a barometer cannot tell the floor from absolute pressure (the day's weather moves it by
hundreds of pascals, about ten floors), but the pressure *difference* over a ride is stable
(about 48 Pa per 4 m storey, Fig. 8). So the monitor

1. takes a reference pressure p0 where the floor f0 is known: the configured initial floor at
   start, the task planner's floor (outside a ride), and every stop it confirms itself;
2. tracks dp = p - p0 while riding and estimates  level = f0 + round(-dp / pressure_per_floor);
3. confirms a new floor only when the car has stopped (pressure slope below a threshold for a
   while) *and* the elevator door opens, and only if the level is a floor the elevator serves and
   dp is close to a whole number of floors;
4. re-anchors p0 at every confirmed stop, and lets p0 follow slow drift while standing at a
   confirmed floor, so the day's drift (+-500 Pa/day) never accumulates.

A monitor that starts without a trustworthy anchor (restarted in mid-ride) says ``unknown``
until it can re-anchor; it never guesses. States and transitions are declared in
``TRANSITIONS``; ``_fire`` refuses any other.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass, field


class S(enum.Enum):
    UNKNOWN = "unknown"  # no usable reference pressure
    AT_FLOOR = "at_floor"  # confirmed at f0; p0 follows slow drift
    RIDING = "riding"  # pressure changing: the car (or the air) is moving
    STOPPED = "stopped"  # pressure stable again, waiting for the door to confirm the level


TRANSITIONS: dict[tuple[S, str], S] = {
    (S.UNKNOWN, "anchor"): S.AT_FLOOR,
    (S.AT_FLOOR, "anchor"): S.AT_FLOOR,
    (S.AT_FLOOR, "depart"): S.RIDING,
    (S.AT_FLOOR, "lose"): S.UNKNOWN,
    (S.RIDING, "halt"): S.STOPPED,
    (S.RIDING, "lose"): S.UNKNOWN,
    (S.STOPPED, "depart"): S.RIDING,
    (S.STOPPED, "confirm"): S.AT_FLOOR,
    (S.STOPPED, "lose"): S.UNKNOWN,
}


@dataclass(frozen=True)
class FloorParams:
    pressure_per_floor_pa: float = 48.0  # calibrated pressure drop per storey [Pa]
    spread_pa: float = 2.0  # 1-sigma spread of that per storey, from calibration [Pa]
    noise_pa: float = 3.0  # 1-sigma barometer noise per sample [Pa]
    slope_window_s: float = 2.5  # least-squares slope over this window [s]
    mean_window_s: float = 1.0  # the pressure estimate averages this much of the window [s]
    min_samples: int = 4  # fewer samples in the window: slope unknown
    moving_rate_pa_s: float = 5.0  # |slope| above: moving [Pa/s]
    stable_rate_pa_s: float = 2.5  # |slope| below (for stable_s): stable [Pa/s]
    stable_s: float = 0.5  # [s]
    max_residual_floors: float = 0.35  # |dp/ppf - round| above: between floors, no confirmation
    max_gap_s: float = 30.0  # a longer gap between samples: the reference may be stale [s]
    door_max_age_s: float = 1.5  # a door "open" older than this does not confirm [s]
    track_tau_s: float = 20.0  # time constant of p0 following drift at a confirmed floor [s]
    startup_grace_s: float = 2.0  # a planner "riding" this soon after start revokes the initial floor [s]
    planner_max_age_s: float = 5.0  # a task status older than this is no anchor [s]
    untrusted_phases: tuple[str, ...] = ("ride",)  # task phases whose floor_id is not an anchor


@dataclass(frozen=True)
class FloorEstimate:
    """What the monitor publishes (a FloorState without the header)."""

    floor_id: str = ""
    level: int | None = None
    moving: bool = False
    confirmed: bool = False
    confidence: float = 0.0
    reference_pa: float | None = None
    delta_pa: float = 0.0
    elevator_id: str = ""
    state: str = S.UNKNOWN.value
    reason: str = ""


@dataclass
class _Window:
    span_s: float
    t: deque = field(default_factory=deque)
    p: deque = field(default_factory=deque)

    def add(self, t_s: float, p: float) -> None:
        self.t.append(t_s)
        self.p.append(p)
        while self.t and t_s - self.t[0] > self.span_s:
            self.t.popleft()
            self.p.popleft()

    def clear(self) -> None:
        self.t.clear()
        self.p.clear()

    def mean(self, last_s: float | None = None) -> float:
        if last_s is None:
            return sum(self.p) / len(self.p)
        t_end, acc, n = self.t[-1] - last_s, 0.0, 0
        for t, p in zip(reversed(self.t), reversed(self.p), strict=True):
            if t < t_end:
                break
            acc, n = acc + p, n + 1
        return acc / n

    def slope(self, min_samples: int) -> float | None:
        n = len(self.t)
        if n < min_samples or self.t[-1] - self.t[0] < 0.4 * self.span_s:
            return None
        tm = sum(self.t) / n
        pm = sum(self.p) / n
        sxx = sum((t - tm) ** 2 for t in self.t)
        sxy = sum((t - tm) * (p - pm) for t, p in zip(self.t, self.p, strict=True))
        return sxy / sxx if sxx > 0 else None


class FloorMonitor:
    """State-correlated barometric floor monitor. Feed it pressure, door and task events."""

    def __init__(self, levels: dict[str, int], served: dict[str, frozenset[str]], params: FloorParams) -> None:
        if params.pressure_per_floor_pa <= 0:
            raise ValueError(f"pressure_per_floor_pa must be positive, got {params.pressure_per_floor_pa}")
        self.params = params
        self.level_of = dict(levels)  # floor id -> level
        self.floor_at = {lv: f for f, lv in levels.items()}  # level -> floor id
        self.served = served  # elevator id -> floor ids it stops at
        self.state = S.UNKNOWN
        self.f0 = ""  # anchor floor
        self.p0: float | None = None  # reference pressure [Pa]
        self.provisional = False  # anchored on the configured initial floor only
        self.elevator_id = ""
        self.reason = "no reference pressure yet"
        self.confidence = 0.0
        self.disagreements = 0  # planner floor != confirmed floor (kept ours)
        self._win = _Window(params.slope_window_s)
        self._last_t: float | None = None
        self._moving = False
        self._still_since: float | None = None  # |slope| below the stable rate since
        self._calm_since: float | None = None  # |slope| below the moving rate since
        self._door_open_t: float | None = None
        self._door_elevator = ""
        self._planner_floor = ""
        self._planner_t: float | None = None
        self._track_t = 0.0
        self._first_t: float | None = None  # first pressure sample

    # -- events -------------------------------------------------------------------------------
    def start(self, initial_floor: str) -> None:
        """Anchor on the configured floor (provisional: a planner saying "riding" within
        ``startup_grace_s`` of the first pressure sample revokes it: restarted mid-ride)."""
        if initial_floor:
            if initial_floor not in self.level_of:
                raise ValueError(f"initial_floor {initial_floor!r} is not a floor of the building ({', '.join(self.level_of)})")
            self._fire("anchor", "initial floor from config")
            self._anchor(initial_floor, None)
            self.provisional = True

    def on_task(self, now_ns: int, phase: str, floor_id: str, elevator_id: str = "") -> None:
        """The task planner's status: its floor is an anchor outside untrusted phases."""
        t = now_ns * 1e-9
        if elevator_id:
            self.elevator_id = elevator_id
        if phase in self.params.untrusted_phases:
            self._planner_floor = ""
            just_started = self._first_t is None or t - self._first_t <= self.params.startup_grace_s
            if self.provisional and self.state == S.AT_FLOOR and just_started:
                self._fire("lose", "restarted while the task planner is riding: waiting for a known floor")
            return
        if floor_id not in self.level_of:
            return
        self._planner_floor, self._planner_t = floor_id, t
        if self.state == S.AT_FLOOR:
            if floor_id == self.f0:
                self.provisional = False
            elif self.provisional:
                self._fire("anchor", "task planner's floor")
                self._anchor(floor_id, None)
            else:
                self.disagreements += 1

    def on_door(self, now_ns: int, state: str, elevator_id: str) -> None:
        """The (debounced) door state of the car the robot is at or in."""
        if state == "open":
            self._door_open_t = now_ns * 1e-9
            self._door_elevator = elevator_id
        elif state == "closed":
            self._door_open_t = None

    def on_pressure(self, now_ns: int, pressure_pa: float) -> FloorEstimate:
        """One barometer sample; returns the estimate to publish."""
        p = self.params
        t = now_ns * 1e-9
        if not math.isfinite(pressure_pa):
            return self.estimate()
        if self._last_t is not None and t - self._last_t > p.slope_window_s:
            self._win.clear()
            if t - self._last_t > p.max_gap_s:
                self._after_gap(pressure_pa)
        self._last_t = t
        self._first_t = t if self._first_t is None else self._first_t
        self._win.add(t, pressure_pa)
        slope = self._win.slope(p.min_samples)
        if slope is None:
            self._still_since = self._calm_since = None
        else:
            self._moving = abs(slope) > p.moving_rate_pa_s
            if self._moving:
                self._calm_since = None
            elif self._calm_since is None:
                self._calm_since = t
            if abs(slope) >= p.stable_rate_pa_s:
                self._still_since = None
            elif self._still_since is None:
                self._still_since = t
        stable = self._still_since is not None and t - self._still_since >= p.stable_s
        # State correlation: a car does not move with its door open, so while the door is open
        # "not moving" (|slope| below the moving rate) is enough; HVAC drafts cannot block it.
        if not stable and self._door_fresh(t):
            stable = self._calm_since is not None and t - self._calm_since >= p.stable_s
        self._step(t, self._win.mean(p.mean_window_s), stable)
        return self.estimate()

    # -- the chart ------------------------------------------------------------------------------
    def _step(self, t: float, p_hat: float, stable: bool) -> None:
        p = self.params
        if self.state == S.UNKNOWN:
            if stable and self._planner_floor and self._planner_t is not None and t - self._planner_t < p.planner_max_age_s:
                self._fire("anchor", "task planner's floor")
                self._anchor(self._planner_floor, p_hat)
        elif self.state == S.AT_FLOOR:
            if self.p0 is None:
                if self._moving:
                    self._fire("lose", "pressure changing before a reference was taken: restarted mid-ride?")
                elif stable:
                    self.p0 = p_hat
            elif self._moving:
                self._fire("depart", "")
            elif stable:
                self.p0 += (p_hat - self.p0) * min(1.0, (t - self._track_t) / p.track_tau_s)
            self._track_t = t
        elif self.state == S.RIDING:
            if stable:
                self._fire("halt", "")
        elif self.state == S.STOPPED:
            if self._moving:
                self._fire("depart", "")
                return
            n, resid, conf = self._level(p_hat)
            self.confidence = conf
            if n == 0 and abs(resid) <= p.max_residual_floors:
                self._confirm(self.f0, p_hat, conf, "back at the floor it left")
                return
            if not self._door_fresh(t):
                self.reason = "stopped: waiting for the door to open"
                return
            level = self.level_of[self.f0] + n
            floor = self.floor_at.get(level, "")
            eid = self._door_elevator or self.elevator_id
            if abs(resid) > p.max_residual_floors:
                self.reason = f"dp is {resid:+.2f} floors from a whole floor: not confirming"
            elif not floor:
                self.reason = f"no floor at level {level}"
            elif eid in self.served and floor not in self.served[eid]:
                self.reason = f"elevator {eid!r} does not serve floor {floor!r} (level {level})"
            else:
                self._confirm(floor, p_hat, conf, f"door opened at level {level}")

    def _door_fresh(self, t: float) -> bool:
        return self._door_open_t is not None and t - self._door_open_t <= self.params.door_max_age_s

    def _level(self, p_hat: float) -> tuple[int, float, float]:
        """(floors from f0, residual in floors, confidence) for the current pressure."""
        p = self.params
        x = -(p_hat - self.p0) / p.pressure_per_floor_pa
        n = round(x)
        resid = x - n
        sigma_pa = math.sqrt(p.noise_pa**2 / max(1, len(self._win.p)) + (p.spread_pa * abs(n)) ** 2 + 1.0)
        z = p.pressure_per_floor_pa / sigma_pa
        conf = 0.5 * (math.erf((0.5 - resid) * z / math.sqrt(2)) - math.erf((-0.5 - resid) * z / math.sqrt(2)))
        return n, resid, max(0.0, min(1.0, conf))

    def _anchor(self, floor_id: str, p0: float | None) -> None:
        self.f0, self.p0, self.provisional, self.confidence = floor_id, p0, False, 1.0
        self._track_t = self._last_t or 0.0

    def _confirm(self, floor_id: str, p_hat: float, conf: float, why: str) -> None:
        self._fire("confirm", why)
        self.f0, self.p0, self.provisional, self.confidence = floor_id, p_hat, False, conf
        self._track_t = self._last_t or 0.0
        if self._planner_floor and self._planner_floor != floor_id:
            self._planner_floor = ""  # the planner's floor is stale now

    def _after_gap(self, pressure_pa: float) -> None:
        if self.state == S.AT_FLOOR and self.p0 is not None and abs(pressure_pa - self.p0) < self.params.max_residual_floors * self.params.pressure_per_floor_pa:
            return
        if self.state != S.UNKNOWN:
            self._fire("lose", "long gap in the pressure stream: reference may be stale")

    def _fire(self, event: str, reason: str) -> None:
        nxt = TRANSITIONS.get((self.state, event))
        if nxt is None:
            raise RuntimeError(f"floor monitor: no transition {event!r} from {self.state.value}")
        self.state = nxt
        self.reason = reason
        if nxt == S.UNKNOWN:
            self.f0, self.p0, self.provisional, self.confidence = "", None, False, 0.0

    # -- output ---------------------------------------------------------------------------------
    def estimate(self) -> FloorEstimate:
        ref = self.p0
        p_hat = self._win.mean(self.params.mean_window_s) if self._win.p else 0.0
        dp = (p_hat - ref) if (ref is not None and self._win.p) else 0.0
        common = dict(moving=self._moving, reference_pa=ref, delta_pa=dp, elevator_id=self.elevator_id, state=self.state.value, reason=self.reason)
        if self.state == S.AT_FLOOR:
            return FloorEstimate(self.f0, self.level_of[self.f0], confirmed=True, confidence=self.confidence, **common)
        if self.state in (S.RIDING, S.STOPPED) and ref is not None and self._win.p:
            n, _, conf = self._level(p_hat)
            return FloorEstimate("", self.level_of[self.f0] + n, confirmed=False, confidence=conf, **common)
        return FloorEstimate("", None, **common)
