"""Validation of both monitors against the hw_bridge in-process World (``core_world.World``).

Two robots in one simulated building with its people, elevators and sensors (lidar ray-cast
against the map, door panels and legs; barometer with weather, door pulses and noise):

- ``rider`` stands in a back corner of a car facing its door and rides it: whenever the car is
  idle it presses a random other floor (people call the car too). Its door monitor looks out of the
  car; its floor monitor starts from the car's floor and gets the door monitor's state, as in the
  node. Pa per floor is the building file's prior (no calibration), per-floor heights from the
  building file (``Building.height_of``).
- ``watcher`` stands in a hallway 1.5 m in front of another car's door, facing it.

Both get the true pose (``truth_robot``) as their ``nav/pose``. Door truth is
``Car.door_opening_at(floor)`` (0 closed, 1 open, between: a transition, not scored); an
``unknown`` is right where people hide >= 25 % of the door's angular width from the laser
(legs near the line of sight, within 0.6 m beyond the door line). Floor truth is the car's floor
at the end of every door dwell after the car moved (``world_rides``), scored as in ``sim_floor``;
``world_floor_wrong`` counts every confirmation of a floor the car is not at, at any time.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from services.elevator_monitor.config import MonitorConfig
from services.elevator_monitor.core_door import DoorMonitor
from services.elevator_monitor.core_floor import FloorMonitor

OCCLUDED_TRUTH = 0.25
WARMUP_S = 15.0  # the robot presses no button before its floor monitor has a reference
# 10 Hz scans and pressure (the sensors run at 20 Hz; this halves the bench's time)
SCAN_PERIOD_S = 0.1


def _occluded_share(world, floor_id: str, laser: tuple[float, float], door) -> float:
    """Share of the door's angular width (seen from the laser) hidden by people near the line."""
    lx, ly = laser
    a_l = math.atan2(door.left[1] - ly, door.left[0] - lx)
    a_r = math.atan2(door.right[1] - ly, door.right[0] - lx)
    lo, width = min(a_l, a_r), abs(_wrap(a_l - a_r))
    if abs(a_l - a_r) > math.pi:
        lo = max(a_l, a_r)
    if width < 1e-6:
        return 0.0
    nx, ny = door.inward_normal
    cx, cy = door.center
    s_laser = (lx - cx) * nx + (ly - cy) * ny
    hidden = np.zeros(64, bool)
    grid = lo + width * (np.arange(64) + 0.5) / 64
    for _, px, py in world.visible_people(floor_id):
        d = math.hypot(px - lx, py - ly)
        s_p = (px - cx) * nx + (py - cy) * ny
        if d < 0.3 or (s_p - s_laser) * -np.sign(s_laser) > abs(s_laser) + 0.6:
            continue  # on the laser, or well beyond the door line
        half = math.asin(min(1.0, 0.3 / d))
        a = math.atan2(py - ly, px - lx)
        hidden |= np.abs(np.array([_wrap(g - a) for g in grid])) < half
    return float(hidden.mean())


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class _Watch:
    """One robot's door monitor (and, for the rider, floor monitor) with its scores."""

    def __init__(
        self, world, robot: str, eid: str, cfg: MonitorConfig, floor: FloorMonitor | None
    ) -> None:
        b = world.building
        self.world, self.robot, self.eid, self.cfg = world, robot, eid, cfg
        self.door = DoorMonitor(
            {e.id: dict(e.stops) for e in b.elevators.values()}, cfg.door, cfg.debounce_scans
        )
        self.floor = floor
        self.scored = self.right = self.false_open = self.unknown = 0
        self.latencies: list[int] = []
        self._half_at: int | None = None
        self._opened = False
        self._hidden = False
        self._i = 0

    def scan(self) -> None:
        w, st = self.world, self.world.robot_state(self.robot)
        s = w.scan(self.robot)
        car = w.cars[self.eid]
        opening = car.door_opening_at(st.floor_id)
        rep = self.door.update(
            s.ranges,
            s.angle_min,
            s.angle_increment,
            s.range_min,
            s.range_max,
            s.mount.as_tuple(),
            (st.x, st.y, st.yaw),
            st.floor_id,
            self.eid,
        )
        t_ns = w.stamp_ns
        if self.floor is not None:
            self.floor.on_door(t_ns, rep.state, rep.elevator_id)
        i, self._i = self._i, self._i + 1
        if opening <= 0.0 and rep.state == "open":
            self.false_open += 1
        door = w.building.elevators[self.eid].stops.get(st.floor_id)
        if door is None:
            return
        c, s_ = math.cos(st.yaw), math.sin(st.yaw)
        mx, my, _ = s.mount.as_tuple()
        laser = (st.x + c * mx - s_ * my, st.y + s_ * mx + c * my)
        # latency: scans from half open until "open" (openings hidden by people are not timed)
        if opening >= 0.5 and self._half_at is None and not self._opened:
            self._half_at, self._hidden = i, False
        if self._half_at is not None:
            self._hidden |= _occluded_share(w, st.floor_id, laser, door) >= OCCLUDED_TRUTH
            if rep.state == "open":
                if not self._hidden:
                    self.latencies.append(i - self._half_at)
                self._half_at, self._opened = None, True
        if opening <= 0.0:
            self._half_at, self._opened = None, False
        label = "closed" if opening <= 0.0 else "open" if opening >= 1.0 else ""
        if not label:
            return
        self.scored += 1
        self.unknown += rep.state == "unknown"
        ok = rep.state == label
        if not ok and rep.state == "unknown":
            ok = _occluded_share(w, st.floor_id, laser, door) >= OCCLUDED_TRUTH
        self.right += ok


