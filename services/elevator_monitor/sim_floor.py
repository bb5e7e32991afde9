"""Simulated days of elevator rides for the floor monitor: bench and tests.

Each day: a building of 10 floors (storey height 3.6-4.4 m, so 42-52 Pa per floor), a monitor
calibrated to within about 1 %, a barometer with 1.5-3.5 Pa of noise at 10 Hz, the day's
pressure (base 101325 +- 1500 Pa, a linear drift of up to +-500 Pa/day, a barometric tide),
HVAC transients (+-12 Pa pulses, 0.3-5 s edges, 3-60 s long), and about 20 rides of 1-9 floors
with trapezoidal car motion (1-2.5 m/s, 0.6-1.2 m/s^2). A quarter of the rides stop on the way
at a floor nobody asked for (a wrong-floor stop); 6 % of rides restart the monitor in mid-ride.

The task planner is played as the real one behaves: it reports the floor the monitor last
confirmed (so a wrong confirmation would propagate), its phase (``wait_car``, ``enter``,
``ride``, ``go_to_destination``), and after a restart (monitor unknown) an operator gives the
floor once the robot is out of the car. Door events reach the monitor 0.3 s late (the door
monitor's debounce).

Scoring, at the end of every stop's door dwell: ``floor_accuracy`` = share of stops (rides
without a restart; a wrong-floor stop counts as a ride of its own) where the monitor reports
the true floor, confirmed; ``floor_accuracy_fixed_reference`` = the same estimate with the
reference pressure taken once at the start of the day (what drift does without re-anchoring);
``restart_guesses`` = outputs of a floor (confirmed or estimated) after a mid-ride restart
before the monitor could re-anchor (must be 0).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from services.elevator_monitor.config import MonitorConfig
from services.elevator_monitor.core_floor import FloorMonitor

DT_S = 0.1
N_FLOORS = 10
RHO_G = 11.8  # air density x gravity near sea level [Pa/m]
DOOR_DELAY_S = 0.3
DEBUG = False  # print each missed stop to stderr


class _Day:
    """Builds one day's timeline as per-sample arrays."""

    def __init__(self, rng: np.random.Generator, storey_m: float) -> None:
        self.rng = rng
        self.h = storey_m
        self.z: list[float] = []
        self.door: list[bool] = []
        self.phase: list[str] = []
        self.stop_floor: list[int] = []  # level whose dwell ends at this sample, else 0
        self.restart: list[bool] = []

    def hold(self, seconds: float, level: int, door: bool, phase: str) -> None:
        n = max(1, int(seconds / DT_S))
        self.z += [level * self.h] * n
        self.door += [door] * n
        self.phase += [phase] * n
        self.stop_floor += [0] * n
        self.restart += [False] * n

    def move(self, a: int, b: int) -> None:
        rng = self.rng
        vmax, acc = float(rng.uniform(1.0, 2.5)), float(rng.uniform(0.6, 1.2))
        dist = abs(b - a) * self.h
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
            self.z.append(a * self.h + sign * s)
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


def _hvac(rng: np.random.Generator, t: np.ndarray) -> np.ndarray:
    out = np.zeros_like(t)
    n = rng.poisson((t[-1] - t[0]) / 120.0)
    for t0 in rng.uniform(t[0], t[-1], n):
        amp, edge, dur = rng.uniform(-12, 12), rng.uniform(0.3, 5.0), rng.uniform(3.0, 60.0)
        up = np.clip((t - t0) / edge, 0, 1)
        down = np.clip((t0 + dur - t) / edge, 0, 1)
        out += amp * (0.5 - 0.5 * np.cos(np.pi * np.minimum(up, down)))
    return out


