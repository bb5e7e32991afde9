"""The people of the whole building and their errands (see ``core_people`` for the models).

A person's errand is a small explicit state machine, one transition table per tick:
``pause -> walk -> pause`` on its floor, or ``pause -> to_elevator -> wait_car -> board -> ride
-> exit -> walk`` to another floor (the elevator states live in ``core_crowd_car``).

Progress, not speed: every state that moves a person towards something keeps the best
distance to go so far (the route length left for a walker, the straight distance to a spot for
the others); when it has not shrunk by ``PROGRESS_M`` for ``stall_s`` the person re-plans
(another goal, another waiting spot, the next car, riding on). Social forces jitter a stuck
person, so its speed says nothing about whether it gets anywhere.
"""

from __future__ import annotations

import math
from collections import Counter, deque

import numpy as np

from services.hw_bridge.core_crowd_car import CarRules
from services.hw_bridge.core_crowd_geometry import in_door_zone, via_doorway
from services.hw_bridge.core_elevator import Car
from services.hw_bridge.core_people import (
    BuildingGrids,
    Person,
    RobotBody,
    RoutePlanner,
)
from services.hw_bridge.core_sim_floor import FloorSim
from services.hw_bridge.core_social import social_step_building
from services.hw_bridge.sim_config import PeopleSim

_SHIRTS = [
    (180, 40, 40),
    (40, 70, 160),
    (40, 130, 60),
    (200, 170, 40),
    (90, 90, 90),
    (230, 230, 230),
    (120, 50, 140),
    (220, 110, 30),
]
_PANTS = [(30, 30, 40), (60, 60, 70), (40, 50, 90), (110, 90, 60), (20, 20, 20)]
_SKIN = [(241, 194, 125), (224, 172, 105), (198, 134, 66), (141, 85, 36), (255, 219, 172)]
PROGRESS_M = 0.1  # the distance to go must shrink by this much to count as progress
ARRIVE_M = 0.35  # a walker this close to its route's end is there
NEAR_CAR_M = (
    -3.0,
    -0.6,
)  # depth band in front of a door where a stalled walker to it waits instead
MAX_REPLANS = 3  # re-plans of one walk before the person settles for where it is (or gives up)


