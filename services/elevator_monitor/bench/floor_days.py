"""Simulated days of elevator rides for the floor monitor: bench and tests.

Each day: a building of 10 floors with storeys of their own heights (a 4.5-6 m lobby storey,
3.4-4.4 m above: 40-71 Pa per storey), listed in the building file to within 3 cm; a barometer
with 1.5-4 Pa of noise at 10 Hz; the day's pressure (base 101325 +- 1500 Pa, a linear drift of
up to +-500 Pa/day, a barometric tide) and air temperature (19-25 C), air density from both
(ideal gas, as the hw_bridge barometer) while the monitor was calibrated to 0.5 % at 101325 Pa
and 21 C and reads the barometer's temperature (3 C self-heating, +-0.5 C from day to day); HVAC
transients (+-12 Pa pulses, 0.3-5 s edges, 3-60 s long, about one every two minutes, overlapping
at random); a pulse at every door opening and closing (3-6 Pa of random sign decaying in 1 s, as
the hw_bridge barometer model); and about 20 rides of 1-9 floors with trapezoidal car motion
(1-2.5 m/s, 0.6-1.2 m/s^2). A quarter of the rides stop on the way at a floor nobody asked for
(a wrong-floor stop); 6 % of rides restart the monitor in mid-ride.

The task planner is played as the real one behaves: it reports the floor the monitor last
confirmed (so a wrong confirmation would propagate), its phase (``wait_car``, ``enter``,
``ride``, ``go_to_destination``), and after a restart (monitor unknown) an operator gives the
floor once the robot is out of the car. Door events reach the monitor 0.3 s late (the door
monitor's debounce).

Scoring, at the end of every stop's door dwell: ``floor_accuracy`` = share of stops (rides
without a restart; a wrong-floor stop counts as a ride of its own) where the monitor reports
the true floor, confirmed; ``floor_wrong`` = confirmations of another floor than the car's, at
any time, scored stop or not (must be 0);
``floor_unconfirmed_stops`` = stops still weighing or refused when the door closed;
``floor_confirm_s`` = time from the door starting to open to the confirmation (median, p95);
``floor_accuracy_fixed_reference`` = the floor from a reference pressure taken once at the
start of the day (what drift does without re-anchoring); ``restart_guesses`` = outputs of a
floor (confirmed or estimated) after a mid-ride restart before the monitor could re-anchor
(must be 0); ``floor_us_per_sample`` = median time of one FloorMonitor.on_pressure.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from services.elevator_monitor.config import MonitorConfig
from services.elevator_monitor.core_floor import FloorMonitor

DT_S = 0.1
N_FLOORS = 10
G_MPS2 = 9.80665
R_DRY = 287.05  # J / (kg K), as hw_bridge core_sensors
CAL_PRESSURE_PA, CAL_TEMPERATURE_C = 101325.0, 21.0  # the day the monitor was calibrated
SENSOR_BIAS_C = 3.0  # the barometer chip reads warmer than the air (self-heating)
DOOR_DELAY_S = 0.3
DOOR_PULSE_PA = (3.0, 6.0)  # hw_bridge BarometerSim.door_transient_pa x U(0.5, 1)
DOOR_PULSE_S = 1.0  # its decay time constant
DEBUG = False  # print each missed stop to stderr


def storey_heights(rng: np.random.Generator, n_floors: int = N_FLOORS) -> np.ndarray:
    """Height [m] of each level 1..n above level 1: a tall lobby storey, then 3.4-4.4 m each."""
    storeys = np.concatenate(([rng.uniform(4.5, 6.0)], rng.uniform(3.4, 4.4, n_floors - 2)))
    return np.concatenate(([0.0], np.cumsum(storeys)))


class _Day:
    """Builds one day's timeline as per-sample arrays."""

    def __init__(self, rng: np.random.Generator, heights_m: np.ndarray) -> None:
        self.rng = rng
        self.H = heights_m  # H[level - 1]
        self.z: list[float] = []
        self.door: list[bool] = []
        self.phase: list[str] = []
        self.stop_floor: list[int] = []  # level whose dwell ends at this sample, else 0
        self.restart: list[bool] = []

    def hold(self, seconds: float, level: int, door: bool, phase: str) -> None:
        n = max(1, int(seconds / DT_S))
        self.z += [float(self.H[level - 1])] * n
        self.door += [door] * n
        self.phase += [phase] * n
        self.stop_floor += [0] * n
        self.restart += [False] * n

    def move(self, a: int, b: int) -> None:
        rng = self.rng
        vmax, acc = float(rng.uniform(1.0, 2.5)), float(rng.uniform(0.6, 1.2))
        za, zb = float(self.H[a - 1]), float(self.H[b - 1])
        dist = abs(zb - za)
        t_acc = min(vmax / acc, math.sqrt(dist / acc))
        v = acc * t_acc
        t_cruise = max(0.0, (dist - acc * t_acc**2) / v)
        total = 2 * t_acc + t_cruise
        sign = 1.0 if b > a else -1.0
        for t in np.arange(0.0, total, DT_S):
            if t < t_acc:
                s = 0.5 * acc * t * t
            elif t < t_acc + t_cruise:
                s = 0.5 * acc * t_acc**2 + v * (t - t_acc)
            else:
                td = total - t
                s = dist - 0.5 * acc * td * td
            self.z.append(za + sign * s)
            self.door.append(False)
            self.phase.append("ride")
            self.stop_floor.append(0)
            self.restart.append(False)

    def stop(self, level: int, phase: str, scored: bool = True) -> None:
        rng = self.rng
        self.hold(float(rng.uniform(0.5, 1.5)), level, False, phase)
        self.hold(float(rng.uniform(3.0, 8.0)), level, True, phase)
        if scored:
            self.stop_floor[-1] = level

    def level_at(self, i: int) -> int:
        return int(np.argmin(np.abs(self.H - self.z[i]))) + 1


