"""The simulated crowd alone (no robot services, no bus): does any car door stay open, or any
person stay stuck, while a robot body stands where missions leave robots?

Per seed: the generated office building (``--floors``), the default sim file's people (4 a
floor), ``--hours`` of simulated time stepped as fast as the core goes, with a robot body (a
parked 0.6 x 0.6 m robot, never moving) in each of five places in turn, an equal share of the
time each: in car A at its front corner (beside the door), in its middle, at its back, in its
doorway (just inside the door line, the door closing in front of it), and in the hall 1 m in
front of car A's door on one floor. A robot in a car rides with it.

Measured (``liftnav bench crowd --json``), per place and overall:
- ``errands_completed``: elevator errands that ended at their destination floor;
- ``door_hold_max_s``: the longest a car door was not closed (a span ends once it has stayed
  shut for 1 s: a door closing and reopening at once is still one stop);
- ``stalled_person_max_s``: the longest any person stayed within 0.5 m of one spot while it
  should have been getting somewhere (walking to a place or a car, boarding, getting out) or
  while it stood in a doorway (within 0.4 m of a door line, in front of the opening); riding,
  pausing and waiting away from the doors pause the clock;
- ``livelocks``: door spans and stalls longer than 90 s;
plus errand times, nudged doors, riders a robot shut in, and the crowd's re-plans by kind.
Targets: livelocks 0, door_hold_max_s <= 35, stalled_person_max_s <= 60.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[3]
PLACES = ("car_front_corner", "car_middle", "car_back", "doorway", "hall_front")
LIVELOCK_S = 90.0
SAMPLE_S = 0.1
STALL_MOVE_M = 0.5
# A door span ends when the door has stayed shut this long (a reopen at once is the same stop).
DOOR_SHUT_S = 1.0
MOVING = ("walk", "to_elevator", "board", "exit")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--floors", type=int, default=10, help="floors of the generated building (default 10)"
    )
    p.add_argument(
        "--seeds", type=int, default=10, help="seeds, one building and crowd each (default 10)"
    )
    p.add_argument("--first-seed", type=int, default=100, help="first seed (default 100)")
    p.add_argument(
        "--hours",
        type=float,
        default=2.0,
        help="simulated hours per seed, shared by the places (default 2)",
    )
    p.add_argument(
        "--places",
        default=",".join(PLACES),
        help=f"comma-separated, in turn (default {','.join(PLACES)})",
    )
    p.add_argument(
        "--sim",
        default=str(REPO / "deploy" / "sim" / "default.yaml"),
        help="sim file (default deploy/sim/default.yaml)",
    )
    p.add_argument("--people", type=int, help="people per floor (default: the sim file's)")
    p.add_argument(
        "--elevator-fraction",
        type=float,
        help="share of errands by elevator (default: the sim file's)",
    )
    p.add_argument(
        "--jobs", type=int, default=1, help="seeds run in parallel processes (default 1)"
    )
    p.add_argument("--out-dir", default="runs/bench_crowd", help="where the generated buildings go")


def _park_pose(world, place: str, hall_floor: str) -> tuple[str, float, float, float] | None:
    """Where the robot body goes for ``place`` (None: not now, the car is busy or someone
    stands there)."""
    eid = sorted(world.cars)[0]
    car = world.cars[eid]
    st = world.robot_state("r1")
    hl, hw = st.params.length_m / 2, st.params.width_m / 2
    if place == "hall_front":
        fid = hall_floor
        d, lat, facing_hall = -1.0, 0.0, False
    else:
        if car.at_floor is None or car.phase != "closed" or world.crowd.riders(eid):
            return None  # (into an empty car standing shut at a floor)
        fid = car.at_floor
        stop = world.floors[fid].cars[eid]
        d, lat = {
            "car_front_corner": (0.1 + hl + 0.05, stop.width_m / 2 - hw - 0.05),
            "car_middle": (stop.depth_m / 2, 0.0),
            "car_back": (stop.depth_m - hl - 0.05, 0.0),
            "doorway": (hl + 0.07, 0.0),
        }[place]
        facing_hall = True
    stop = world.floors[fid].cars[eid]
    x, y = stop.from_car(d, lat)
    if place == "hall_front" and car.door_opening_at(fid) > 0.0:
        return None  # (not into the way of people getting in or out)
    if any(
        p.floor_id == fid and p.state != "ride" and math.hypot(p.x - x, p.y - y) < 1.2
        for p in world.crowd.people
    ):
        return None
    return fid, x, y, stop.frame.yaw + (math.pi if facing_hall else 0.0)


class _Meter:
    """Door spans, person stalls and errands of one place's share of a run."""

    def __init__(self, world) -> None:
        self.w = world
        self.open_s = dict.fromkeys(world.cars, 0.0)
        self.closed_s = dict.fromkeys(world.cars, 0.0)
        self.door_max_s, self.livelocks, self.nudges = 0.0, 0, 0
        self.was_nudging = dict.fromkeys(world.cars, False)
        self.anchor: dict[int, tuple[str, float, float]] = {}
        self.stall: dict[int, float] = {}
        self.stall_max_s = 0.0
        self.shut_in: dict[int, float] = {}
        self.shut_in_max_s = 0.0
        self.errand_s: list[float] = []
        self.abandoned = 0
        self.counts0 = Counter(world.crowd.counts)
        self.worst: dict = {}

    def sample(self, dt_s: float) -> None:
        w = self.w
        for eid, car in w.cars.items():
            if car.phase != "closed":
                self.open_s[eid] += dt_s
                self.closed_s[eid] = 0.0
                if self.open_s[eid] > LIVELOCK_S and self.open_s[eid] - dt_s <= LIVELOCK_S:
                    self.livelocks += 1
                if self.open_s[eid] > self.door_max_s:
                    self.door_max_s = self.open_s[eid]
                    self.worst["door"] = {"car": eid, "floor": car.at_floor, "t_s": round(w.t_s, 1)}
            else:
                self.closed_s[eid] += dt_s
                if self.closed_s[eid] >= DOOR_SHUT_S:
                    self.open_s[eid] = 0.0
            self.nudges += car.nudging and not self.was_nudging[eid]
            self.was_nudging[eid] = car.nudging
        for p in w.crowd.people:
            self._stall(p, dt_s)
        while w.crowd.finished:
            _, how, errand_s = w.crowd.finished.popleft()
            if how == "errand_done":
                self.errand_s.append(errand_s)
            else:
                self.abandoned += 1

    def _stall(self, p, dt_s: float) -> None:
        from services.hw_bridge.core_crowd_geometry import in_door_zone

        if p.state == "ride":
            self.shut_in[p.id] = self.shut_in.get(p.id, 0.0) + dt_s if p.exit_any else 0.0
            self.shut_in_max_s = max(self.shut_in_max_s, self.shut_in[p.id])
            return
        a = self.anchor.get(p.id)
        if a is None or a[0] != p.floor_id or math.hypot(p.x - a[1], p.y - a[2]) > STALL_MOVE_M:
            self.anchor[p.id], self.stall[p.id] = (p.floor_id, p.x, p.y), 0.0
            return
        stops = [
            s
            for s in self.w.floors[p.floor_id].cars.values()
            if abs(p.x - s.frame.x) < 2.0 and abs(p.y - s.frame.y) < 2.0
        ]
        if p.state in MOVING or any(in_door_zone(s, p.x, p.y, 0.4) for s in stops):
            s = self.stall[p.id] = self.stall[p.id] + dt_s
            if s > LIVELOCK_S and s - dt_s <= LIVELOCK_S:
                self.livelocks += 1
            if s > self.stall_max_s:
                self.stall_max_s = s
                self.worst["stall"] = {
                    "person": p.id,
                    "state": p.state,
                    "floor": p.floor_id,
                    "t_s": round(self.w.t_s, 1),
                }

    def result(self) -> dict:
        replans = Counter(self.w.crowd.counts)
        replans.subtract(self.counts0)
        return {
            "errands_completed": len(self.errand_s),
            "errands_abandoned": self.abandoned,
            "errand_s_median": round(statistics.median(self.errand_s), 1)
            if self.errand_s
            else None,
            "errand_s_max": round(max(self.errand_s), 1) if self.errand_s else None,
            "door_hold_max_s": round(self.door_max_s, 1),
            "stalled_person_max_s": round(self.stall_max_s, 1),
            "livelocks": self.livelocks,
            "nudged_doors": self.nudges,
            "rider_shut_in_max_s": round(self.shut_in_max_s, 1),
            "crowd_events": {
                k: v
                for k, v in sorted(replans.items())
                if v and k not in ("errand_done", "errand_abandoned")
            },
            "worst": self.worst,
        }


