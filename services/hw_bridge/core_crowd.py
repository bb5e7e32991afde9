"""The people of the whole building and their errands (see ``core_people`` for the models).

A person's errand is a small explicit state machine, one transition table per tick:
``pause -> walk -> pause`` on its floor, or ``pause -> to_elevator -> wait_car -> board -> ride
-> exit -> walk`` to another floor.
"""

from __future__ import annotations

import math

import numpy as np

from services.hw_bridge.core_elevator import Car
from services.hw_bridge.core_people import CAR_CAPACITY, Person, RoutePlanner, social_step
from services.hw_bridge.core_sim_floor import FloorSim
from services.hw_bridge.sim_config import PeopleSim

_SHIRTS = [(180, 40, 40), (40, 70, 160), (40, 130, 60), (200, 170, 40), (90, 90, 90), (230, 230, 230), (120, 50, 140), (220, 110, 30)]
_PANTS = [(30, 30, 40), (60, 60, 70), (40, 50, 90), (110, 90, 60), (20, 20, 20)]
_SKIN = [(241, 194, 125), (224, 172, 105), (198, 134, 66), (141, 85, 36), (255, 219, 172)]
WAIT_GIVE_UP_S = 240.0
BOARD_MIN_DEPTH_M = 0.5  # riders stand at least this far past the door line (clear of the doorway)
STALL_SPEED_MPS, STALL_S = 0.05, 3.0  # a walker this slow this long near its goal stops there
DOORWAY_MARGIN_M = 0.25  # walkers pass the door line at least this far from a jamb
YIELD_LATERAL_M = 0.9  # where a boarding person steps aside to, off the door's axis
ROBOT_DOORWAY_M = 0.6  # a robot centre this close to the door line is passing through it
ROBOT_HALF_WIDTH_M = 0.35  # of a robot, for the room it leaves in a car
BOARD_STALL_S = 4.0  # a boarder stuck outside the car this long gives up on this car
BOARD_CROWDED_S = 8.0  # ... unless the car is too full to get there this long after stepping in
ROBOT_EXIT_GRACE_S = 8.0  # people waiting give a robot in the open car this long to come out first
RIDER_AT_SPOT_M = 0.2  # a boarder this close to its spot stops there
RIDER_GAP_M = 0.65  # a boarder's spot at least this far from a robot in the car (centre to centre)
EXIT_STALL_S = 6.0  # a rider stuck this long on its way out of the car stays on (and holds the door no more)
EXIT_CLEAR_M = 0.8  # a rider this far out in front of the door line has left the car (stops holding it)
EXIT_LANE_M = 0.45  # waiting people keep this far beside the opening while someone comes out


