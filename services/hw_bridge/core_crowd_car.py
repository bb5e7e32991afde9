"""The elevator part of a person's errand: wait at the hall, board, ride, get out.

Every state makes progress or re-plans (``Crowd._progress``: the distance to the state's
current target has not shrunk by 0.1 m for ``stall_s``): a waiting person who cannot reach its
waiting spot picks another; a boarder who cannot get in steps back and waits for the next car
(or takes another car, or gives the errand up); a rider who cannot get out rides on and gets out
at the next stop it can (then rides back); a person who has got out past the door line never
turns back into that car. A door nudging shut (``Car.nudging``) clears its doorway: whoever is
in it steps through to the side it is on. Someone still in a car whose door closes rides with it.
"""

from __future__ import annotations

import math

import numpy as np

from services.hw_bridge.core_crowd_geometry import CarRoom, in_door_zone, rider_spots, waiting_spot
from services.hw_bridge.core_elevator import Car
from services.hw_bridge.core_people import CAR_CAPACITY, Person, floor_clearance
from services.hw_bridge.core_sim_floor import CarStop

WAIT_GIVE_UP_S = 240.0
BOARD_MIN_DEPTH_M = 0.5  # riders stand at least this far past the door line (clear of the doorway)
YIELD_LATERAL_M = 0.9  # where a boarding person steps aside to, off the door's axis
ROBOT_DOORWAY_M = 0.6  # a robot centre this close to the door line is passing through it
BOARD_CROWDED_S = 8.0  # a boarder inside the car this long rides where it stands (the car is full)
ROBOT_EXIT_GRACE_S = 8.0  # people waiting give a robot in the open car this long to come out first
RIDER_AT_SPOT_M = 0.2  # a boarder this close to its spot stops there
RIDER_GAP_M = 0.65  # a boarder's spot at least this far from a robot in the car (centre to centre)
EXIT_CLEAR_M = (
    0.8  # a rider this far out in front of the door line has left the car (stops holding it)
)
EXIT_LANE_M = 0.45  # waiting people keep this far beside the opening while someone comes out
INSIDE_M = 0.25  # a person this far past the door line is in the car (the door closes behind it)