def run_seed(seed: int, args: argparse.Namespace) -> dict:
    """One seed: every place in turn; per place the meter's result."""
    from services.hw_bridge.core_world import World
    from services.hw_bridge.generator import generate_building

    out = Path(args.out_dir) / f"building_{args.floors}_{seed}"
    building = out / "building.yaml"
    if not building.exists():
        generate_building(out, floors=args.floors, seed=seed)
    sim = yaml.safe_load(Path(args.sim).read_text()) or {}
    sim["seed"] = seed
    sim.setdefault("camera", {})["enabled"] = False
    people = sim.setdefault("people", {})
    if args.people is not None:
        people["per_floor"] = args.people
    if args.elevator_fraction is not None:
        people["elevator_fraction"] = args.elevator_fraction
    people["on_robot_floor"] = -1
    sim_path = out / f"crowd_sim_{seed}.yaml"
    sim_path.write_text(yaml.safe_dump(sim, sort_keys=False))
    world = World.from_files(building, sim_path, seed=seed, robot="r1")
    floors = world.building.floor_ids_by_level()
    hall_floor = floors[seed % len(floors)]
    dt = world.cfg.physics_dt_s
    places = [p for p in args.places.split(",") if p]
    share_s = args.hours * 3600.0 / len(places)
    results = {}
    every = max(1, int(round(SAMPLE_S / dt)))
    for place in places:
        t0, wall0 = world.t_s, time.monotonic()
        meter, parked, i = _Meter(world), False, 0
        while world.t_s - t0 < share_s:
            if not parked:
                pose = _park_pose(world, place, hall_floor)
                if pose is not None:
                    st = world.robot_state("r1")
                    st.floor_id, st.x, st.y, st.yaw = pose
                    st.in_elevator, st.riding = "", False
                    parked = True
            world.step(dt)
            i += 1
            if i % every == 0:
                meter.sample(every * dt)
        res = meter.result()
        res["parked"] = parked
        results[place] = res
        print(
            f"[bench crowd] seed {seed} {place}: {share_s / 60:.0f} sim min "
            f"in {time.monotonic() - wall0:.0f} s: "
            f"{res['errands_completed']} errands, door max {res['door_hold_max_s']} s, "
            f"stall max {res['stalled_person_max_s']} s, "
            f"livelocks {res['livelocks']}",
            file=sys.stderr,
            flush=True,
        )
    return {"seed": seed, "places": results}