def simulate_day(rng: np.random.Generator, cfg: MonitorConfig, rides: int = 20, restart_p: float = 0.06, wrong_stop_p: float = 0.25) -> dict:
    """One day; returns counts for the scores in the module docstring."""
    storey = float(rng.uniform(3.6, 4.4))
    ppf_true = RHO_G * storey
    day = _Day(rng, storey)
    level = int(rng.integers(1, N_FLOORS + 1))
    start_level = level
    restarts: list[int] = []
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
            i = int(rng.integers(ride_start, len(day.z) - 40))
            day.restart[i] = True
            restarts.append(i)
        day.hold(2.0, level, False, "go_to_destination")
    n = len(day.z)
    t = np.arange(n) * DT_S
    base = 101325.0 + rng.uniform(-1500, 1500)
    drift = rng.uniform(-500, 500) / 86400.0 * t + rng.uniform(0, 150) * np.sin(2 * np.pi * t / 43200.0 + rng.uniform(0, 6.3))
    noise = rng.uniform(1.5, 3.5)
    p = base + drift + _hvac(rng, t) - RHO_G * np.array(day.z) + rng.normal(0, noise, n)
    ppf_cal = ppf_true * (1.0 + rng.normal(0, 0.01))
    params = MonitorConfig(**{**cfg.__dict__, "pressure_per_floor_pa": ppf_cal, "calibration_file": ""}).floor_params()
    levels = {str(lv): lv for lv in range(1, N_FLOORS + 1)}
    served = {"A": frozenset(levels)}

    def fresh() -> FloorMonitor:
        m = FloorMonitor(levels, served, params)
        m.start(str(start_level))
        return m

    mon = fresh()
    out = dict(rides=0, right=0, fixed_right=0, restart_rides=0, restart_guesses=0, unconfirmed=0)
    planner_floor = str(start_level)
    p_fixed = None
    door_prev = door_seen = False
    door_events: list[tuple[float, bool]] = []
    muted_until = -1.0
    restarted = False  # since a restart, until re-anchored by the operator
    for i in range(n):
        ti = float(t[i])
        if day.restart[i]:
            mon, restarted, muted_until = fresh(), True, ti + cfg.startup_wait_s
        if day.door[i] != door_prev:
            door_events.append((ti + DOOR_DELAY_S, day.door[i]))
            door_prev = day.door[i]
        while door_events and door_events[0][0] <= ti:
            door_seen = door_events.pop(0)[1]
        mon.on_door(int(ti * 1e9), "open" if door_seen else "closed", "A")  # at scan rate
        phase = day.phase[i]
        if i % 5 == 0:
            if phase == "go_to_destination" and restarted and mon.state.value == "unknown":
                planner_floor, restarted = str(level_at(day, i)), False  # an operator tells the floor
            mon.on_task(int(ti * 1e9), phase, planner_floor, "A")
        est = mon.on_pressure(int(ti * 1e9), float(p[i]))
        if p_fixed is None and i >= 10:
            p_fixed = float(np.mean(p[:10]))
        if restarted and ti >= muted_until and (est.confirmed or est.floor_id):
            out["restart_guesses"] += 1
        if phase == "go_to_destination" and est.confirmed and not restarted:
            planner_floor = est.floor_id
        lv = day.stop_floor[i]
        if lv:
            if restarted:
                out["restart_rides"] += 1
                continue
            out["rides"] += 1
            out["right"] += est.confirmed and est.floor_id == str(lv)
            out["unconfirmed"] += not est.confirmed
            if DEBUG and not (est.confirmed and est.floor_id == str(lv)):
                print("miss", lv, est, mon.state, file=sys.stderr)
            fixed = start_level + round(-(float(np.mean(p[i - 10:i])) - p_fixed) / ppf_cal)
            out["fixed_right"] += fixed == lv
    return out


def level_at(day: _Day, i: int) -> int:
    return round(day.z[i] / day.h)


def run_floor(cfg: MonitorConfig, days: int, seed: int) -> dict:
    rng = np.random.default_rng(seed + 1000)
    tot: dict[str, int] = {}
    for _ in range(days):
        for k, v in simulate_day(rng, cfg).items():
            tot[k] = tot.get(k, 0) + int(v)
    tot = {k: tot.get(k, 0) for k in ("rides", "right", "fixed_right", "unconfirmed", "restart_rides", "restart_guesses")}
    rides = max(1, tot["rides"])
    return {
        "floor_accuracy": round(tot["right"] / rides, 5),
        "rides": tot["rides"],
        "floor_accuracy_fixed_reference": round(tot["fixed_right"] / rides, 5),
        "floor_unconfirmed_stops": tot["unconfirmed"],
        "restart_rides": tot["restart_rides"],
        "restart_guesses": tot["restart_guesses"],
        "floor_days": days,
    }