class _FloorScore:
    """The rider's floor monitor scored at the end of every door dwell after the car moved."""

    def __init__(self, fm: FloorMonitor, car, label: str) -> None:
        self.fm, self.car, self.label = fm, car, label
        self.rides = self.right = self.wrong = self.refused = 0
        self._last_scored_z: float | None = car.z
        self._phase_prev = car.phase
        self._was_confirmed = True

    def observe(self, est) -> None:
        car, fm = self.car, self.fm
        # any confirmation, not only at dwell ends
        if est.confirmed and not self._was_confirmed and est.floor_id != car.at_floor:
            self.wrong += 1
            print(
                f"world {self.label}: WRONG confirmation {est.floor_id} "
                f"(car at {car.at_floor}): {fm.reason}",
                file=sys.stderr,
            )
        self._was_confirmed = est.confirmed
        if self._phase_prev == "open" and car.phase == "closing" and car.at_floor is not None:
            if self._last_scored_z is None or abs(car.z - self._last_scored_z) > 0.5:
                self._score_stop(est)
                self._last_scored_z = car.z
        self._phase_prev = car.phase

    def _score_stop(self, est) -> None:
        car, fm = self.car, self.fm
        ok = est.confirmed and est.floor_id == car.at_floor
        self.rides += 1
        self.right += ok
        self.refused += not est.confirmed
        if not ok:
            print(
                f"world {self.label}: stop at {car.at_floor}: "
                f"{est.floor_id or '-'} {fm.stage} {fm.reason}",
                file=sys.stderr,
            )


def _add_robots(world) -> tuple[str, str, str]:
    """The rider in a back corner of the car with the most stops (people can still board),
    facing its door; the watcher 1.5 m in front of another car's door on another floor.
    Returns the rider's car, the watcher's car and the rider's start floor."""
    eids = sorted(world.cars, key=lambda e: -len(world.cars[e].stops))
    eid = eids[0]
    car = world.cars[eid]
    start = car.at_floor or car.stops[0]
    stop = world.floors[start].cars[eid]
    x, y = stop.interior_point(1.0, 0.0)
    world.add_robot("rider", pose=(start, x, y, stop.frame.yaw + math.pi))
    watch_eid = eids[1] if len(eids) > 1 else eid
    watch_floor = [f for f in world.cars[watch_eid].stops if f != start][:1] or [start]
    ws = world.floors[watch_floor[0]].cars[watch_eid]
    hx, hy = ws.hall_point(1.5)
    world.add_robot("watcher", pose=(watch_floor[0], hx, hy, ws.frame.yaw))
    return eid, watch_eid, start


def _floor_monitor(world, cfg: MonitorConfig, start: str, eid: str) -> FloorMonitor:
    """The building file's prior Pa per floor and heights; started at the car's floor."""
    b = world.building
    levels = {f.id: f.level for f in b.floors.values()}
    served = {e.id: frozenset(e.stops) for e in b.elevators.values()}
    heights = {f: b.height_of(f) for f in b.floors}
    fm = FloorMonitor(
        levels, served, cfg.floor_params(b.pressure_per_floor_pa, b.floor_height_m), heights
    )
    fm.start(start)
    # which car (a planner "ride" this early would revoke the start floor)
    fm.on_task(world.stamp_ns, "enter", "", eid)
    return fm