class Crowd(CarRules):
    def __init__(self, floors: dict[str, FloorSim], cars: dict[str, Car], cfg: PeopleSim) -> None:
        self.floors, self.cars, self.cfg = floors, cars, cfg
        self.planners = {fid: RoutePlanner(f, cfg.radius_m) for fid, f in floors.items()}
        self.grids = BuildingGrids(floors)
        self._door_stops = [
            (fid, eid, st) for fid, f in floors.items() for eid, st in f.cars.items()
        ]
        self._closed_doors = np.array(
            [
                cars[eid].door_segments(np.array(st.door.left), np.array(st.door.right), 0.0)
                for _, eid, st in self._door_stops
            ],
            float,
        ).reshape(-1, 2, 2)
        self._closed_fi = np.repeat(
            [self.grids.index[fid] for fid, _, _ in self._door_stops], 2
        ).astype(int)
        self.people: list[Person] = []
        self._robots: dict[str, list[RobotBody]] = {}  # robots per floor, this step
        self._rooms: dict = {}  # CarRoom per (floor, car), this step
        self.counts: Counter[str] = Counter()  # what happened: errands done, re-plans, ...
        self.finished: deque[tuple[int, str, float]] = deque(
            maxlen=10000
        )  # (person, how, errand s) for benches

    def spawn(self, counts: dict[str, int], rng: np.random.Generator) -> None:
        for fid, n in counts.items():
            pl = self.planners[fid]
            if pl.nodes.size == 0:
                continue
            for _ in range(n):
                x, y = pl.xy_of(int(rng.integers(pl.nodes.size)))
                c = self.cfg
                self.people.append(
                    Person(
                        len(self.people) + 1,
                        fid,
                        x,
                        y,
                        float(rng.uniform(*c.speed_mps)),
                        float(rng.uniform(*c.height_m)),
                        _SHIRTS[int(rng.integers(len(_SHIRTS)))],
                        _PANTS[int(rng.integers(len(_PANTS)))],
                        _SKIN[int(rng.integers(len(_SKIN)))],
                        yaw=float(rng.uniform(-math.pi, math.pi)),
                        gait_phase=float(rng.uniform(0, 2 * math.pi)),
                        timer_s=float(rng.uniform(0, self.cfg.pause_s[1])),
                    )
                )

    def on_floor(self, fid: str) -> list[Person]:
        return [p for p in self.people if p.floor_id == fid and p.state != "ride"]

    # -- progress ----------------------------------------------------------------------------------
    @staticmethod
    def _aim(p: Person, target: tuple[float, float] | None, state: str | None = None) -> None:
        """A new target (and state): the progress clock starts again."""
        p.target, p.best_to_go_m, p.stall_s = target, math.inf, 0.0
        if state is not None:
            p.state, p.replans = state, 0 if state != p.state else p.replans

    @staticmethod
    def _progress(p: Person, to_go_m: float, dt_s: float) -> float:
        """Seconds since the distance to go last shrank by ``PROGRESS_M`` (waiting one's turn at
        a doorway is not being stuck)."""
        if p.after_you:
            p.stall_s = 0.0
        elif to_go_m < p.best_to_go_m - PROGRESS_M:
            p.best_to_go_m, p.stall_s = to_go_m, 0.0
        else:
            p.stall_s += dt_s
        return p.stall_s

    def _finish(self, p: Person, how: str, why: str = "") -> None:
        self.counts[how] += 1
        if why:
            self.counts[f"{how}: {why}"] += 1
        self.finished.append((p.id, how, p.errand_s))
        p.errand_s = 0.0

    # -- errands -----------------------------------------------------------------------------------
    def _set_route(self, p: Person, route: list[tuple[float, float]], state: str) -> None:
        rest = [0.0] * len(route)
        for i in range(len(route) - 2, -1, -1):
            rest[i] = rest[i + 1] + math.dist(route[i], route[i + 1])
        p.route, p.route_i, p.route_rest_m = route, 0, rest
        self._aim(p, None, state)

    def _new_errand(self, p: Person, rng: np.random.Generator) -> None:
        fl = self.floors[p.floor_id]
        choices = [e for e in fl.cars if len(self.cars[e].stops) > 1]
        if choices and rng.random() < self.cfg.elevator_fraction:
            car = self.cars[choices[int(rng.integers(len(choices)))]]
            dests = [f for f in car.stops if f != p.floor_id]
            p.errand_s = 0.0
            if self._rides_to(p, dests[int(rng.integers(len(dests)))], rng, car.id):
                return
        self._walk_somewhere(p, rng)

    def _rides_to(self, p: Person, dest: str, rng: np.random.Generator, eid: str = "") -> bool:
        """Walk to a car of this floor serving ``dest`` (``eid``, else another than the last one
        taken when there is one) to ride there. False (and nothing planned) if none is reachable."""
        fl = self.floors[p.floor_id]
        serving = [e for e in fl.cars if dest in self.cars[e].heights]
        if not eid and serving:
            fresh = [e for e in serving if e != p.elevator] or serving
            eid = fresh[int(rng.integers(len(fresh)))]
        if eid not in serving:
            self._finish(p, "errand_abandoned", "no car to the floor")
            self._walk_somewhere(p, rng)
            return False
        goal = fl.cars[eid].hall_point(float(rng.uniform(1.0, 2.0)), float(rng.uniform(-1.0, 1.0)))
        route = self.planners[p.floor_id].route((p.x, p.y), goal, self._robot_discs(p.floor_id))
        if not route:
            return False
        p.elevator, p.dest_floor = eid, dest
        self._set_route(p, route, "to_elevator")
        return True

    def _robot_discs(self, floor_id: str) -> list[tuple[float, float, float]]:
        """The robots of a floor as discs a route keeps out of: its corners' circle, a body and
        a hand's breadth."""
        return [
            (r.x, r.y, math.hypot(r.half_length_m, r.half_width_m) + self.cfg.radius_m + 0.1)
            for r in self._robots.get(floor_id, [])
        ]

    def walk_to(self, p: Person, goal: tuple[float, float]) -> bool:
        """Send ``p`` walking to ``goal`` on its floor, round the robots there where it can;
        False (nothing changed) if the goal is out of reach."""
        route = self.planners[p.floor_id].route((p.x, p.y), goal, self._robot_discs(p.floor_id))
        if route:
            self._set_route(p, route, "walk")
        return bool(route)

    def _walk_somewhere(self, p: Person, rng: np.random.Generator) -> None:
        pl = self.planners[p.floor_id]
        locs = [v for v in self.floors[p.floor_id].locations.values()]
        goal = None
        if locs and rng.random() < 0.5:
            lx, ly, _ = locs[int(rng.integers(len(locs)))]
            goal = (lx + float(rng.uniform(-0.5, 0.5)), ly + float(rng.uniform(-0.5, 0.5)))
        avoid = self._robot_discs(p.floor_id)
        route = pl.route((p.x, p.y), goal, avoid) if goal else None
        if not route:
            goal = pl.reachable_sample((p.x, p.y), rng)
            route = pl.route((p.x, p.y), goal, avoid) if goal else None
        p.elevator = p.dest_floor = ""
        p.exit_any = False
        if route:
            self._set_route(p, route, "walk")
        else:
            self._aim(p, None, "pause")
            p.timer_s = float(rng.uniform(*self.cfg.pause_s))

    def _steer(self, p: Person) -> tuple[float, float]:
        """Steering point: a target, or the route point about 1 m ahead."""
        p.after_you = False
        if p.target is not None:
            if p.elevator and p.state in ("board", "exit", "wait_car"):
                stop = self.floors[p.floor_id].cars[p.elevator]
                if p.state != "wait_car" and self._doorway_turn_of_another(p, stop):
                    p.after_you = True
                    return (p.x, p.y)  # "after you": one at a time through the door
                aim = via_doorway(stop, (p.x, p.y), p.target)
                room = self._room(p.floor_id, stop) if p.state != "wait_car" else None
                wp = (
                    room.waypoint(stop.to_car(p.x, p.y), stop.to_car(*aim))
                    if room is not None
                    else None
                )
                if wp is not None:  # round a robot standing in the straight way
                    pt = stop.frame.apply(np.array(wp))
                    return float(pt[0]), float(pt[1])
                return aim
            return p.target
        while p.route_i < len(p.route) - 1 and math.dist((p.x, p.y), p.route[p.route_i]) < 1.0:
            p.route_i += 1
        return p.route[p.route_i] if p.route else (p.x, p.y)

    def _doorway_turn_of_another(self, p: Person, stop) -> bool:
        """Someone else of this car, nearer the door line on the same side and close by, goes
        through first (people leaving before people boarding)."""

        def to_pass(
            q: Person,
        ) -> float:  # how far q still is from the door line, on its way through
            d = stop.to_car(q.x, q.y)[0]
            return d if q.state == "exit" else -d

        mine = to_pass(p)
        if mine < 0:  # already through
            return False
        for q in self.people:
            if (
                q is p
                or q.elevator != p.elevator
                or q.floor_id != p.floor_id
                or q.state not in ("board", "exit")
            ):
                continue
            theirs = to_pass(q)
            if theirs < 0 or math.dist((p.x, p.y), (q.x, q.y)) > 1.2:
                continue
            if (q.state == "exit") != (p.state == "exit"):
                if q.state == "exit":
                    return True  # let them out first
                continue
            if (theirs, q.id) < (mine, p.id):
                return True
        return False

    # -- the tick ----------------------------------------------------------------------------------
    def door_walls(self) -> tuple[np.ndarray, np.ndarray]:
        """The panels of every car door in the building that is not open (NaN rows for an open
        one) and their floors' indices: walls to walkers."""
        segs = self._closed_doors.copy()
        for i, (fid, eid, st) in enumerate(self._door_stops):
            opening = self.cars[eid].door_opening_at(fid)
            if opening > 0.0:
                panels = self.cars[eid].door_segments(
                    np.array(st.door.left), np.array(st.door.right), opening
                )
                segs[2 * i : 2 * i + 2] = panels if len(panels) else np.nan
        return segs, self._closed_fi

    def step(
        self, dt_s: float, robots: dict[str, list[RobotBody]], rng: np.random.Generator
    ) -> None:
        """Advance every person by ``dt_s``; ``robots``: robot bodies per floor."""
        self._robots, self._rooms = robots, {}
        for p in self.people:
            if p.elevator:
                p.errand_s += dt_s
            self._transition(p, dt_s, rng)
        walkers = [p for p in self.people if p.state != "ride"]
        if not walkers:
            return
        goals = np.array(
            [
                self._steer(p)
                if p.state != "pause" and (p.state != "wait_car" or p.target)
                else (p.x, p.y)
                for p in walkers
            ]
        )
        squeeze = np.array(  # getting into or out of a car, or walking on after a stall
            [
                (
                    p.state in ("board", "exit")
                    and bool(p.elevator)
                    and self.floors[p.floor_id].cars[p.elevator].contains(p.x, p.y, -0.5)
                )
                or (p.state in ("walk", "to_elevator") and p.replans > 0)
                for p in walkers
            ]
        )
        keep_out = np.array([p.state not in ("board", "exit") for p in walkers])
        social_step_building(
            self.grids,
            walkers,
            goals,
            robots,
            self.cfg.radius_m,
            dt_s,
            squeeze,
            self.door_walls(),
            keep_out,
        )

    def _transition(self, p: Person, dt_s: float, rng: np.random.Generator) -> None:
        s = p.state
        if s != "ride" and self._shut_in_a_car(p):
            return
        if s == "pause":
            p.timer_s -= dt_s
            if p.timer_s <= 0:
                self._new_errand(p, rng)
            else:
                self._stand_clear(p, rng)
        elif s in ("walk", "to_elevator"):
            self._step_walking(p, dt_s, rng)
        elif s == "wait_car":
            self._step_waiting(p, dt_s, rng)
        elif s == "board":
            self._step_boarding(p, dt_s, rng)
        elif s == "ride":
            self._step_riding(p, rng)
        elif s == "exit":
            self._step_exiting(p, dt_s, rng)

    def _shut_in_a_car(self, p: Person) -> bool:
        """Someone still inside a car whose door has shut rides with it (out at the next stop it
        can, when it is not its own car going its way)."""
        for eid, stop in self.floors[p.floor_id].cars.items():
            if abs(p.x - stop.frame.x) > 2.5 or abs(p.y - stop.frame.y) > 2.5:
                continue
            if stop.contains(p.x, p.y) and self.cars[eid].door_opening_at(p.floor_id) == 0.0:
                own = p.elevator == eid and bool(p.dest_floor)
                if not own:
                    dest = p.dest_floor if p.dest_floor in self.cars[eid].heights else p.floor_id
                    p.elevator, p.dest_floor, p.exit_any = eid, dest, True
                self._start_riding(p, stop, press=own)
                self.counts["shut_in_a_car"] += 1
                return True
        return False

    def _step_walking(self, p: Person, dt_s: float, rng: np.random.Generator) -> None:
        """Along the route; at its end pause (walk) or call the car and wait (to_elevator). No
        progress for ``stall_s``: near the door wait there (its spot is taken), else re-plan."""
        if not p.route:
            self._walk_somewhere(p, rng)
            return
        end = p.route[-1]
        if math.dist((p.x, p.y), end) < ARRIVE_M:
            self._arrive(p, rng)
            return
        i = min(p.route_i, len(p.route) - 1)
        to_go = math.dist((p.x, p.y), p.route[i]) + p.route_rest_m[i]
        if self._progress(p, to_go, dt_s) <= self.cfg.stall_s:
            return
        p.replans += 1
        if p.state == "to_elevator":
            d = self.floors[p.floor_id].cars[p.elevator].to_car(p.x, p.y)[0]
            if NEAR_CAR_M[0] < d < NEAR_CAR_M[1] or p.replans > MAX_REPLANS:
                self._arrive(p, rng)  # near enough: wait here
            elif not self._rides_to(p, p.dest_floor, rng, p.elevator):
                self._finish(p, "errand_abandoned", "no way to the car")
                self._walk_somewhere(p, rng)
            self.counts["replan_to_elevator"] += 1
        elif to_go < 1.5 or p.replans > MAX_REPLANS:
            self._arrive(p, rng)  # as near as it gets: stop here
        else:
            replans = p.replans
            self._walk_somewhere(p, rng)
            p.replans = replans
            self.counts["replan_walk"] += 1

    def _arrive(self, p: Person, rng: np.random.Generator) -> None:
        if p.state == "walk":
            self._aim(p, None, "pause")
            p.timer_s = float(rng.uniform(*self.cfg.pause_s))
        else:
            self._press_hall(p)
            self._aim(p, None, "wait_car")
            p.timer_s, p.shut_s = 0.0, 0.0

    def _stand_clear(self, p: Person, rng: np.random.Generator) -> None:
        """Someone standing about keeps out of a doorway, and out of the way of a robot coming out
        of an open car."""
        for eid, stop in self.floors[p.floor_id].cars.items():
            if abs(p.x - stop.frame.x) > 3.5 or abs(p.y - stop.frame.y) > 3.5:
                continue  # (far from this door: nothing to keep clear of)
            car = self.cars[eid]
            opened = car.at_floor == p.floor_id and car.phase != "closed"
            robot_out = opened and (
                self._robot_in_car(p.floor_id, stop) or self._robot_in_doorway(p.floor_id, stop)
            )
            if robot_out:
                self._clear_exit_lane(p, stop)
            elif in_door_zone(stop, p.x, p.y, 0.6):
                p.target = self._waiting_spot(p, stop, rng)
            else:
                continue
            side, p.target = p.target, None
            if side is not None and not self.floors[p.floor_id].is_blocked(np.array([side])).any():
                self._set_route(p, [side], "walk")  # a few steps aside, then stand again
            return