def _combine(parts: list[dict]) -> dict:
    errands = sum(p["errands_completed"] for p in parts)
    meds = [p["errand_s_median"] for p in parts if p["errand_s_median"] is not None]
    maxes = [p["errand_s_max"] for p in parts if p["errand_s_max"] is not None]
    events: Counter[str] = Counter()
    for p in parts:
        events.update(p["crowd_events"])
    return {
        "errands_completed": errands,
        "errands_abandoned": sum(p["errands_abandoned"] for p in parts),
        "errand_s_median": round(statistics.median(meds), 1) if meds else None,
        "errand_s_max": max(maxes) if maxes else None,
        "door_hold_max_s": max(p["door_hold_max_s"] for p in parts),
        "stalled_person_max_s": max(p["stalled_person_max_s"] for p in parts),
        "livelocks": sum(p["livelocks"] for p in parts),
        "nudged_doors": sum(p["nudged_doors"] for p in parts),
        "rider_shut_in_max_s": max(p["rider_shut_in_max_s"] for p in parts),
        "crowd_events": dict(sorted(events.items())),
    }


def run(args: argparse.Namespace) -> dict:
    from shared.cli import CliError

    places = [p for p in args.places.split(",") if p]
    bad = [p for p in places if p not in PLACES]
    if bad or not places:
        raise CliError(
            f"--places: unknown {', '.join(bad) or '(none)'}; use some of {', '.join(PLACES)}"
        )
    if args.seeds < 1 or args.hours <= 0 or not 2 <= args.floors <= 99 or args.jobs < 1:
        raise CliError("use --seeds >= 1, --hours > 0, --floors 2..99 and --jobs >= 1")
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    wall0, cpu0 = time.monotonic(), time.process_time()
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as ex:
            runs = list(ex.map(run_seed, seeds, [args] * len(seeds)))
    else:
        runs = [run_seed(s, args) for s in seeds]
    per_place = {pl: _combine([r["places"][pl] for r in runs]) for pl in places}
    overall = _combine([r["places"][pl] for r in runs for pl in places])
    targets_met = (
        overall["livelocks"] == 0
        and overall["door_hold_max_s"] <= 35.0
        and overall["stalled_person_max_s"] <= 60.0
    )
    return {
        "floors": args.floors,
        "seeds": seeds,
        "sim_hours_per_seed": args.hours,
        "places": places,
        **overall,
        "targets_met": targets_met,
        "per_place": per_place,
        "runs": runs,
        "wall_s": round(time.monotonic() - wall0, 1),
        "cpu_s_this_process": round(time.process_time() - cpu0, 1),
    }
