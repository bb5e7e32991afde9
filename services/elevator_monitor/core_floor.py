"""Barometric floor state: the paper's "state-correlated" floor monitor (Sec. III.B, Fig. 4, IV).

Method: a barometer cannot tell the floor from absolute pressure (the day's weather moves it by
hundreds of pascals, about ten floors), but the pressure *difference* over a ride is stable
(about 48 Pa per 4 m storey, Fig. 8). So the monitor

1. takes a reference where the floor f0 is known: the configured initial floor at start, the
   task planner's floor (outside a ride), and every stop it confirms itself; at departure the
   reference is the median of the last seconds before the car moved, and the day's baseline is
   a robust line through the minutes spent at known floors (``core_floor_evidence``);
2. while riding, reports level = the most likely served floor for dp = p - p_ref;
3. at a stop (pressure stable, or the car's door open: a car never moves with its door open)
   collects the stop's samples and, once the door has been open ``min_evidence_s``, weighs every
   floor the elevator serves by the likelihood of the stop's median level (expected dp from the
   building file's own storey heights, HVAC and door transients as hypotheses) and confirms the
   best one as soon as its posterior reaches ``min_posterior``; while the door stays open it
   keeps weighing; a door that closes first leaves the stop *refused* (ambiguous), never guessed;
4. re-anchors at every confirmed stop, so the day's drift (+-500 Pa/day) never accumulates.

A monitor that starts without a trustworthy anchor (restarted in mid-ride) says ``unknown``
until it can re-anchor. States and transitions are declared in ``core_floor_chart``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from services.elevator_monitor.core_floor_chart import FloorChart
from services.elevator_monitor.core_floor_evidence import (
    Baseline,
    Candidate,
    Level,
    TransientModel,
    fit_baseline,
    floor_posterior,
    robust_level,
)
from services.elevator_monitor.core_floor_params import FloorEstimate, FloorParams, RideStage
from services.elevator_monitor.core_floor_snapshot import FloorSnapshot

MAX_EVIDENCE_S = 30.0  # a stop's evidence is its latest samples up to this long [s]
_STAGE_TO_RIDE = {
    "unknown": RideStage.UNKNOWN,
    "at_floor": RideStage.AT_FLOOR,
    "riding": RideStage.RIDING,
    "waiting_door": RideStage.STOPPED,
    "weighing": RideStage.STOPPED,
    "refused": RideStage.STOPPED,
}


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

    def mean(self, last_s: float) -> float:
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


class FloorMonitor(FloorSnapshot):
    """State-correlated barometric floor monitor. Feed it pressure, door and task events."""

    def __init__(
        self,
        levels: dict[str, int],
        served: dict[str, frozenset[str]],
        params: FloorParams,
        heights_m: dict[str, float] | None = None,
    ) -> None:
        if params.pressure_per_floor_pa <= 0 or params.storey_m <= 0:
            raise ValueError(
                "pressure_per_floor_pa and storey_m must be positive, got "
                f"{params.pressure_per_floor_pa}, {params.storey_m}"
            )
        self.params = params
        self.level_of = dict(levels)  # floor id -> level
        self.floor_at = {lv: f for f, lv in levels.items()}  # level -> floor id
        lowest = min(levels.values()) if levels else 0
        self.height_of = {
            f: (heights_m[f] if heights_m and f in heights_m else (lv - lowest) * params.storey_m)
            for f, lv in levels.items()
        }
        self.served = served  # elevator id -> floor ids it stops at
        self.model = TransientModel(transient_pa=params.transient_pa)
        # Pa per metre, refined online from confirmed rides (scalar Kalman filter, the calibration
        # as prior); air density is proportional to pressure (ideal gas): k = k_cal p / p_cal,
        # k_cal refined
        self.k_pa_m, self.k_sd = params.pa_per_m, params.pa_per_m_sd
        self.chart = FloorChart()
        self.stage = self.chart.leaf()
        self.f0 = ""  # anchor floor
        self.p0: float | None = None  # reported reference pressure [Pa]
        self.provisional = False  # anchored on the configured initial floor only
        self.elevator_id = ""
        self.reason = "no reference pressure yet"
        self.confidence = 0.0
        self.disagreements = 0  # planner floor != confirmed floor (kept ours)
        self.best: list[Candidate] = []  # the last posterior, best first
        self._win = _Window(params.slope_window_s)
        self._recent = deque()  # (t, p) of the last seconds at a confirmed floor, not moving
        self._bins = deque()  # (t mean, p mean, n, H(f0)): 1 s bins of the same, for the baseline
        self._bin = [0.0, 0.0, 0, 0.0, 0.0]  # sum t, sum p, n, bin start, height
        self._stop_t: deque = deque()  # the stop's stationary samples
        self._stop_p: deque = deque()
        self._ref: Level | None = None  # reference level at departure
        self._base: Baseline | None = None
        self._door_since: float | None = None
        self._last_t: float | None = None
        self._moving = False
        self._still_since: float | None = None
        self._door_open_t: float | None = None
        self._door_closed_t: float | None = None  # the door last seen *closed* (not hidden)
        self._door_elevator = ""
        self._planner_floor = ""
        self._planner_t: float | None = None
        self._track_t = 0.0
        self._first_t: float | None = None
        self._temp_k: float | None = None  # sensor temperature [K], when compensating
        self._check_resume = False  # resumed at a floor: is the pressure still its reference?

    @property
    def state(self) -> RideStage:
        return _STAGE_TO_RIDE[self.stage]

    # -- events -------------------------------------------------------------------------------
    def start(self, initial_floor: str) -> None:
        """Anchor on the configured floor (provisional: a planner saying "riding" within
        ``startup_grace_s`` of the first pressure sample revokes it: restarted mid-ride)."""
        if initial_floor:
            if initial_floor not in self.level_of:
                raise ValueError(
                    f"initial_floor {initial_floor!r} is not a floor of the building "
                    f"({', '.join(self.level_of)})"
                )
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
            if self.provisional and self.stage == "at_floor" and just_started:
                self._fire(
                    "lose", "restarted while the task planner is riding: waiting for a known floor"
                )
            return
        if floor_id not in self.level_of:
            return
        self._planner_floor, self._planner_t = floor_id, t
        if self.stage == "at_floor":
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
            self._door_closed_t = now_ns * 1e-9

    def on_pressure(
        self, now_ns: int, pressure_pa: float, temperature_c: float | None = None
    ) -> FloorEstimate:
        """One barometer sample (and the sensor's temperature); returns the estimate to publish."""
        p = self.params
        t = now_ns * 1e-9
        if not math.isfinite(pressure_pa):
            return self.estimate()
        if (
            p.temperature_compensation
            and temperature_c is not None
            and -40.0 < temperature_c < 70.0
        ):
            tk = temperature_c + 273.15  # slow: air temperature, smoothed over about a minute
            self._temp_k = (
                tk if self._temp_k is None else self._temp_k + (tk - self._temp_k) * 0.002
            )
        if self._last_t is not None and t - self._last_t > p.slope_window_s:
            self._win.clear()
            if t - self._last_t > p.max_gap_s:
                self._after_gap(pressure_pa)
        if self._check_resume:
            self._check_resume = False
            if abs(pressure_pa - self.p0) > 0.35 * p.pressure_per_floor_pa:
                self._ref = Level(float(self.p0), p.noise_pa, 1, t)  # moved while down
                self._base = None
                self._fire("depart", "pressure changed while the monitor was down")
        self._last_t = t
        self._first_t = t if self._first_t is None else self._first_t
        self._win.add(t, pressure_pa)
        slope = self._win.slope(p.min_samples)
        if slope is None:
            self._still_since = None
        else:
            self._moving = abs(slope) > p.moving_rate_pa_s
            if abs(slope) >= p.stable_rate_pa_s:
                self._still_since = None
            elif self._still_since is None:
                self._still_since = t
        stable = self._still_since is not None and t - self._still_since >= p.stable_s
        self._step(t, pressure_pa, stable)
        return self.estimate()

    # -- the chart's actions ----------------------------------------------------------------------
    def _step(self, t: float, p_now: float, stable: bool) -> None:
        door = self._door_fresh(t)
        stage = self.stage
        if stage == "unknown":
            self._step_unknown(t, stable)
        elif stage == "at_floor":
            self._step_at_floor(t, p_now, stable, door)
        elif stage == "riding":
            self._step_riding(t, p_now, stable, door)
        else:  # stopped: waiting_door | weighing | refused
            self._step_stopped(t, p_now, door)

    def _step_unknown(self, t: float, stable: bool) -> None:
        p = self.params
        if (
            stable
            and self._planner_floor
            and self._planner_t is not None
            and t - self._planner_t < p.planner_max_age_s
        ):
            self._fire("anchor", "task planner's floor")
            self._anchor(self._planner_floor, self._win.mean(p.mean_window_s))

    def _step_at_floor(self, t: float, p_now: float, stable: bool, door: bool) -> None:
        p = self.params
        if self.p0 is None:
            if self._moving:
                self._fire(
                    "lose",
                    "pressure changing before a reference was taken: restarted mid-ride?",
                )
            elif stable:
                self.p0 = self._win.mean(p.mean_window_s)
        elif self._moving and not door:
            self._depart(t)
        else:
            if stable:
                self.p0 += (self._win.mean(p.mean_window_s) - self.p0) * min(
                    1.0, (t - self._track_t) / p.track_tau_s
                )
            if not self._moving:
                self._remember(t, p_now, self.height_of[self.f0])
        self._track_t = t

    def _step_riding(self, t: float, p_now: float, stable: bool, door: bool) -> None:
        if door or stable:  # a car with its door open has stopped (state correlation)
            self._fire("halt", "stopped: waiting for the door to open")
            self._stop_t, self._stop_p = deque(), deque()
            self._collect(t, p_now)
            if door:
                self._open_door(t)

    def _step_stopped(self, t: float, p_now: float, door: bool) -> None:
        stage = self.stage
        if self._moving and not door:
            self._fire("depart", "")
            return
        self._collect(t, p_now)
        if door and stage in ("waiting_door", "refused"):
            self._open_door(t)
        elif not door and stage == "weighing":
            self._fire(
                "door_closed",
                f"refused: the door closed before the evidence was decisive ({self._summary()})",
            )
            return
        if self.stage != "refused":  # refused waits for the door to open again (or a departure)
            self._decide(t)

    def _remember(self, t: float, p_now: float, h_m: float) -> None:
        """Keep the raw recent samples (reference) and 1 s bins (baseline) at height h_m."""
        p = self.params
        self._recent.append((t, p_now))
        while t - self._recent[0][0] > p.reference_s + p.slope_window_s + 1.0:
            self._recent.popleft()
        acc = self._bin
        if acc[2] and (t - acc[3] >= 1.0 or h_m != acc[4]):
            self._bins.append((acc[0] / acc[2], acc[1] / acc[2], acc[2], acc[4]))
            acc[:] = [0.0, 0.0, 0, t, h_m]
        if not acc[2]:
            acc[3], acc[4] = t, h_m
        acc[0], acc[1], acc[2] = acc[0] + t, acc[1] + p_now, acc[2] + 1
        while self._bins and t - self._bins[0][0] > p.baseline_window_s:
            self._bins.popleft()

    def _forget(self) -> None:
        self._recent.clear()
        self._bins.clear()
        self._bin = [0.0, 0.0, 0, 0.0, 0.0]

    def _collect(self, t: float, p_now: float) -> None:
        self._stop_t.append(t)
        self._stop_p.append(p_now)
        while (
            t - self._stop_t[0] > MAX_EVIDENCE_S
        ):  # a car standing for minutes: the latest half minute
            self._stop_t.popleft()
            self._stop_p.popleft()

    def _open_door(self, t: float) -> None:
        self._fire("door_open", "door open: weighing the floors")
        self._door_since = t

    def _depart(self, t: float) -> None:
        """Reference and baseline from the samples before the motion began (the slope window)."""
        p = self.params
        if self._recent:
            arr = np.array(self._recent)
            cut = arr[:, 0] < t - p.slope_window_s
            before = arr[cut] if np.count_nonzero(cut) >= p.min_samples else arr
            recent = before[before[:, 0] >= before[-1, 0] - p.reference_s]
            self._ref = robust_level(recent[:, 0], recent[:, 1], p.noise_pa)
            bins = np.array(self._bins) if self._bins else np.zeros((0, 4))
            bins = bins[bins[:, 0] < t - p.slope_window_s]
            b = (
                bins[:, 1] + self._k_at(bins[:, 1]) * bins[:, 3]
            )  # referred to height 0 with today's Pa/m
            self._base = fit_baseline(bins[:, 0], b, bins[:, 2], p.noise_pa, p.drift_rate_pa_s)
        else:
            self._ref = Level(float(self.p0), p.noise_pa, 1, t)
            self._base = None
        self._fire("depart", "")

    def _decide(self, t: float) -> None:
        p = self.params
        if len(self._stop_p) < p.min_samples or self._ref is None:
            return
        ts, ps = np.asarray(self._stop_t), np.asarray(self._stop_p)
        if self.stage == "weighing" and self._door_since is not None:
            keep = ts >= self._door_since + p.door_settle_s  # after the door's own pressure pulse
            if (
                np.count_nonzero(keep) < p.min_samples
                or t - self._door_since < p.door_settle_s + p.min_evidence_s
            ):
                return
            ts, ps = ts[keep], ps[keep]
        stop = robust_level(ts, ps, p.noise_pa)
        eid = self._door_elevator or self.elevator_id
        served = self.served.get(eid, frozenset(self.level_of))
        cands = self._posterior(stop, t, [f for f in self.level_of if f in served])
        self.best = cands
        if not cands:
            return
        top = cands[0]
        self.confidence = top.posterior
        cap_pa = p.max_residual_floors * p.pressure_per_floor_pa
        if self.stage == "waiting_door":
            self._decide_without_door(t, stop, top, cap_pa)
            return
        if self.stage != "weighing":
            return
        # Floors the car does not serve stay in the denominator: a stop that one of them explains
        # as well (a wrong served list, a model failure) is not confirmed.
        every = self._posterior(stop, t, list(self.level_of))
        if every and every[0].floor_id not in served and every[0].posterior > 0.5:
            lv = self.level_of[every[0].floor_id]
            self.reason = (
                f"elevator {eid!r} does not serve floor {every[0].floor_id!r} (level {lv}): "
                "not confirming"
            )
        elif every and every[0].floor_id != top.floor_id:
            self.reason = (
                f"weighing: floor {every[0].floor_id!r}, not served, explains it as well "
                f"({self._summary()})"
            )
        elif abs(top.residual_pa) > cap_pa:
            self.reason = (
                f"dp is {top.residual_pa / p.pressure_per_floor_pa:+.2f} floors from floor "
                f"{top.floor_id!r}: not confirming"
            )
        elif min(top.posterior, every[0].posterior) < p.min_posterior:
            self.reason = f"weighing: {self._summary()}"
        else:
            self._confirm(
                top.floor_id,
                stop,
                f"door opened at level {self.level_of[top.floor_id]} ({self._summary()})",
            )

    def _decide_without_door(self, t: float, stop: Level, top: Candidate, cap_pa: float) -> None:
        """Coming back to the floor it left needs no door (an HVAC edge looked like a departure);
        a car standing still for door_free_s with its door *hidden* (people in front of the
        lidar; never when the door is seen closed) is at a floor: decided at a stricter
        posterior."""
        p = self.params
        still_s = t - self._stop_t[0]
        back = top.floor_id == self.f0 and still_s >= p.min_evidence_s
        hidden = self._door_closed_t is None or t - self._door_closed_t > p.door_free_s
        strict = 1.0 - 0.1 * (1.0 - p.min_posterior)
        free = still_s >= p.door_free_s and hidden and top.posterior >= strict
        if not (
            (back or free) and top.posterior >= p.min_posterior and abs(top.residual_pa) <= cap_pa
        ):
            return
        every = self._posterior(stop, t, list(self.level_of))
        if every and every[0].floor_id == top.floor_id and every[0].posterior >= p.min_posterior:
            level = self.level_of[top.floor_id]
            why = f"stopped {still_s:.0f} s at level {level}, door not seen"
            self._confirm(top.floor_id, stop, "back at the floor it left" if back else why)

    def _posterior(self, stop: Level, t: float, floors: list[str]) -> list[Candidate]:
        p, ref = self.params, self._ref
        k = self._k_at(ref.value_pa)
        h0 = self.height_of[self.f0]
        dh = np.array([self.height_of[f] - h0 for f in floors])
        calib = self.k_sd * np.abs(dh)
        drift = p.drift_rate_pa_s * max(0.0, t - ref.t_mid_s)
        sd_rel = np.sqrt(stop.sd_pa**2 + ref.sd_pa**2 + calib**2 + drift**2)
        base, ref_tr, sd_abs = self._base, None, sd_rel
        if base is not None:
            ref_tr = ref.value_pa + k * h0 - base.at(ref.t_mid_s)
            drift_b = 0.5 * p.drift_rate_pa_s * max(0.0, t - base.t0_s)
            sd_abs = np.sqrt(stop.sd_pa**2 + base.sd_pa**2 + calib**2 + drift_b**2)
            if (
                abs(ref_tr) > 2 * p.transient_pa
            ):  # no transient is that large: the baseline is not credible
                ref_tr, sd_abs = None, sd_rel
        expected = {f: -k * float(d) for f, d in zip(floors, dh, strict=True)}
        return floor_posterior(
            stop.value_pa - ref.value_pa, expected, sd_rel, ref_tr, sd_abs, self.model
        )

    def _summary(self) -> str:
        if not self.best:
            return "no candidate floor"
        parts = [
            f"{c.floor_id} p={c.posterior:.3g} ({c.residual_pa:+.1f} Pa)" for c in self.best[:2]
        ]
        return ", ".join(parts)

    def _door_fresh(self, t: float) -> bool:
        return self._door_open_t is not None and t - self._door_open_t <= self.params.door_max_age_s

    def _anchor(self, floor_id: str, p0: float | None) -> None:
        self.f0, self.p0, self.provisional, self.confidence = floor_id, p0, False, 1.0
        self._track_t = self._last_t or 0.0
        self._forget()

    def _confirm(self, floor_id: str, stop: Level, why: str) -> None:
        self._fire("confirm", why)
        moved = floor_id != self.f0
        if moved and self._ref is not None:
            self._refine_k(
                stop.value_pa - self._ref.value_pa,
                self.height_of[floor_id] - self.height_of[self.f0],
            )
        self.f0, self.p0, self.provisional = floor_id, stop.value_pa, False
        self._track_t = self._last_t or 0.0
        if moved:  # keep the baseline history: b = p + k H(f) does not depend on the floor
            h = self.height_of[floor_id]
            self._recent.clear()
            for ts, ps in zip(self._stop_t, self._stop_p, strict=True):
                self._remember(ts, ps, h)
        if self._planner_floor and self._planner_floor != floor_id:
            self._planner_floor = ""  # the planner's floor is stale now

    def _k_at(self, p_pa):
        """Pa per metre at absolute pressure p and the sensor's temperature (rho = p / (R T))."""
        k = self.k_pa_m * p_pa / self.params.calibration_pressure_pa
        if self._temp_k is not None:
            k = k * (self.params.calibration_temperature_c + 273.15) / self._temp_k
        return k

    def _refine_k(self, dp_pa: float, dh_m: float) -> None:
        """One confirmed ride measures Pa per metre: -dp / dh, with the transients' spread
        (sd of a uniform +-transient_pa) as its error; gated at 3 sigma (scalar Kalman update)."""
        if abs(dh_m) < 1.5 * self.params.storey_m:
            return
        k_obs = -dp_pa / dh_m / self._k_at(self._ref.value_pa) * self.k_pa_m  # back to p_cal
        var_obs = (self.params.transient_pa / math.sqrt(3.0) / dh_m) ** 2
        var = self.k_sd**2
        if (k_obs - self.k_pa_m) ** 2 > 9.0 * (var + var_obs):
            return
        gain = var / (var + var_obs)
        self.k_pa_m += gain * (k_obs - self.k_pa_m)
        self.k_sd = math.sqrt((1 - gain) * var)

    def _after_gap(self, pressure_pa: float) -> None:
        if (
            self.stage == "at_floor"
            and self.p0 is not None
            and abs(pressure_pa - self.p0) < 0.35 * self.params.pressure_per_floor_pa
        ):
            return
        if self.stage != "unknown":
            self._fire("lose", "long gap in the pressure stream: reference may be stale")

    def _fire(self, event: str, reason: str) -> None:
        self.chart.send(event)
        self.stage = self.chart.leaf()
        self.reason = reason
        if self.stage == "unknown":
            self.f0, self.p0, self.provisional, self.confidence = "", None, False, 0.0
            self._forget()
            self._ref = self._base = None

    # -- output ---------------------------------------------------------------------------------
    def estimate(self) -> FloorEstimate:
        ref = self.p0
        p_hat = self._win.mean(self.params.mean_window_s) if self._win.p else 0.0
        dp = (p_hat - ref) if (ref is not None and self._win.p) else 0.0
        common = dict(
            moving=self._moving,
            reference_pa=ref,
            delta_pa=dp,
            elevator_id=self.elevator_id,
            state=self.stage,
            reason=self.reason,
        )
        if self.stage == "at_floor":
            return FloorEstimate(
                self.f0,
                self.level_of[self.f0],
                confirmed=True,
                confidence=self.confidence,
                **common,
            )
        if (
            self.state in (RideStage.RIDING, RideStage.STOPPED)
            and self._ref is not None
            and self._win.p
        ):
            floor, conf = self._running(p_hat)
            return FloorEstimate(
                "", self.level_of[floor], confirmed=False, confidence=conf, **common
            )
        return FloorEstimate("", None, **common)

    def _running(self, p_hat: float) -> tuple[str, float]:
        """The nearest floor to the running pressure, and how far inside its half-storey it is."""
        k, h0 = self._k_at(self._ref.value_pa), self.height_of[self.f0]
        h = h0 - (p_hat - self._ref.value_pa) / k
        floor = min(self.height_of, key=lambda f: abs(self.height_of[f] - h))
        if self.best and self.state == RideStage.STOPPED:
            return self.best[0].floor_id, self.best[0].posterior
        return floor, max(0.0, 1.0 - 2.0 * abs(self.height_of[floor] - h) / self.params.storey_m)