class Crowd:
    def __init__(self, floors: dict[str, FloorSim], cars: dict[str, Car], cfg: PeopleSim) -> None:
        self.floors, self.cars, self.cfg = floors, cars, cfg
        self.planners = {fid: RoutePlanner(f, cfg.radius_m) for fid, f in floors.items()}
        self.people: list[Person] = []
        self._robots: dict[str, list[tuple[float, float]]] = {}  # robot positions per floor, this step

    def spawn(self, counts: dict[str, int], rng: np.random.Generator) -> None:
        for fid, n in counts.items():
            pl = self.planners[fid]
            if pl.nodes.size == 0:
                continue
            for _ in range(n):
                x, y = pl.xy_of(int(rng.integers(pl.nodes.size)))
                c = self.cfg
                self.people.append(Person(
                    len(self.people) + 1, fid, x, y, float(rng.uniform(*c.speed_mps)), float(rng.uniform(*c.height_m)),
                    _SHIRTS[int(rng.integers(len(_SHIRTS)))], _PANTS[int(rng.integers(len(_PANTS)))], _SKIN[int(rng.integers(len(_SKIN)))],
                    yaw=float(rng.uniform(-math.pi, math.pi)), gait_phase=float(rng.uniform(0, 2 * math.pi)),
                    timer_s=float(rng.uniform(0, self.cfg.pause_s[1]))))

    # -- queries ------------------------------------------------------------------------------------
    def riders(self, eid: str) -> list[Person]:
        return [p for p in self.people if p.state == "ride" and p.elevator == eid]

    def on_floor(self, fid: str) -> list[Person]:
        return [p for p in self.people if p.floor_id == fid and p.state != "ride"]

    def holds_door(self, eid: str, fid: str) -> bool:
        """Someone is boarding, leaving, or about to board this car at this floor."""
        car = self.cars[eid]
        for p in self.people:
            if p.elevator != eid:
                continue
            if p.state in ("board", "exit") and p.floor_id == fid:
                return True
            if p.state == "ride" and p.dest_floor == fid and not p.gave_up_car:
                return True
            if (p.state == "wait_car" and p.floor_id == fid and self._wants(p, car) and len(self.riders(eid)) < CAR_CAPACITY
                    and not p.gave_up_car and not self._robot_fills_car(fid, self.floors[fid].cars[eid])):
                return True  # about to board (not one who gave this car up, nor beside a robot filling it)
        return False

    def rider_xy(self, p: Person, fid: str) -> tuple[float, float]:
        """A rider's position in floor ``fid``'s frame (through that floor's car frame)."""
        f = self.floors[fid].cars[p.elevator].frame
        pt = f.apply(np.array(p.car_xy))
        return float(pt[0]), float(pt[1])

    def _wants(self, p: Person, car: Car) -> bool:
        need = 1 if car.heights[p.dest_floor] > car.heights[p.floor_id] else -1
        return car.direction in (0, need)

    # -- errands ------------------------------------------------------------------------------------
    def _new_errand(self, p: Person, rng: np.random.Generator) -> None:
        fl = self.floors[p.floor_id]
        choices = [e for e in fl.cars if len(self.cars[e].stops) > 1]
        if choices and rng.random() < self.cfg.elevator_fraction:
            eid = choices[int(rng.integers(len(choices)))]
            car = self.cars[eid]
            dests = [f for f in car.stops if f != p.floor_id]
            p.elevator, p.dest_floor = eid, dests[int(rng.integers(len(dests)))]
            stop = fl.cars[eid]
            goal = stop.hall_point(float(rng.uniform(1.0, 2.0)), float(rng.uniform(-1.0, 1.0)))
            route = self.planners[p.floor_id].route((p.x, p.y), goal)
            if route:
                p.route, p.route_i, p.state = route, 0, "to_elevator"
                return
        self._walk_somewhere(p, rng)

    def _walk_somewhere(self, p: Person, rng: np.random.Generator) -> None:
        pl = self.planners[p.floor_id]
        locs = [v for v in self.floors[p.floor_id].locations.values()]
        goal = None
        if locs and rng.random() < 0.5:
            lx, ly, _ = locs[int(rng.integers(len(locs)))]
            goal = (lx + float(rng.uniform(-0.5, 0.5)), ly + float(rng.uniform(-0.5, 0.5)))
        route = pl.route((p.x, p.y), goal) if goal else None
        if not route:
            goal = pl.reachable_sample((p.x, p.y), rng)
            route = pl.route((p.x, p.y), goal) if goal else None
        p.elevator = p.dest_floor = ""
        if route:
            p.route, p.route_i, p.state = route, 0, "walk"
        else:
            p.state, p.timer_s = "pause", float(rng.uniform(*self.cfg.pause_s))

    def _steer(self, p: Person) -> tuple[float, float]:
        """Steering point: a target, or the route point about 1 m ahead."""
        if p.target is not None:
            if p.state in ("board", "exit") and p.elevator:
                stop = self.floors[p.floor_id].cars[p.elevator]
                if self._doorway_turn_of_another(p, stop):
                    return (p.x, p.y)  # "after you": one at a time through the door
                return _via_doorway(stop, (p.x, p.y), p.target)
            return p.target
        while p.route_i < len(p.route) - 1 and math.dist((p.x, p.y), p.route[p.route_i]) < 1.0:
            p.route_i += 1
        return p.route[p.route_i] if p.route else (p.x, p.y)

    def _doorway_turn_of_another(self, p: Person, stop) -> bool:
        """Someone else of this car, nearer the door line on the same side and close by, goes
        through first (people leaving before people boarding)."""
        def to_pass(q: Person) -> float:  # how far q still is from the door line, on its way through
            d = stop.to_car(q.x, q.y)[0]
            return d if q.state == "exit" else -d

        mine = to_pass(p)
        if mine < 0:  # already through
            return False
        for q in self.people:
            if q is p or q.elevator != p.elevator or q.floor_id != p.floor_id or q.state not in ("board", "exit"):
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

    def step(self, dt_s: float, robots: dict[str, list[tuple[float, float]]], rng: np.random.Generator) -> None:
        """Advance every person by ``dt_s``; ``robots``: robot positions per floor."""
        self._robots = robots
        for p in self.people:
            self._transition(p, dt_s, rng)
        for fid, fl in self.floors.items():
            walkers = [p for p in self.people if p.floor_id == fid and p.state != "ride"]
            if not walkers:
                continue
            goals = np.array([self._steer(p) if p.state != "pause" and (p.state != "wait_car" or p.target) else (p.x, p.y) for p in walkers])
            squeeze = np.array([p.state in ("board", "exit") and bool(p.elevator) and fl.cars[p.elevator].contains(p.x, p.y, -0.5) for p in walkers])
            social_step(fl, walkers, goals, np.array(robots.get(fid, []), float).reshape(-1, 2), self.cfg.radius_m, dt_s, squeeze)

    def _transition(self, p: Person, dt_s: float, rng: np.random.Generator) -> None:
        s = p.state
        if s == "pause":
            p.timer_s -= dt_s
            if p.timer_s <= 0:
                self._new_errand(p, rng)
            else:
                self._step_aside_for_a_robot_coming_out(p)
        elif s in ("walk", "to_elevator"):
            p.stall_s = p.stall_s + dt_s if math.hypot(p.vx, p.vy) < STALL_SPEED_MPS else 0.0
            near_car = s == "to_elevator" and -2.5 < self.floors[p.floor_id].cars[p.elevator].to_car(p.x, p.y)[0] < -0.6
            if p.route and (math.dist((p.x, p.y), p.route[-1]) < 0.35 or near_car and p.stall_s > STALL_S):  # (its spot taken)
                if s == "walk":
                    p.state, p.timer_s = "pause", float(rng.uniform(*self.cfg.pause_s))
                else:
                    self._press_hall(p)
                    p.state, p.timer_s = "wait_car", 0.0
        elif s == "wait_car":
            self._step_waiting(p, dt_s, rng)
        elif s == "board":
            self._step_boarding(p, dt_s, rng)
        elif s == "ride":
            car = self.cars[p.elevator]
            if car.at_floor != p.dest_floor:
                p.gave_up_car = False  # (a rider who could not get out tries again at the next stop there)
            if car.at_floor == p.dest_floor and car.phase == "open" and not p.gave_up_car:
                p.floor_id = p.dest_floor
                p.x, p.y = self.rider_xy(p, p.dest_floor)
                stop = self.floors[p.floor_id].cars[p.elevator]
                lat = float(rng.uniform(-0.8, 0.8))
                robot_lat = self._robot_in_front(p.floor_id, stop)
                if robot_lat is not None:  # a robot waits in front of the door: walk out past its side
                    lat = -math.copysign(float(rng.uniform(0.9, 1.3)), robot_lat if robot_lat else lat)
                p.target = stop.hall_point(float(rng.uniform(1.2, 2.0)), lat)
                p.state, p.stall_s = "exit", 0.0
            elif car.phase == "closed" and p.dest_floor not in car.car_calls and car.at_floor != p.dest_floor:
                car.press_car(p.dest_floor)
        elif s == "exit":  # out once clear of the doorway (someone may stand on the spot it headed for)
            stop = self.floors[p.floor_id].cars[p.elevator]
            p.stall_s = p.stall_s + dt_s if math.hypot(p.vx, p.vy) < STALL_SPEED_MPS else 0.0
            if p.target is None or math.dist((p.x, p.y), p.target) < 0.4 or stop.to_car(p.x, p.y)[0] < -EXIT_CLEAR_M:
                p.target = None
                self._walk_somewhere(p, rng)
            elif p.stall_s > EXIT_STALL_S and stop.contains(p.x, p.y):  # no way out (a robot between it and the door)
                p.state, p.target, p.car_xy, p.gave_up_car, p.stall_s = "ride", None, stop.to_car(p.x, p.y), True, 0.0
                p.vx = p.vy = 0.0

    def _step_waiting(self, p: Person, dt_s: float, rng: np.random.Generator) -> None:
        """At the hall: let everyone out (stepping out of their way), then board when the car is
        here, open, going our way, with room and no robot in the way."""
        car = self.cars[p.elevator]
        stop = self.floors[p.floor_id].cars[p.elevator]
        p.timer_s += dt_s
        here_open = car.at_floor == p.floor_id and car.phase == "open"
        robot_inside = here_open and self._robot_in_car(p.floor_id, stop)
        p.let_out_s = p.let_out_s + dt_s if robot_inside else 0.0
        if here_open and (self._someone_leaving(p.floor_id, p.elevator) or robot_inside and p.let_out_s < ROBOT_EXIT_GRACE_S
                          or self._robot_in_doorway(p.floor_id, stop)):
            self._clear_exit_lane(p, stop)
        elif here_open and self._wants(p, car):
            if len(self.riders(p.elevator)) < CAR_CAPACITY and not p.gave_up_car and not self._robot_fills_car(p.floor_id, stop):
                p.target = self._rider_spot(p, stop, rng)
                p.state, p.timer_s, p.stall_s, p.best_to_go_m, p.let_out_s = "board", 0.0, 0.0, math.inf, 0.0
        elif car.at_floor != p.floor_id and abs(car.z - car.heights[p.floor_id]) > 1.0:
            p.gave_up_car = False
            self._press_hall(p)  # the car left without us (or never came): call again
        elif car.phase == "closed" and not p.gave_up_car and not self._robot_fills_car(p.floor_id, stop):
            self._press_hall(p)  # closed here before we got in: open it again
        if p.state == "wait_car" and p.target is not None and math.dist((p.x, p.y), p.target) < 0.3:
            p.target = None  # stepped back to wait
        if p.timer_s > WAIT_GIVE_UP_S and p.state == "wait_car":
            self._walk_somewhere(p, rng)

    def _step_aside_for_a_robot_coming_out(self, p: Person) -> None:
        """Someone standing about in front of an open car a robot is in (or leaving) steps out of its way."""
        for eid, stop in self.floors[p.floor_id].cars.items():
            car = self.cars[eid]
            if car.at_floor != p.floor_id or car.phase != "open":
                continue
            if self._robot_in_car(p.floor_id, stop) or self._robot_in_doorway(p.floor_id, stop):
                self._clear_exit_lane(p, stop)
                side, p.target = p.target, None
                if side is not None and not self.floors[p.floor_id].is_blocked(np.array([side])).any():
                    p.route, p.route_i, p.state = [side], 0, "walk"  # a few steps aside, then stand again
                return

    def _someone_leaving(self, fid: str, eid: str) -> bool:
        """A rider of this car gets off here, or is still on its way out through the doorway."""
        stop = self.floors[fid].cars[eid]
        return any(q.state == "ride" and q.elevator == eid and q.dest_floor == fid and not q.gave_up_car
                   or q.state == "exit" and q.elevator == eid and q.floor_id == fid and stop.contains(q.x, q.y, -0.2)
                   for q in self.people)

    def _clear_exit_lane(self, p: Person, stop) -> None:
        """Step beside the opening (staying as near the door) if standing in the way out."""
        d, lat = stop.to_car(p.x, p.y)
        lane = stop.door.width_m / 2 + EXIT_LANE_M
        if -2.5 < d < 0.1 and abs(lat) < lane:
            side = lane + self.cfg.radius_m + 0.1
            p.target = stop.hall_point(min(max(-d, 0.6), 1.6), side if lat >= 0 else -side)

    def _step_boarding(self, p: Person, dt_s: float, rng: np.random.Generator) -> None:
        """Walking into the car: step aside for a robot in the doorway, give up when stuck outside."""
        car = self.cars[p.elevator]
        stop = self.floors[p.floor_id].cars[p.elevator]
        depth, lat = stop.to_car(p.x, p.y)
        if self._robot_in_doorway(p.floor_id, stop) and depth < 0.1:  # let the robot through: step aside
            if not p.yielding:
                p.target, p.yielding = stop.hall_point(1.0, YIELD_LATERAL_M if lat >= 0 else -YIELD_LATERAL_M), True
        elif p.yielding:
            p.target, p.yielding = self._rider_spot(p, stop, rng), False
        inside = stop.contains(p.x, p.y, 0.25)
        p.timer_s += dt_s if inside else 0.0
        to_go = math.dist((p.x, p.y), p.target) if p.target else 0.0
        if inside or p.yielding or to_go < p.best_to_go_m - 0.1:  # progress (or no need to): restart the clock
            p.stall_s, p.best_to_go_m = 0.0, to_go
        else:
            p.stall_s += dt_s
        reached = p.target is not None and math.dist((p.x, p.y), p.target) < RIDER_AT_SPOT_M
        deep = depth > BOARD_MIN_DEPTH_M
        if inside and (deep and reached or p.timer_s >= BOARD_CROWDED_S):  # at the spot, or as far as a full car lets
            p.car_xy = stop.to_car(p.x, p.y)
            p.state, p.target, p.vx, p.vy = "ride", None, 0.0, 0.0
            car.press_car(p.dest_floor)
        elif car.at_floor != p.floor_id or car.phase == "closing" and not stop.contains(p.x, p.y):
            p.target, p.state, p.yielding = None, "wait_car", False  # missed it
        elif p.stall_s > BOARD_STALL_S:  # no way in (the car is fuller than it looked): step back, take the next
            p.state, p.yielding, p.stall_s, p.gave_up_car = "wait_car", False, 0.0, True
            p.target = stop.hall_point(1.3, YIELD_LATERAL_M if lat >= 0 else -YIELD_LATERAL_M)

    def _rider_spot(self, p: Person, stop, rng: np.random.Generator) -> tuple[float, float]:
        """Where a boarder stands: along the walls (back corners, back, sides), at the place
        farthest from everyone already in or getting in, as people spread out in a car; beside a
        robot in the car rather than squeezing past it to the back."""
        half, back = stop.width_m / 2 - 0.3, stop.depth_m - 0.25
        mid = max(BOARD_MIN_DEPTH_M + 0.15, stop.depth_m / 2)
        spots = [(back, half), (back, -half), (back, 0.0), (mid, half), (mid, -half)]
        bonus = {(back, half): 0.4, (back, -half): 0.4, (back, 0.0): 0.2}  # the back first, the front last
        others = [q.car_xy for q in self.riders(p.elevator)]
        others += [stop.to_car(*q.target) for q in self.people
                   if q is not p and q.state == "board" and q.elevator == p.elevator and q.target is not None]
        robots = [stop.to_car(x, y) for x, y in self._robots.get(p.floor_id, []) if stop.contains(x, y)]

        def room(s: tuple[float, float]) -> float:
            return min([math.dist(s, o) for o in others + robots] + [2.0])

        beside = [s for s in spots if robots and room(s) >= RIDER_GAP_M]
        if beside:
            d, lat = min(beside)  # the spot nearest the door
        else:
            d, lat = max(spots, key=lambda s: room(s) + bonus.get(s, 0.0) + float(rng.uniform(0.0, 0.15)))
        pt = stop.frame.apply(np.array([d, lat]))
        return float(pt[0]), float(pt[1])

    def _robot_in_doorway(self, fid: str, stop) -> bool:
        """A robot on the door line of this car stop (entering or leaving): people wait for it."""
        for x, y in self._robots.get(fid, []):
            d, lat = stop.to_car(x, y)
            if abs(d) < ROBOT_DOORWAY_M and abs(lat) < stop.width_m / 2:
                return True
        return False

    def _robot_in_car(self, fid: str, stop) -> bool:
        for x, y in self._robots.get(fid, []):
            if stop.contains(x, y):
                return True
        return False

    def _robot_fills_car(self, fid: str, stop) -> bool:
        """A robot in the car leaves less than a person's width beside it."""
        for x, y in self._robots.get(fid, []):
            d, lat = stop.to_car(x, y)
            if 0 < d < stop.depth_m and stop.width_m / 2 + abs(lat) - ROBOT_HALF_WIDTH_M < 2 * self.cfg.radius_m + 0.1:  # (the wider side)
                return True
        return False

    def _robot_in_front(self, fid: str, stop) -> float | None:
        """Lateral offset of a robot standing within 2.5 m in front of the door, else None."""
        for x, y in self._robots.get(fid, []):
            d, lat = stop.to_car(x, y)
            if -2.5 < d < 0 and abs(lat) < stop.width_m:
                return lat
        return None

    def _press_hall(self, p: Person) -> None:
        car = self.cars[p.elevator]
        d = 1 if car.heights[p.dest_floor] > car.heights[p.floor_id] else -1
        if (p.floor_id, d) not in car.hall_calls:
            car.press_hall(p.floor_id, d)


def _via_doorway(stop, xy: tuple[float, float], target: tuple[float, float]) -> tuple[float, float]:
    """Where to steer for ``target`` on the other side of the door line: straight there if that
    line passes through the doorway, else first to a point in front of the opening on this side
    (a straight line from beside the door runs into the wall and the walker stalls at the jamb)."""
    d0, lat0 = stop.to_car(*xy)
    d1, lat1 = stop.to_car(*target)
    if (d0 > 0) == (d1 > 0):
        return target
    lat_cross = lat0 + d0 / (d0 - d1) * (lat1 - lat0)
    half = max(stop.door.width_m / 2 - DOORWAY_MARGIN_M, 0.0)
    if abs(lat_cross) <= half:
        return target
    if abs(lat0) > half + 0.05:  # beside the opening: line up with it on this side first
        p = stop.frame.apply(np.array([0.3 if d0 > 0 else -0.4, max(-half, min(half, lat0))]))
    else:  # in line with the opening: straight through it
        p = stop.frame.apply(np.array([-0.4 if d0 > 0 else 0.3, lat0]))
    return float(p[0]), float(p[1])