def run_world(
    building_path: str | Path, cfg: MonitorConfig, seed: int, sim_s: float, label: str
) -> dict:
    """One building: the rider and the watcher for ``sim_s`` simulated seconds."""
    from services.hw_bridge.core_world import World

    world = World.from_files(building_path, None, seed=seed, robot=None)
    eid, watch_eid, start = _add_robots(world)
    car = world.cars[eid]
    fm = _floor_monitor(world, cfg, start, eid)
    rider = _Watch(world, "rider", eid, cfg, fm)
    watcher = _Watch(world, "watcher", watch_eid, cfg, None)
    rng = np.random.default_rng(seed + 17)
    dt = world.cfg.physics_dt_s
    steps_per_scan = max(1, round(SCAN_PERIOD_S / dt))
    score = _FloorScore(fm, car, label)
    n_steps = int(sim_s / dt)
    for k in range(n_steps):
        if (
            k * dt > WARMUP_S
            and car.phase == "closed"
            and car.at_floor is not None
            and not car.has_calls()
            and rng.random() < 0.05
        ):
            world.press_car(eid, str(rng.choice([f for f in car.stops if f != car.at_floor])))
        world.step(dt)
        if k % steps_per_scan:
            continue
        rider.scan()
        watcher.scan()
        pr = world.pressure("rider")
        score.observe(fm.on_pressure(world.stamp_ns, pr.pressure_pa, pr.temperature_c))
    lat = rider.latencies + watcher.latencies
    return {
        "door_scans": rider.scored + watcher.scored,
        "door_right": rider.right + watcher.right,
        "door_inside_scans": rider.scored,
        "door_inside_right": rider.right,
        "door_unknown": rider.unknown + watcher.unknown,
        "false_open": rider.false_open + watcher.false_open,
        "latencies": lat,
        "rides": score.rides,
        "right": score.right,
        "wrong": score.wrong,
        "refused": score.refused,
        "pa_per_m": round(fm.k_pa_m, 3),
        "sim_s": sim_s,
    }


def run_world_set(
    cfg: MonitorConfig,
    seed: int,
    gdc_building: str | Path | None,
    sim_s: float,
    gen_floors: int = 10,
) -> dict:
    """The World validation set: the real GDC building (if given and present) and a generated
    one."""
    import tempfile

    from services.hw_bridge.generator import generate_building

    per: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        sets = []
        if gdc_building and Path(gdc_building).exists():
            sets.append(("gdc", Path(gdc_building)))
        sets.append(
            (f"generated_{gen_floors}", generate_building(tmp, floors=gen_floors, seed=seed))
        )
        for label, path in sets:
            print(f"world: {label} ({sim_s:g} s) ...", file=sys.stderr)
            per[label] = run_world(path, cfg, seed, sim_s, label)
    tot = {
        k: sum(r[k] for r in per.values())
        for k in (
            "door_scans",
            "door_right",
            "door_inside_scans",
            "door_inside_right",
            "door_unknown",
            "false_open",
            "rides",
            "right",
            "wrong",
            "refused",
        )
    }
    lat = np.array([x for r in per.values() for x in r["latencies"]] or [0])
    return {
        "world_door_accuracy": round(tot["door_right"] / max(1, tot["door_scans"]), 5),
        "world_door_accuracy_inside": round(
            tot["door_inside_right"] / max(1, tot["door_inside_scans"]), 5
        ),
        "world_door_unknown_rate": round(tot["door_unknown"] / max(1, tot["door_scans"]), 5),
        "world_door_scans_scored": tot["door_scans"],
        "world_false_open": tot["false_open"],
        "world_door_latency_scans": float(np.percentile(lat, 95)),
        "world_door_openings_timed": int(sum(len(r["latencies"]) for r in per.values())),
        "world_floor_accuracy": round(tot["right"] / max(1, tot["rides"]), 5),
        "world_rides": tot["rides"],
        "world_floor_wrong": tot["wrong"],
        "world_floor_refused_stops": tot["refused"],
        "world_by_building": {
            k: {
                "door_accuracy": round(r["door_right"] / max(1, r["door_scans"]), 5),
                "rides": r["rides"],
                "floor_accuracy": round(r["right"] / max(1, r["rides"]), 5),
                "pa_per_m_learned": r["pa_per_m"],
            }
            for k, r in per.items()
        },
    }