def _hvac(rng: np.random.Generator, t: np.ndarray) -> np.ndarray:
    out = np.zeros_like(t)
    n = rng.poisson((t[-1] - t[0]) / 120.0)
    for t0 in rng.uniform(t[0], t[-1], n):
        amp, edge, dur = rng.uniform(-12, 12), rng.uniform(0.3, 5.0), rng.uniform(3.0, 60.0)
        up = np.clip((t - t0) / edge, 0, 1)
        down = np.clip((t0 + dur - t) / edge, 0, 1)
        out += amp * (0.5 - 0.5 * np.cos(np.pi * np.minimum(up, down)))
    return out


def _door_pulses(rng: np.random.Generator, t: np.ndarray, door: np.ndarray) -> np.ndarray:
    out = np.zeros_like(t)
    for i in np.flatnonzero(np.diff(door.astype(np.int8))) + 1:
        amp = float(rng.uniform(*DOOR_PULSE_PA)) * float(rng.choice([-1.0, 1.0]))
        seg = slice(i, min(len(t), i + int(8 * DOOR_PULSE_S / DT_S)))
        out[seg] += amp * np.exp(-(t[seg] - t[i]) / DOOR_PULSE_S)
    return out


def _plan_rides(
    rng: np.random.Generator, day: _Day, rides: int, restart_p: float, wrong_stop_p: float
) -> int:
    """Appends the day's rides to ``day``; returns the level the car starts the day at."""
    level = int(rng.integers(1, N_FLOORS + 1))
    start_level = level
    for _ in range(rides):
        day.hold(float(rng.uniform(10.0, 180.0)), level, False, "wait_car")
        day.stop(level, "enter", scored=False)
        target = level
        while target == level:
            target = int(rng.integers(max(1, level - 9), min(N_FLOORS, level + 9) + 1))
        legs = [target]
        if abs(target - level) >= 2 and rng.random() < wrong_stop_p:
            lo, hi = sorted((level, target))
            legs = [int(rng.integers(lo + 1, hi)), target]
        ride_start = len(day.z)
        for leg in legs:
            day.move(level, leg)
            day.stop(leg, "ride")
            level = leg
        if rng.random() < restart_p:
            day.restart[int(rng.integers(ride_start, len(day.z) - 40))] = True
        day.hold(2.0, level, False, "go_to_destination")
    return start_level


@dataclass(frozen=True)
class _Weather:
    """The day's barometer trace [Pa] per sample and the parts it was made of."""

    t: np.ndarray  # [s]
    p: np.ndarray  # what the barometer reads
    base: float
    drift: np.ndarray
    transient: np.ndarray  # HVAC and door pulses
    rho_g: np.ndarray  # air density times g [Pa/m]
    temperature_c: float  # the building's air today


def _weather(rng: np.random.Generator, day: _Day) -> _Weather:
    n = len(day.z)
    t = np.arange(n) * DT_S
    door = np.array(day.door)
    base = 101325.0 + rng.uniform(-1500, 1500)
    drift = rng.uniform(-500, 500) / 86400.0 * t + rng.uniform(0, 150) * np.sin(
        2 * np.pi * t / 43200.0 + rng.uniform(0, 6.3)
    )
    noise = rng.uniform(1.5, 4.0)
    transient = _hvac(rng, t) + _door_pulses(rng, t, door)
    temperature_c = rng.uniform(19.0, 25.0)
    rho_g = (base + drift) / (R_DRY * (temperature_c + 273.15)) * G_MPS2  # ideal gas, as hw_bridge
    p = base + drift + transient - rho_g * np.array(day.z) + rng.normal(0, noise, n)
    return _Weather(t, p, base, drift, transient, rho_g, temperature_c)


