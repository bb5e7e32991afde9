"""Elevator cars: trapezoidal motion, doors, dwell, and selective collective control.

Motion: the car follows a velocity profile limited by ``speed_mps`` and ``accel_mps2``; it
brakes at ``sqrt(2 a d)`` towards its target stop and snaps onto it on arrival.
Doors: closed -> opening (``door_time_s``) -> open (dwell, restarted while the doorway is
occupied) -> closing -> closed; a closing door reopens when the doorway is blocked (a light
curtain). A door held away from closed for ``nudge_after_s`` is nudged, as real controllers do
(ASME A17.1 2.13.5; "nudging" in Strakosch & Caporale ch. 9): it closes at reduced speed
(``nudge_door_time_s``) with the buzzer on, the light curtain and the hold ignored; only a body
in the panels' way stops it (reduced force, no reopening). A reopening within ``SAME_STOP_S`` of
closing (a call at the floor) is the same stop, its time held counted on; a stop held to nudging
does not reopen for a call at its floor: while the car is wanted elsewhere the call waits for the
next pass, else the door stays shut ``SAME_STOP_S`` and opens for it as a new stop. The car never
moves unless its door is fully closed.
Hall lantern: from the moment the car stops at a floor until its door has closed, the lantern of
that floor shows the direction the car will leave in (``lantern()``: +1 up, -1 down, 0 unlit when
the car has nowhere to go next), as the arrival lanterns above real hall doors do.
Control: selective collective control (Strakosch & Caporale, "The Vertical Transportation
Handbook", ch. 9): the car keeps its travel direction while there are car calls or same-direction
hall calls ahead, answering them in floor order, then answers the farthest opposite call and
reverses; a stop clears the car call and the hall call of the direction the car will leave in.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

ARRIVE_TOL_M = 0.003
SAME_STOP_S = 1.0  # a door reopened within this of closing is still the same stop (nudge timer)


@dataclass
class DoorEvent:
    t_s: float
    floor_id: str
    kind: str  # "opening" | "closing"


@dataclass
class Car:
    id: str
    stops: list[str]  # floor ids by level
    heights: dict[str, float]  # elevation of each stop [m]
    speed_mps: float = 1.5
    accel_mps2: float = 1.0
    door_time_s: float = 2.5
    dwell_s: float = 4.0
    z: float = 0.0  # car floor elevation [m]
    v: float = 0.0  # [m/s], + up
    door: float = 0.0  # opening 0 closed .. 1 open
    phase: str = "closed"  # closed, opening, open, closing
    direction: int = 0  # committed travel direction: -1, 0, +1
    at_floor: str | None = None  # the stop the car is level with (None while travelling)
    target: str | None = None
    dwell_left_s: float = 0.0
    hall_calls: set[tuple[str, int]] = field(default_factory=set)
    car_calls: set[str] = field(default_factory=set)
    events: list[DoorEvent] = field(default_factory=list)  # appended; the world drains it
    served: int = 0  # stops made
    nudge_after_s: float = 25.0  # a door held away from closed this long is nudged shut
    nudge_door_time_s: float = 7.0  # how long a nudging door takes to close (slowly)
    held_s: float = 0.0  # how long the door has been away from closed at this stop
    shut_s: float = 0.0  # how long it has stood closed since (a reopening within 1 s: same stop)
    nudging: bool = False  # closing slowly with the buzzer on
    departures: int = 0  # times the car left a floor (a stop ends when it does)
    leaving: str | None = (
        None  # the floor the car has just left (a call there waits for the next pass)
    )

    @classmethod
    def create(
        cls,
        eid: str,
        heights: dict[str, float],
        speed_mps: float,
        accel_mps2: float,
        door_time_s: float,
        dwell_s: float,
        start_floor: str | None = None,
        nudge_after_s: float = 25.0,
        nudge_door_time_s: float = 7.0,
    ) -> Car:
        stops = sorted(heights, key=lambda f: heights[f])
        start = start_floor if start_floor in heights else stops[0]
        return cls(
            eid,
            stops,
            dict(heights),
            speed_mps,
            accel_mps2,
            door_time_s,
            dwell_s,
            z=heights[start],
            at_floor=start,
            nudge_after_s=nudge_after_s,
            nudge_door_time_s=nudge_door_time_s,
        )

    # -- calls -------------------------------------------------------------------------------------
    def press_hall(self, floor_id: str, direction: int) -> None:
        if floor_id not in self.heights:
            raise ValueError(
                f"elevator {self.id} does not stop at floor {floor_id!r}; "
                f"stops: {', '.join(self.stops)}"
            )
        if direction not in (-1, 1):
            raise ValueError(f"hall call direction must be -1 or +1, got {direction}")
        i = self.stops.index(floor_id)
        if (direction > 0 and i == len(self.stops) - 1) or (direction < 0 and i == 0):
            direction = -direction  # no up button on the top floor
        self.hall_calls.add((floor_id, direction))

    def press_car(self, floor_id: str) -> None:
        if floor_id not in self.heights:
            raise ValueError(
                f"elevator {self.id} does not stop at floor {floor_id!r}; "
                f"stops: {', '.join(self.stops)}"
            )
        self.car_calls.add(floor_id)

    def pending(self) -> list[str]:
        out = [f"{f}:car" for f in sorted(self.car_calls, key=self.heights.get)]
        out += [
            f"{f}:{'up' if d > 0 else 'down'}"
            for f, d in sorted(self.hall_calls, key=lambda c: (self.heights[c[0]], c[1]))
        ]
        return out

    def has_calls(self) -> bool:
        return bool(self.car_calls or self.hall_calls)

    # -- state -------------------------------------------------------------------------------------
    @property
    def moving(self) -> bool:
        return self.at_floor is None

    def nearest_floor(self) -> str:
        return min(self.stops, key=lambda f: abs(self.heights[f] - self.z))

    def door_opening_at(self, floor_id: str) -> float:
        """How open the door is at ``floor_id`` (0 when the car is elsewhere)."""
        return self.door if self.at_floor == floor_id else 0.0

    def leaving_direction(self) -> int:
        """Direction the car will leave the current stop in."""
        return self.direction

    def lantern(self) -> int:
        """What the hall lantern of ``at_floor`` shows: +1 up, -1 down, 0 unlit (also while the
        door is closed or the car travels)."""
        return self.direction if self.at_floor is not None and self.phase != "closed" else 0

    # -- control -----------------------------------------------------------------------------------
    def _requests(self, sign: int, from_z: float, strict: bool = True) -> list[str]:
        """Floors with any request strictly beyond ``from_z`` in direction ``sign``."""
        calls = self.car_calls | {f for f, _ in self.hall_calls}
        eps = ARRIVE_TOL_M if strict else -ARRIVE_TOL_M
        return [f for f in calls if sign * (self.heights[f] - from_z) > eps]

    def _choose_direction(self) -> int:
        if self.direction != 0 and self._requests(self.direction, self.z):
            return self.direction
        if self.direction != 0 and self._requests(-self.direction, self.z):
            return -self.direction
        calls = self.car_calls | {f for f, _ in self.hall_calls}
        if not calls:
            return 0
        nearest = min(calls, key=lambda f: abs(self.heights[f] - self.z))
        return int(np.sign(self.heights[nearest] - self.z))

    def _next_stop(self, sign: int) -> str | None:
        """Nearest floor ahead we should stop at and can still brake for."""
        brake = self.v * self.v / (2 * self.accel_mps2)
        ahead = sorted(
            (f for f in self.stops if sign * (self.heights[f] - self.z) > -ARRIVE_TOL_M),
            key=lambda f: sign * (self.heights[f] - self.z),
        )
        further = self._requests(sign, self.z)
        if self.leaving is not None and abs(self.heights[self.leaving] - self.z) > 0.1:
            self.leaving = None
        for f in ahead:
            if f == self.leaving:
                continue  # started away from it: no stopping there again at once
            dist = sign * (self.heights[f] - self.z)
            if dist + 1e-6 < brake and abs(self.v) > 0.05 and f != self.target:
                continue  # too late to stop there (a committed target is kept)
            wants = f in self.car_calls or (f, sign) in self.hall_calls
            beyond = [
                g for g in further if sign * (self.heights[g] - self.heights[f]) > ARRIVE_TOL_M
            ]
            if wants or ((f, -sign) in self.hall_calls and not beyond):
                return f
        return None

    def _clear_calls_here(self, floor_id: str) -> bool:
        """Clear the calls answered by stopping here; True if any were."""
        answered = floor_id in self.car_calls
        self.car_calls.discard(floor_id)
        d = self.direction
        h = self.heights[floor_id]
        if d == 0 or not self._requests(d, h):
            # nothing further ahead: the car turns (or idles) here, and its lantern says so
            if d == 0:
                d = next((dd for ff, dd in self.hall_calls if ff == floor_id), 0)
            elif (floor_id, d) in self.hall_calls:
                pass  # someone here goes on the way the car came
            elif (floor_id, -d) in self.hall_calls or self._requests(-d, h):
                d = -d
            else:
                d = 0
        if (floor_id, d) in self.hall_calls:
            self.hall_calls.discard((floor_id, d))
            answered = True
        if d == 0 and any(ff == floor_id for ff, _ in self.hall_calls):
            for c in [c for c in self.hall_calls if c[0] == floor_id]:
                self.hall_calls.discard(c)
            answered = True
        self.direction = d
        return answered

    def _open(self, t_s: float) -> None:
        self.phase, self.shut_s = "opening", 0.0
        self.events.append(DoorEvent(t_s, self.at_floor or "", "opening"))

    def step(
        self,
        dt_s: float,
        t_s: float,
        doorway_blocked: bool = False,
        hold: bool = False,
        obstruction: float = 0.0,
    ) -> None:
        """Advance ``dt_s``. ``doorway_blocked``: someone stands in the door line (the light curtain
        keeps the door from closing on them); ``hold``: people are still boarding or leaving (dwell
        restarts); ``obstruction``: the opening (0..1) bodies standing in the panels' way keep."""
        if self.phase != "closed":
            self._step_door(dt_s, t_s, doorway_blocked, hold, obstruction)
            return
        self.shut_s += dt_s
        if self.shut_s >= SAME_STOP_S:
            self.held_s = 0.0  # a reopening now is a new stop
        if self.at_floor is not None:
            # a stop held open to nudging does not reopen for a call at its floor: the call
            # stays for the next pass, or (nobody else wants the car) for the door to have stood
            # shut SAME_STOP_S, when held_s restarts and it opens as a stop of its own
            held_out = self.held_s >= self.nudge_after_s
            if self.has_calls() and not held_out and self._clear_calls_here(self.at_floor):
                self.served += 1
                self._open(t_s)
                return
            d = self._choose_direction()
            self.direction = d
            if d == 0:
                return
            self.leaving, self.at_floor = self.at_floor, None  # departs
            self.departures += 1
            self.held_s = 0.0
        self._travel(dt_s, t_s)

    def _step_door(
        self, dt_s: float, t_s: float, doorway_blocked: bool, hold: bool, obstruction: float
    ) -> None:
        rate = dt_s / self.door_time_s
        self.held_s += dt_s
        if self.phase in ("opening", "open") and self.held_s >= self.nudge_after_s:
            self.phase, self.nudging = "closing", True  # held too long: nudge it shut
            self.events.append(DoorEvent(t_s, self.at_floor or "", "closing"))
        if self.phase == "opening":
            self.door = min(1.0, self.door + rate)
            if self.door >= 1.0:
                self.phase, self.dwell_left_s = "open", self.dwell_s
        elif self.phase == "open":
            # a call for this floor while open just keeps the door open
            if (
                self.at_floor in self.car_calls
                or (self.at_floor, self.direction) in self.hall_calls
            ):
                self._clear_calls_here(self.at_floor or "")
                self.dwell_left_s = self.dwell_s
            if self.direction == 0 and self.has_calls():
                self.direction = (
                    self._choose_direction()
                )  # a call made while open: the lantern lights
            self.dwell_left_s = (
                self.dwell_s if (doorway_blocked or hold) else self.dwell_left_s - dt_s
            )
            if self.dwell_left_s <= 0:
                self.phase = "closing"
                self.events.append(DoorEvent(t_s, self.at_floor or "", "closing"))
        elif self.phase == "closing":
            if doorway_blocked and not self.nudging:
                self._open(t_s)  # light curtain: reopen
                return
            if self.nudging:
                rate = dt_s / self.nudge_door_time_s
            self.door = max(
                0.0, min(self.door, max(obstruction, self.door - rate))
            )  # (a body in the way stops the panels)
            if self.door <= 0.0:
                self.phase, self.nudging = "closed", False  # (held_s: see step)
                if self.direction != 0 and not self._requests(self.direction, self.z):
                    self.direction = 0 if not self.has_calls() else self.direction

    def _travel(self, dt_s: float, t_s: float) -> None:
        sign = self.direction or int(np.sign(self.v))
        if sign == 0:
            return
        target = self._next_stop(sign)
        if target is None:
            # nothing to stop for ahead: brake and reconsider
            self.target = None
            self.v = float(np.sign(self.v)) * max(0.0, abs(self.v) - self.accel_mps2 * dt_s)
            self.z += self.v * dt_s
            if abs(self.v) < 1e-9:
                self.v = 0.0
                f = self.nearest_floor()
                if abs(self.heights[f] - self.z) < 0.05:
                    self.z, self.at_floor, self.direction = self.heights[f], f, 0
                else:
                    self.direction = self._choose_direction()  # creep on to a floor
            return
        self.target = target
        dist = self.heights[target] - self.z
        lead = max(abs(dist) - 0.5 * abs(self.v) * dt_s, 0.0)  # discrete-time lag of the profile
        v_des = float(np.sign(dist)) * min(
            self.speed_mps, float(np.sqrt(2 * self.accel_mps2 * lead))
        )
        dv = float(np.clip(v_des - self.v, -self.accel_mps2 * dt_s, self.accel_mps2 * dt_s))
        self.v += dv
        step = self.v * dt_s
        if abs(dist) <= ARRIVE_TOL_M or (abs(step) >= abs(dist) and np.sign(step) == np.sign(dist)):
            self.z, self.v, self.at_floor, self.target = self.heights[target], 0.0, target, None
            self._clear_calls_here(target)
            self.served += 1
            self._open(t_s)
            return
        self.z += step

    def door_segments(self, left: np.ndarray, right: np.ndarray, opening: float) -> np.ndarray:
        """Centre-opening door panels on the line left-right, (M, 2, 2); none when fully open."""
        if opening >= 0.999:
            return np.zeros((0, 2, 2))
        mid = 0.5 * (left + right)
        k = 1.0 - opening
        return np.array([[left, left + (mid - left) * k], [right, right + (mid - right) * k]])