class CarRules:
    """Mixed into ``Crowd``: needs ``floors``, ``cars``, ``cfg``, ``people``, ``_robots`` and the
    crowd's ``_aim``, ``_progress``, ``_walk_somewhere``, ``_finish`` and ``_rides_to``."""

    cars: dict[str, Car]

    # -- queries -----------------------------------------------------------------------------------
    def riders(self, eid: str) -> list[Person]:
        return [p for p in self.people if p.state == "ride" and p.elevator == eid]

    def holds_door(self, eid: str, fid: str) -> bool:
        """Someone is boarding, leaving, or about to board this car at this floor."""
        car = self.cars[eid]
        for p in self.people:
            if p.elevator != eid or self._gave_up_here(p, car):
                continue
            if p.state in ("board", "exit") and p.floor_id == fid:
                return True
            if p.state == "ride" and (p.dest_floor == fid or p.exit_any):
                return True
            if (
                p.state == "wait_car"
                and p.floor_id == fid
                and self._may_board(p, car, self.floors[fid].cars[eid])
            ):
                return True  # about to board
        return False

    def rider_xy(self, p: Person, fid: str) -> tuple[float, float]:
        """A rider's position in floor ``fid``'s frame (through that floor's car frame)."""
        return self.floors[fid].cars[p.elevator].from_car(*p.car_xy)

    def _wants(self, p: Person, car: Car) -> bool:
        need = 1 if car.heights[p.dest_floor] > car.heights[p.floor_id] else -1
        return car.direction in (0, need)

    @staticmethod
    def _gave_up_here(p: Person, car: Car) -> bool:
        """It could not get in (or out) at the stop the car is making now."""
        return p.gave_up_stop == (car.id, car.departures)

    def _barred_here(self, p: Person, car: Car) -> bool:
        """It gave this stop up, or got out of this car at it (it never turns back in)."""
        return self._gave_up_here(p, car) or p.left_stop == (car.id, car.departures)

    def _room(self, fid: str, stop: CarStop) -> CarRoom | None:
        """The room robots leave in this car (None: no robot in it), once per step."""
        key = (fid, stop.elevator_id)
        if key not in self._rooms:
            inside = [r for r in self._robots.get(fid, []) if stop.contains(r.x, r.y, -0.35)]
            self._rooms[key] = CarRoom(stop, inside) if inside else None
        return self._rooms[key]

    def _may_board(self, p: Person, car: Car, stop: CarStop) -> bool:
        """The car here goes our way, has room, and a robot in it leaves a way in and out."""
        if not self._wants(p, car) or self._barred_here(p, car) or car.nudging:
            return False
        return self._has_room(p, car, stop)

    def _has_room(self, p: Person, car: Car, stop: CarStop) -> bool:
        """Fewer riders than the car holds, and a robot in it leaves a spot to get to and out of."""
        if len(self.riders(car.id)) >= CAR_CAPACITY:
            return False
        room = self._room(p.floor_id, stop)
        return room is None or any(
            room.can_reach(*s) and not room.behind_a_robot(*s, self.cfg.radius_m)
            for s in rider_spots(stop, BOARD_MIN_DEPTH_M)
        )

    # -- waiting -----------------------------------------------------------------------------------
    def _step_waiting(self, p: Person, dt_s: float, rng: np.random.Generator) -> None:
        """At the hall: let everyone out (stepping out of their way), then board when the car is
        here, open, going our way, with room and no robot in the way."""
        car = self.cars[p.elevator]
        stop = self.floors[p.floor_id].cars[p.elevator]
        p.timer_s += dt_s
        here_open = car.at_floor == p.floor_id and car.phase == "open" and not car.nudging
        robot_inside = here_open and self._robot_in_car(p.floor_id, stop)
        p.let_out_s = p.let_out_s + dt_s if robot_inside else 0.0
        if here_open and (
            self._someone_leaving(p.floor_id, p.elevator)
            or robot_inside
            and p.let_out_s < ROBOT_EXIT_GRACE_S
            or self._robot_in_doorway(p.floor_id, stop)
        ):
            self._clear_exit_lane(p, stop)
        elif here_open and self._may_board(p, car, stop):
            self._aim(p, self._rider_spot(p, stop, rng), "board")
            p.timer_s, p.let_out_s = 0.0, 0.0
            return
        elif here_open and self._wants(p, car) and not self._barred_here(p, car):
            p.gave_up_stop = (car.id, car.departures)  # going our way but no room: the next one
        elif car.at_floor != p.floor_id and abs(car.z - car.heights[p.floor_id]) > 1.0:
            self._press_hall(p)  # the car left without us (or never came): call again
        elif (
            car.phase == "closed"
            and not self._barred_here(p, car)
            and (car.at_floor != p.floor_id or self._has_room(p, car, stop))
        ):
            self._press_hall(p)  # closed here before we got in: open it again
        elif car.phase == "closed" and car.at_floor == p.floor_id:
            p.shut_s += dt_s  # the car we gave up stands here, shut: take another or go
            if p.shut_s > self.cfg.stall_s:
                self._take_another_car(p, rng)
                return
        if p.target is None and in_door_zone(stop, p.x, p.y, 0.6):
            self._aim(p, self._waiting_spot(p, stop, rng))  # never wait on the door line
        elif p.target is not None:
            to_go = math.dist((p.x, p.y), p.target)
            if to_go < 0.3:
                p.target = None  # at the spot: wait here
            elif self._progress(p, to_go, dt_s) > self.cfg.stall_s:
                p.replans += (
                    1  # cannot get there: another spot, or wait where it is once off the door line
                )
                off = not in_door_zone(stop, p.x, p.y, 0.6)
                self._aim(p, None if off and p.replans > 2 else self._waiting_spot(p, stop, rng))
        if p.timer_s > WAIT_GIVE_UP_S:
            self._finish(p, "errand_abandoned", "waited too long")
            self._walk_somewhere(p, rng)

    def _take_another_car(self, p: Person, rng: np.random.Generator) -> None:
        """Wait for another car of this floor that serves the destination, else call this one
        again."""
        others = [
            e
            for e in self.floors[p.floor_id].cars
            if e != p.elevator and p.dest_floor in self.cars[e].heights
        ]
        p.shut_s = 0.0
        if others:
            p.elevator = others[int(rng.integers(len(others)))]
            p.let_out_s = 0.0
            self.counts["took_another_car"] += 1
            stop = self.floors[p.floor_id].cars[p.elevator]
            self._aim(p, self._waiting_spot(p, stop, rng), "wait_car")
        else:  # the only car, idle here: call it again (a new stop), things may have changed
            p.gave_up_stop = p.left_stop = ("", -1)
            self.counts["called_again"] += 1
        self._press_hall(p)

    def _waiting_spot(
        self, p: Person, stop: CarStop, rng: np.random.Generator
    ) -> tuple[float, float]:
        fl = self.floors[p.floor_id]
        others = [
            (q.x, q.y)
            for q in self.people
            if q is not p and q.floor_id == p.floor_id and q.state == "wait_car"
        ]
        others += [(r.x, r.y) for r in self._robots.get(p.floor_id, [])]
        return waiting_spot(
            stop, (p.x, p.y), others, lambda pts: floor_clearance(fl, pts), rng, self.cfg.radius_m
        )

    def _someone_leaving(self, fid: str, eid: str) -> bool:
        """A rider of this car gets off here, or is still on its way out through the doorway."""
        stop = self.floors[fid].cars[eid]
        car = self.cars[eid]
        return any(
            q.state == "ride"
            and q.elevator == eid
            and (q.dest_floor == fid or q.exit_any)
            and not self._gave_up_here(q, car)
            or q.state == "exit"
            and q.elevator == eid
            and q.floor_id == fid
            and stop.contains(q.x, q.y, -0.2)
            for q in self.people
        )

    def _clear_exit_lane(self, p: Person, stop: CarStop) -> None:
        """Step beside the opening (staying as near the door) if standing in the way out."""
        d, lat = stop.to_car(p.x, p.y)
        lane = stop.door.width_m / 2 + EXIT_LANE_M
        if -2.5 < d < 0.1 and abs(lat) < lane:
            side = lane + self.cfg.radius_m + 0.1
            target = stop.hall_point(min(max(-d, 0.6), 1.6), side if lat >= 0 else -side)
            if p.target is None or math.dist(target, p.target) > 0.3:
                self._aim(p, target)

    # -- boarding ----------------------------------------------------------------------------------
    def _step_boarding(self, p: Person, dt_s: float, rng: np.random.Generator) -> None:
        """Walking into the car: step aside for a robot in the doorway, give up when stuck outside,
        ride from where it stands once in and the door closes."""
        car = self.cars[p.elevator]
        stop = self.floors[p.floor_id].cars[p.elevator]
        depth, lat = stop.to_car(p.x, p.y)
        inside = stop.contains(p.x, p.y, INSIDE_M)
        usable = car.at_floor == p.floor_id and car.phase in ("open", "opening") and not car.nudging
        if inside and (not usable or p.timer_s >= BOARD_CROWDED_S):
            self._start_riding(
                p, stop
            )  # in the car as the door closes (or as far as a full car lets)
            return
        if not usable:  # missed it (or nudged out): wait for the next
            here = car.at_floor == p.floor_id
            if here:
                p.gave_up_stop = (car.id, car.departures)
            p.yielding = False
            self._aim(p, self._waiting_spot(p, stop, rng), "wait_car")
            self.counts["missed_car"] += 1
            return
        if (
            self._robot_in_doorway(p.floor_id, stop) and depth < 0.1
        ):  # let the robot through: step aside
            if not p.yielding:
                self._aim(
                    p, stop.hall_point(1.0, YIELD_LATERAL_M if lat >= 0 else -YIELD_LATERAL_M)
                )
                p.yielding = True
        elif p.yielding:
            self._aim(p, self._rider_spot(p, stop, rng))
            p.yielding = False
        p.timer_s += dt_s if inside else 0.0
        to_go = math.dist((p.x, p.y), p.target) if p.target else 0.0
        if inside or p.yielding:  # in (the crowded-car clock runs) or letting a robot through
            p.stall_s, p.best_to_go_m = 0.0, to_go
        stalled = self._progress(p, to_go, dt_s) > self.cfg.stall_s
        if inside and depth > BOARD_MIN_DEPTH_M and to_go < RIDER_AT_SPOT_M:
            better = self._rider_spot(p, stop, None)
            if p.replans == 0 and self._crowded(p, stop) and math.dist(better, p.target) > 0.3:
                p.replans = 1  # someone stands close and a corner has come free since: spread out
                self._aim(p, better)
            else:
                self._start_riding(p, stop)
        elif stalled:  # no way in (the car is fuller than it looked): step back, take the next
            p.gave_up_stop, p.yielding = (car.id, car.departures), False
            self._aim(p, self._waiting_spot(p, stop, rng), "wait_car")
            self.counts["board_given_up"] += 1

    def _start_riding(self, p: Person, stop: CarStop, press: bool = True) -> None:
        p.car_xy = stop.to_car(p.x, p.y)
        self._aim(p, None, "ride")
        p.vx = p.vy = 0.0
        if press:
            self.cars[p.elevator].press_car(p.dest_floor)

    def _crowded(self, p: Person, stop: CarStop) -> bool:
        """Another rider stands closer to the boarder's spot than riders keep apart."""
        spot = stop.to_car(*p.target) if p.target else stop.to_car(p.x, p.y)
        return any(math.dist(spot, q.car_xy) < RIDER_GAP_M for q in self.riders(p.elevator))

    def _rider_spot(
        self, p: Person, stop: CarStop, rng: np.random.Generator | None
    ) -> tuple[float, float]:
        """Where a boarder stands: along the walls (back corners, back, sides), at the place
        farthest from everyone already in or getting in, as people spread out in a car; beside a
        robot in the car rather than squeezing past it to the back; never where a robot would
        shut it in."""
        spots = rider_spots(stop, BOARD_MIN_DEPTH_M)
        bonus = {spots[0]: 0.4, spots[1]: 0.4, spots[2]: 0.2}  # the back first, the front last
        others = [q.car_xy for q in self.riders(p.elevator)]
        others += [
            stop.to_car(*q.target)
            for q in self.people
            if q is not p
            and q.state == "board"
            and q.elevator == p.elevator
            and q.target is not None
        ]
        room = self._room(p.floor_id, stop)
        robots = [
            stop.to_car(r.x, r.y)
            for r in self._robots.get(p.floor_id, [])
            if stop.contains(r.x, r.y)
        ]
        if room is not None:  # (only where it can get to and out of, not behind a robot)
            spots = [
                s
                for s in spots
                if room.can_reach(*s) and not room.behind_a_robot(*s, self.cfg.radius_m)
            ] or spots

        def space(s: tuple[float, float]) -> float:
            return min([math.dist(s, o) for o in others + robots] + [2.0])

        beside = [s for s in spots if robots and space(s) >= RIDER_GAP_M]
        if beside:
            d, lat = min(beside)  # the spot nearest the door
        else:
            jitter = (lambda: float(rng.uniform(0.0, 0.15))) if rng is not None else (lambda: 0.0)
            d, lat = max(spots, key=lambda s: space(s) + bonus.get(s, 0.0) + jitter())
        pt = stop.frame.apply(np.array([d, lat]))
        return float(pt[0]), float(pt[1])

    # -- riding and getting out --------------------------------------------------------------------
    def _step_riding(self, p: Person, rng: np.random.Generator) -> None:
        car = self.cars[p.elevator]
        at = car.at_floor
        wants_out = at is not None and (at == p.dest_floor or p.exit_any)
        if wants_out and car.phase == "open" and not car.nudging and not self._gave_up_here(p, car):
            p.floor_id = at
            p.x, p.y = self.rider_xy(p, at)
            stop = self.floors[at].cars[p.elevator]
            lat = float(rng.uniform(-0.8, 0.8))
            robot_lat = self._robot_in_front(at, stop)
            if robot_lat is not None:  # a robot waits in front of the door: walk out past its side
                lat = -math.copysign(float(rng.uniform(0.9, 1.3)), robot_lat if robot_lat else lat)
            self._aim(p, stop.hall_point(float(rng.uniform(1.2, 2.0)), lat), "exit")
        elif p.exit_any:
            return  # no more calls for its floor: it could not get out there, it gets out anywhere
        elif (
            car.phase == "closed"
            and p.dest_floor not in car.car_calls
            and abs(car.z - car.heights[p.dest_floor]) > 0.5
        ):
            car.press_car(p.dest_floor)
        elif (
            car.phase == "closed"
            and at == p.dest_floor
            and not self._gave_up_here(p, car)
            and not car.has_calls()
        ):
            car.press_car(
                p.dest_floor
            )  # shut in at its floor by a car that idles: the door-open button

    def _step_exiting(self, p: Person, dt_s: float, rng: np.random.Generator) -> None:
        """Out once clear of the doorway (someone may stand on the spot it headed for); a rider
        who cannot get out rides on, one who is out never turns back in."""
        car = self.cars[p.elevator]
        stop = self.floors[p.floor_id].cars[p.elevator]
        d, _ = stop.to_car(p.x, p.y)
        if p.making_way:
            self._step_making_way(p, car, stop, rng)
            return
        if p.target is None or math.dist((p.x, p.y), p.target) < 0.4 or d < -EXIT_CLEAR_M:
            self._got_out(p, car, rng)
            return
        inside = d > INSIDE_M
        if (
            inside
            and (car.phase in ("closing", "closed") or car.nudging)
            or car.at_floor != p.floor_id
        ):
            self._ride_on(p, car, stop)  # the door closes while it is still in the car
            return
        if self._progress(p, math.dist((p.x, p.y), p.target), dt_s) <= self.cfg.stall_s:
            return
        room = self._room(p.floor_id, stop)
        if d > 0.0 and room is not None and not p.making_way:
            self._make_way(p, stop, room)  # a robot in the car and no way past it: after you
        elif d > 0.0:  # still in the car and no way out
            self._ride_on(p, car, stop)
        elif not in_door_zone(stop, p.x, p.y, EXIT_CLEAR_M):
            self._got_out(p, car, rng)  # out of the doorway, only its spot is taken
        else:  # out past the door line but hemmed in: another way into the hall, never back in
            side = -1.0 if stop.to_car(*p.target)[1] > 0 else 1.0
            self._aim(
                p,
                stop.hall_point(float(rng.uniform(1.0, 1.8)), side * float(rng.uniform(0.6, 1.2))),
            )

    def _make_way(self, p: Person, stop: CarStop, room: CarRoom) -> None:
        """A rider beside a robot in a car, both getting out, each in the other's way (a 1 m
        door): the rider steps back deeper on its own side and lets the robot out first."""
        d, lat = stop.to_car(p.x, p.y)
        back = min(stop.depth_m - self.cfg.radius_m - 0.05, d + 0.5)
        side = math.copysign(stop.width_m / 2 - self.cfg.radius_m - 0.05, lat or 1.0)
        spot = stop.from_car(back, side)
        if room.can_reach(back, side):
            self._aim(p, spot)
            p.making_way = True
            self.counts["made_way"] += 1
        else:
            self._ride_on(p, self.cars[p.elevator], stop)

    def _step_making_way(self, p: Person, car: Car, stop: CarStop, rng) -> None:
        """Standing back for a robot: out again once the robot has left the car, on with the
        ride when the door closes first."""
        if car.at_floor != p.floor_id or car.phase in ("closing", "closed") or car.nudging:
            p.making_way = False
            self._ride_on(p, car, stop)
        elif not self._robot_in_car(p.floor_id, stop):
            p.making_way = False
            lat = float(rng.uniform(-0.3, 0.3))
            self._aim(p, stop.hall_point(float(rng.uniform(1.2, 2.0)), lat), "exit")
        elif p.target is not None and math.dist((p.x, p.y), p.target) < 0.1:
            p.target = None  # there: stand

    def _ride_on(self, p: Person, car: Car, stop: CarStop) -> None:
        if p.floor_id == p.dest_floor:
            p.exit_any = True  # gets out at the next stop it can, then rides back
        p.gave_up_stop = (car.id, car.departures)
        self._start_riding(p, stop, press=not p.exit_any)
        self.counts["ride_given_up"] += 1

    def _got_out(self, p: Person, car: Car, rng: np.random.Generator) -> None:
        p.left_stop, p.exit_any = (car.id, car.departures), False
        if p.floor_id == p.dest_floor:
            self._finish(p, "errand_done")
            self._walk_somewhere(p, rng)
        else:  # out at another floor: back to where it was going
            self.counts["got_out_elsewhere"] += 1
            self._rides_to(p, p.dest_floor, rng)

    # -- robots ------------------------------------------------------------------------------------
    def _robot_in_doorway(self, fid: str, stop: CarStop) -> bool:
        """A robot in the doorway of this car stop (its centre in front of the opening, near the
        door line: entering or leaving): people wait for it."""
        for r in self._robots.get(fid, []):
            d, lat = stop.to_car(r.x, r.y)
            if abs(d) < ROBOT_DOORWAY_M and abs(lat) < stop.door.width_m / 2:
                return True
        return False

    def _robot_in_car(self, fid: str, stop: CarStop) -> bool:
        return any(stop.contains(r.x, r.y) for r in self._robots.get(fid, []))

    def _robot_in_front(self, fid: str, stop: CarStop) -> float | None:
        """Lateral offset of a robot standing within 2.5 m in front of the door, else None."""
        for r in self._robots.get(fid, []):
            d, lat = stop.to_car(r.x, r.y)
            if -2.5 < d < 0 and abs(lat) < stop.width_m:
                return lat
        return None

    def _press_hall(self, p: Person) -> None:
        car = self.cars[p.elevator]
        if car.at_floor == p.floor_id and self._barred_here(p, car):
            return  # (no call for a stop it will not use: it calls again once the car has left)
        d = 1 if car.heights[p.dest_floor] > car.heights[p.floor_id] else -1
        if (p.floor_id, d) not in car.hall_calls:
            car.press_hall(p.floor_id, d)