def _floor_params(cfg: MonitorConfig, storey_nominal: float, ppf_cal: float):
    """The monitor's params as calibrated at CAL_* with the barometer's self-heating."""
    floor = replace(
        cfg.floor,
        calibration_pressure_pa=CAL_PRESSURE_PA,
        calibration_temperature_c=CAL_TEMPERATURE_C + SENSOR_BIAS_C,
    )
    return replace(
        cfg, floor=floor, pressure_per_floor_pa=ppf_cal, calibration_file=""
    ).floor_params(storey_m=storey_nominal)


def simulate_day(
    rng: np.random.Generator,
    cfg: MonitorConfig,
    rides: int = 20,
    restart_p: float = 0.06,
    wrong_stop_p: float = 0.25,
) -> dict:
    """One day; returns counts for the scores in the module docstring."""
    H = storey_heights(rng)
    storey_nominal = float(H[-1] / (N_FLOORS - 1))  # the building file's floor_height_m
    day = _Day(rng, H)
    start_level = _plan_rides(rng, day, rides, restart_p, wrong_stop_p)
    wx = _weather(rng, day)
    k_cal = CAL_PRESSURE_PA / (R_DRY * (CAL_TEMPERATURE_C + 273.15)) * G_MPS2
    # calibrated to 0.5 % on another day
    ppf_cal = k_cal * storey_nominal * (1.0 + rng.normal(0, 0.005))
    # the barometer's own temperature: the air's plus a self-heating bias (the same at
    # calibration) and a day's wander
    sensor_temp_c = (
        wx.temperature_c + SENSOR_BIAS_C + rng.normal(0, 0.5) + rng.normal(0, 0.05, len(day.z))
    )
    params = _floor_params(cfg, storey_nominal, ppf_cal)
    levels = {str(lv): lv for lv in range(1, N_FLOORS + 1)}
    heights_file = {
        str(lv): float(H[lv - 1] + (rng.normal(0, 0.03) if lv > 1 else 0.0))
        for lv in levels.values()
    }
    served = {"A": frozenset(levels)}

    def fresh() -> FloorMonitor:
        m = FloorMonitor(levels, served, params, heights_file)
        m.start(str(start_level))
        return m

    replay = _Replay(day, wx, cfg, fresh, start_level, ppf_cal)
    return replay.run(sensor_temp_c)


class _Replay:
    """Feeds one day to a FloorMonitor as the node and the planner would; counts the scores."""

    def __init__(
        self,
        day: _Day,
        wx: _Weather,
        cfg: MonitorConfig,
        fresh: Callable[[], FloorMonitor],
        start_level: int,
        ppf_cal: float,
    ) -> None:
        self.day, self.wx, self.cfg, self.fresh = day, wx, cfg, fresh
        self.start_level, self.ppf_cal = start_level, ppf_cal
        self.mon = fresh()
        self.out: dict = dict(
            rides=0,
            right=0,
            wrong=0,
            fixed_right=0,
            restart_rides=0,
            restart_guesses=0,
            unconfirmed=0,
            refused=0,
            confirm_s=[],
            us=[],
        )
        self.planner_floor = str(start_level)
        self.p_fixed = float(np.mean(wx.p[:10]))
        self.door_prev = self.door_seen = False
        self.door_events: list[tuple[float, bool]] = []
        self.muted_until = -1.0
        self.restarted = False  # since a restart, until re-anchored by the operator
        self.opened_at = 0.0
        self.confirmed_at: float | None = None
        self.was_confirmed = True

    def run(self, sensor_temp_c: np.ndarray) -> dict:
        for i in range(len(self.day.z)):
            self._step(i, float(self.wx.t[i]), float(sensor_temp_c[i]))
        return self.out

    def _step(self, i: int, ti: float, temp_c: float) -> None:
        day, out = self.day, self.out
        if day.restart[i]:
            self.mon, self.restarted = self.fresh(), True
            self.muted_until = ti + self.cfg.startup_wait_s
        self._feed_door(i, ti)
        phase = day.phase[i]
        if i % 5 == 0:
            self._feed_task(i, ti, phase)
        t0 = time.perf_counter()
        est = self.mon.on_pressure(int(ti * 1e9), float(self.wx.p[i]), temp_c)
        out["us"].append((time.perf_counter() - t0) * 1e6)
        if est.confirmed and not self.was_confirmed:
            self._on_confirmation(i, ti, est.floor_id)
        self.was_confirmed = est.confirmed
        if self.restarted and ti >= self.muted_until and (est.confirmed or est.floor_id):
            out["restart_guesses"] += 1
        if phase == "go_to_destination" and est.confirmed and not self.restarted:
            self.planner_floor = est.floor_id
        lv = day.stop_floor[i]
        if lv:
            self._score_stop(i, lv, est)

    def _feed_door(self, i: int, ti: float) -> None:
        """The door state as the door monitor reports it: DOOR_DELAY_S late, at scan rate."""
        door = self.day.door[i]
        if door != self.door_prev:
            self.door_events.append((ti + DOOR_DELAY_S, door))
            self.door_prev = door
            self.opened_at = ti if door else self.opened_at
        while self.door_events and self.door_events[0][0] <= ti:
            self.door_seen = self.door_events.pop(0)[1]
        self.mon.on_door(int(ti * 1e9), "open" if self.door_seen else "closed", "A")

    def _feed_task(self, i: int, ti: float, phase: str) -> None:
        if phase == "go_to_destination" and self.restarted and self.mon.state.value == "unknown":
            # an operator tells the floor
            self.planner_floor, self.restarted = str(self.day.level_at(i)), False
        self.mon.on_task(int(ti * 1e9), phase, self.planner_floor, "A")

    def _on_confirmation(self, i: int, ti: float, floor_id: str) -> None:
        self.confirmed_at = ti
        # any confirmation, scored stop or not, must be the floor the car stands at
        if not self.restarted and floor_id != str(self.day.level_at(i)):
            self.out["wrong"] += 1
            if DEBUG:
                print(
                    f"WRONG confirmation {floor_id} at level {self.day.level_at(i)}: "
                    f"{self.mon.reason}",
                    file=sys.stderr,
                )

    def _score_stop(self, i: int, lv: int, est) -> None:
        out = self.out
        if self.restarted:
            out["restart_rides"] += 1
            return
        out["rides"] += 1
        ok = est.confirmed and est.floor_id == str(lv)
        out["right"] += ok
        out["unconfirmed"] += not est.confirmed
        out["refused"] += self.mon.stage in ("weighing", "refused")  # declined to guess
        if ok and self.confirmed_at is not None and self.confirmed_at >= self.opened_at:
            out["confirm_s"].append(self.confirmed_at - self.opened_at)
        if DEBUG and not ok:
            self._print_miss(i, lv)
        p = self.wx.p
        fixed = self.start_level + round(
            -(float(np.mean(p[i - 10 : i])) - self.p_fixed) / self.ppf_cal
        )
        out["fixed_right"] += fixed == lv

    def _print_miss(self, i: int, lv: int) -> None:
        mon, wx = self.mon, self.wx
        ref, bl = mon._ref, mon._base
        j = int(ref.t_mid_s / DT_S)
        k0 = int(self.opened_at / DT_S)
        ref_tr = b_err = None
        if bl:
            ref_tr = ref.value_pa + mon.params.pa_per_m * mon.height_of[mon.f0] - bl.at(ref.t_mid_s)
            b_err = bl.at(ref.t_mid_s) - wx.base - wx.drift[j]
        print(
            f"miss {lv} {mon.reason} | c_ref {wx.transient[j]:+.1f} "
            f"c_stop {np.median(wx.transient[k0:i]):+.1f} "
            f"ref_tr_est {ref_tr} "
            f"B_err {b_err} ref_sd {ref.sd_pa:.2f} n {ref.n} "
            f"k_err {mon._k_at(ref.value_pa) / wx.rho_g[j] - 1:+.4f}",
            file=sys.stderr,
        )


def run_floor(cfg: MonitorConfig, days: int, seed: int) -> dict:
    rng = np.random.default_rng(seed + 1000)
    tot: dict = {}
    for _ in range(days):
        for k, v in simulate_day(rng, cfg).items():
            tot[k] = tot.get(k, [] if isinstance(v, list) else 0) + v
    rides = max(1, tot["rides"])
    cs = np.array(tot["confirm_s"]) if tot["confirm_s"] else np.zeros(1)
    return {
        "floor_accuracy": round(tot["right"] / rides, 5),
        "rides": tot["rides"],
        "floor_wrong": int(tot["wrong"]),
        "floor_unconfirmed_stops": int(tot["unconfirmed"]),
        "floor_refused_stops": int(tot["refused"]),
        "floor_confirm_s_median": round(float(np.median(cs)), 2),
        "floor_confirm_s_p95": round(float(np.percentile(cs, 95)), 2),
        "floor_accuracy_fixed_reference": round(tot["fixed_right"] / rides, 5),
        "restart_rides": int(tot["restart_rides"]),
        "restart_guesses": int(tot["restart_guesses"]),
        "floor_us_per_sample": round(float(np.median(tot["us"])), 1),
        "floor_us_per_sample_p95": round(float(np.percentile(tot["us"], 95)), 1),
        "floor_days": days,
    }
