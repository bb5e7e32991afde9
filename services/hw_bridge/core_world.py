"""The simulated building as one pure object: ``World.step(dt_s)`` advances elevators, people,
robots, odometry and weather; sensor reads return messages stamped with the sim time.

No zenoh, no clock, no environment: randomness comes from the ``numpy.random.Generator`` given
(or made from the seed). See ``services/hw_bridge/README.md`` for the API other benches use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from services.hw_bridge.core_crowd import Crowd
from services.hw_bridge.core_door_sensors import doorway_bodies, robot_approaching
from services.hw_bridge.core_elevator import Car
from services.hw_bridge.core_people import Person, RobotBody, legs
from services.hw_bridge.core_robot import RobotState, step_robot
from services.hw_bridge.core_sensors import BarometerModel, LidarModel, OdometryModel, Weather
from services.hw_bridge.core_sim_floor import FloorSim, build_floors
from services.hw_bridge.sim_config import SimConfig, load_sim_config
from shared.building import Building, load_building
from shared.config import ConfigError
from shared.msgs import (
    ElevatorCall,
    ElevatorTruth,
    HelpRequest,
    LaserScan,
    Odometry,
    PeopleTruth,
    PersonTruth,
    Pressure,
    RGBDFrame,
    RobotTruth,
)
from shared.msgs.base import Header, Pose2D

DOOR_EVENT_NEAR_M = 10.0  # a robot this close to a door feels its pressure pulse


@dataclass
class _RobotSim:
    state: RobotState
    odom: OdometryModel
    baro: BarometerModel


@dataclass
class _Pending:
    t_s: float
    action: str  # "hall" | "car"
    elevator_id: str
    floor_id: str
    direction: int = 0


@dataclass
class World:
    building: Building
    cfg: SimConfig
    rng: np.random.Generator
    floors: dict[str, FloorSim] = field(init=False)
    cars: dict[str, Car] = field(init=False)
    crowd: Crowd = field(init=False)
    t_s: float = field(init=False)

    def __post_init__(self) -> None:
        self.floors = build_floors(self.building)
        ec = self.cfg.elevators
        self.cars = {}
        for e in self.building.elevators.values():
            heights = {f: self.floors[f].elevation_m for f in e.stops}
            self.cars[e.id] = Car.create(
                e.id,
                heights,
                ec.speed_mps,
                ec.accel_mps2,
                float(self.rng.uniform(*ec.door_time_s)),
                ec.dwell_s,
                ec.start_floor or None,
                ec.nudge_after_s,
                ec.nudge_door_time_s,
            )
        self.crowd = Crowd(self.floors, self.cars, self.cfg.people)
        self.t_s = self.cfg.start_time_s
        self.weather = Weather(self.cfg.barometer, self.rng)
        self.lidar = LidarModel(self.cfg.lidar)
        self.robots: dict[str, _RobotSim] = {}
        self.pending: list[_Pending] = []
        self.log: list[str] = []  # what happened (helper presses, API calls), for the node to log
        self._step_i = 0
        self._camera = None  # (module, model, scenes) once the camera is used

    # -- construction ------------------------------------------------------------------------------
    @classmethod
    def from_files(
        cls,
        building_path: str | Path,
        sim_path: str | Path | None = None,
        seed: int | None = None,
        robot: str | None = "r1",
    ) -> World:
        """Load a building and a sim file; add ``robot`` at the sim file's start (None: no
        robot)."""
        cfg = load_sim_config(sim_path)
        w = cls(
            load_building(building_path),
            cfg,
            np.random.default_rng(cfg.seed if seed is None else seed),
        )
        if robot:
            w.add_robot(robot, cfg.robot.start)
        w.spawn_people()
        return w

    def parse_start(self, start: str) -> tuple[str, float, float, float]:
        """``floor:location`` or ``floor:x,y,yaw`` (empty: first location of the reference
        floor)."""
        b = self.building
        if not start:
            f = b.floor(b.reference_floor)
            if not f.locations:
                raise ConfigError(
                    f"robot.start is empty and floor {f.id!r} has no locations: "
                    "give robot.start as floor:x,y,yaw"
                )
            return (f.id, *next(iter(f.locations.values())))
        fid, _, rest = start.partition(":")
        if fid not in b.floors:
            raise ConfigError(
                f"robot.start {start!r}: unknown floor {fid!r} (floors: {', '.join(b.floors)})"
            )
        if rest in b.floors[fid].locations:
            return (fid, *b.floors[fid].locations[rest])
        try:
            x, y, yaw = (float(v) for v in rest.split(","))
        except ValueError:
            raise ConfigError(
                f"robot.start {start!r}: {rest!r} is neither a location of floor {fid} nor x,y,yaw"
            ) from None
        return fid, x, y, yaw

    def add_robot(
        self, robot_id: str, start: str = "", pose: tuple[str, float, float, float] | None = None
    ) -> None:
        fid, x, y, yaw = pose if pose is not None else self.parse_start(start)
        if fid not in self.floors:
            raise ConfigError(f"add_robot {robot_id!r}: unknown floor {fid!r}")
        st = RobotState(robot_id, self.cfg.robot, fid, x, y, yaw)
        self.robots[robot_id] = _RobotSim(
            st, OdometryModel(self.cfg.odometry, self.rng), BarometerModel(self.cfg.barometer)
        )

    def spawn_people(self, counts: dict[str, int] | None = None) -> None:
        pc = self.cfg.people
        if counts is None:
            counts = {fid: pc.per_floor for fid in self.floors}
            if pc.on_robot_floor >= 0:
                for r in self.robots.values():
                    counts[r.state.floor_id] = pc.on_robot_floor
        self.crowd.spawn(counts, self.rng)

    # -- inputs ------------------------------------------------------------------------------------
    def set_cmd_vel(self, robot: str, v: float, w: float) -> None:
        st = self._robot(robot).state
        st.cmd_v, st.cmd_w = float(v), float(w)

    def press_hall(self, elevator_id: str, floor_id: str, direction: int) -> None:
        self._car(elevator_id).press_hall(floor_id, direction)

    def press_car(self, elevator_id: str, floor_id: str) -> None:
        self._car(elevator_id).press_car(floor_id)

    def elevator_call(self, call: ElevatorCall) -> None:
        """The direct lift API (when a building has one)."""
        if call.kind == "car":
            self.press_car(call.elevator_id, call.floor_id)
        else:
            self.press_hall(call.elevator_id, call.floor_id, 1 if call.kind == "hall_up" else -1)
        self.log.append(
            f"lift API: {call.kind} {call.elevator_id} at {call.floor_id} from {call.source or '?'}"
        )

    def help_request(self, robot: str, req: HelpRequest) -> bool:
        """A person near the robot answers: presses the hall or car button after a random delay.
        Returns False when nobody is there to help."""
        hc = self.cfg.helper
        st = self._robot(robot).state
        if not hc.enabled:
            return False
        near = [
            p
            for p in self.crowd.people
            if p.floor_id == st.floor_id and math.hypot(p.x - st.x, p.y - st.y) < hc.near_m
        ]
        if not near and not hc.always_present:
            self.log.append(f"help request {req.request_id!r}: nobody near {robot}")
            return False
        eid = req.elevator_id or self._nearest_car(st)
        if eid not in self.cars:
            self.log.append(f"help request {req.request_id!r}: unknown elevator {eid!r}")
            return False
        delay = float(self.rng.uniform(*hc.delay_s))
        if req.action == "press":
            target = req.target_floor or req.floor_id
            if target not in self.cars[eid].heights:
                self.log.append(
                    f"help request {req.request_id!r}: elevator {eid} has no floor {target!r}"
                )
                return False
            self.pending.append(_Pending(self.t_s + delay, "car", eid, target))
        else:
            fid = req.floor_id or st.floor_id
            if fid not in self.cars[eid].heights:
                self.log.append(
                    f"help request {req.request_id!r}: elevator {eid} does not stop at {fid!r}"
                )
                return False
            d = -1 if req.direction == "down" else 1
            self.pending.append(_Pending(self.t_s + delay, "hall", eid, fid, d))
        return True

    # -- simulation --------------------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        self.t_s += dt_s
        self._step_i += 1
        self.weather.step(dt_s)
        for p in [p for p in self.pending if p.t_s <= self.t_s]:
            self.pending.remove(p)
            if p.action == "car":
                self.cars[p.elevator_id].press_car(p.floor_id)
            else:
                self.cars[p.elevator_id].press_hall(p.floor_id, p.direction)
            self.log.append(f"helper pressed {p.action} {p.elevator_id} {p.floor_id}")
        self._step_elevators(dt_s)
        if self._step_i % 2 == 0:  # people at half the physics rate
            robots: dict[str, list[RobotBody]] = {}
            for r in self.robots.values():
                st = r.state
                robots.setdefault(st.floor_id, []).append(
                    RobotBody(
                        st.x, st.y, st.yaw, st.params.length_m / 2, st.params.width_m / 2, st.w
                    )
                )
            self.crowd.step(2 * dt_s, robots, self.rng)
        for r in self.robots.values():
            self._step_robot(r, dt_s)

    def _step_elevators(self, dt_s: float) -> None:
        for eid, car in self.cars.items():
            fid = car.at_floor
            blocked = hold = False
            obstruction = 0.0
            if fid is not None and car.phase != "closed":
                stop = self.floors[fid].cars[eid]
                states = [r.state for r in self.robots.values() if r.state.floor_id == fid]
                blocked, obstruction = doorway_bodies(
                    stop, self.crowd.on_floor(fid), states, self.cfg.people.radius_m
                )
                hold = self.crowd.holds_door(eid, fid) or robot_approaching(stop, states)
            car.step(dt_s, self.t_s, blocked, hold, obstruction)
            for ev in car.events:
                for r in self.robots.values():
                    st = r.state
                    dx = (
                        self.floors[ev.floor_id].cars[eid].frame
                        if ev.floor_id in self.floors
                        else None
                    )
                    near = st.in_elevator == eid or (
                        dx is not None
                        and st.floor_id == ev.floor_id
                        and math.hypot(st.x - dx.x, st.y - dx.y) < DOOR_EVENT_NEAR_M
                    )
                    if near:
                        r.baro.door_event(ev.t_s, self.rng)
            car.events.clear()

    def _step_robot(self, r: _RobotSim, dt_s: float) -> None:
        st = r.state
        if st.in_elevator:
            car = self.cars[st.in_elevator]
            if car.at_floor is not None and car.at_floor != st.floor_id:
                self._transfer(st, car.at_floor)  # arrived elsewhere: same pose relative to the car
            st.riding = car.at_floor != st.floor_id
        fl = self.floors[st.floor_id]
        if st.cmd_v or st.cmd_w or st.v or st.w:  # (a robot standing still touches nothing new)
            segs = self.door_segments(st.floor_id)
            bodies, radii, names = self._bodies(st)
            step_robot(st, fl, segs, bodies, radii, names, dt_s, int(round(self.t_s * 1e9)))
        else:
            st.contact = ""
        r.odom.step(st.v, st.w, dt_s)
        inside = [eid for eid, stop in fl.cars.items() if stop.contains(st.x, st.y)]
        st.in_elevator = inside[0] if inside else ""

    def _transfer(self, st: RobotState, to_floor: str) -> None:
        src = self.floors[st.floor_id].cars[st.in_elevator].frame
        dst = self.floors[to_floor].cars[st.in_elevator].frame
        from shared.geometry import SE2

        p = dst @ src.inverse() @ SE2(st.x, st.y, st.yaw)
        st.floor_id, st.x, st.y, st.yaw = to_floor, p.x, p.y, p.yaw

    def _bodies(self, st: RobotState) -> tuple[np.ndarray, np.ndarray, list[str]]:
        people = self.visible_people(st.floor_id)
        pts = [(x, y) for _, x, y in people]
        names = [f"person:{p.id}" for p, _, _ in people]
        rad = [self.cfg.people.radius_m] * len(pts)
        for o in self.robots.values():
            if o.state is not st and o.state.floor_id == st.floor_id:
                pts.append((o.state.x, o.state.y))
                names.append(f"robot:{o.state.id}")
                rad.append(o.state.footprint_radius())
        return np.array(pts, float).reshape(-1, 2), np.array(rad, float), names

    # -- geometry shared by the sensors ------------------------------------------------------------
    def door_segments(self, floor_id: str) -> np.ndarray:
        """(M, 2, 2) door panels of every car stop on the floor (closed where the car is away)."""
        segs = []
        for eid, stop in self.floors[floor_id].cars.items():
            s = self.cars[eid].door_segments(
                np.array(stop.door.left),
                np.array(stop.door.right),
                self.cars[eid].door_opening_at(floor_id),
            )
            if len(s):
                segs.append(s)
        return np.concatenate(segs) if segs else np.zeros((0, 2, 2))

    def visible_people(self, floor_id: str) -> list[tuple[Person, float, float]]:
        """People in floor ``floor_id``'s frame: walkers there and riders of cars stopped there or
        carrying a robot whose frame is this floor."""
        out = [(p, p.x, p.y) for p in self.crowd.on_floor(floor_id)]
        robot_cars = {
            r.state.in_elevator
            for r in self.robots.values()
            if r.state.floor_id == floor_id and r.state.in_elevator
        }
        for eid, car in self.cars.items():
            if eid in self.floors[floor_id].cars and (
                car.at_floor == floor_id or eid in robot_cars
            ):
                for p in self.crowd.riders(eid):
                    x, y = self.crowd.rider_xy(p, floor_id)
                    out.append((p, x, y))
        return out

    def _leg_circles(self, st: RobotState) -> tuple[np.ndarray, np.ndarray]:
        pts = []
        for p, x, y in self.visible_people(st.floor_id):
            q = Person(**{**p.__dict__, "x": x, "y": y}) if (x, y) != (p.x, p.y) else p
            pts.append(legs(q))
        rad = [self.cfg.people.leg_radius_m] * (2 * len(pts))
        for o in self.robots.values():
            if o.state is not st and o.state.floor_id == st.floor_id:
                pts.append(np.array([[o.state.x, o.state.y]]))
                rad.append(o.state.footprint_radius() * 0.8)
        return (np.vstack(pts) if pts else np.zeros((0, 2))), np.array(rad, float)

    # -- sensors -----------------------------------------------------------------------------------
    def _header(self, robot: str, frame: str) -> Header:
        return Header(int(round(self.t_s * 1e9)), frame, robot)

    def scan(self, robot: str) -> LaserScan:
        st = self._robot(robot).state
        circles, radii = self._leg_circles(st)
        r = self.lidar.ranges(
            self.floors[st.floor_id].caster,
            (st.x, st.y, st.yaw),
            self.door_segments(st.floor_id),
            circles,
            radii,
            self.rng,
        )
        lc = self.cfg.lidar
        return LaserScan(
            header=self._header(robot, "laser"),
            angle_min=self.lidar.angle_min,
            angle_increment=self.lidar.angle_increment,
            range_min=lc.min_range_m,
            range_max=lc.max_range_m,
            ranges=r,
            mount=Pose2D(*lc.mount),
        )

    def ranges_at(self, robot: str, rel_angles: np.ndarray) -> np.ndarray:
        """The lidar's noisy ranges along other beam angles (laser frame [rad]): emulated lidars
        of another geometry (a 360 deg RPLIDAR) measure the world through this."""
        st = self._robot(robot).state
        circles, radii = self._leg_circles(st)
        return self.lidar.ranges(
            self.floors[st.floor_id].caster,
            (st.x, st.y, st.yaw),
            self.door_segments(st.floor_id),
            circles,
            radii,
            self.rng,
            rel_angles=np.asarray(rel_angles, float),
        )

    def odometry(self, robot: str) -> Odometry:
        o = self._robot(robot).odom
        return Odometry(
            header=self._header(robot, "odom"),
            pose=Pose2D(o.x, o.y, o.yaw),
            linear_mps=o.v,
            angular_rps=o.w,
        )

    def height_m(self, robot: str) -> float:
        st = self._robot(robot).state
        if st.in_elevator:
            return self.cars[st.in_elevator].z
        return self.floors[st.floor_id].elevation_m

    def pressure(self, robot: str) -> Pressure:
        r = self._robot(robot)
        bc = self.cfg.barometer
        p = r.baro.read(self.weather, self.t_s, self.height_m(robot), self.rng)
        return Pressure(
            header=self._header(robot, "base"),
            pressure_pa=p,
            variance_pa2=bc.noise_pa**2,
            temperature_c=bc.temperature_c,
        )

    def rgbd(self, robot: str) -> RGBDFrame | None:
        """A camera frame, or None when the camera renderer (services.hw_bridge.camera) is
        absent."""
        from services.hw_bridge.core_sim_camera import render_frame

        return render_frame(self, robot)

    # -- truth -------------------------------------------------------------------------------------
    def truth_robot(self, robot: str) -> RobotTruth:
        st = self._robot(robot).state
        return RobotTruth(
            header=self._header(robot, f"{st.floor_id}/map"),
            floor_id="" if st.riding else st.floor_id,
            pose=Pose2D(st.x, st.y, st.yaw),
            linear_mps=st.v,
            angular_rps=st.w,
            in_elevator=st.in_elevator,
            collisions=list(st.collisions[-10:]),
            collision_count=st.collision_count,
        )

    def truth_people(self) -> PeopleTruth:
        out = []
        for p in self.crowd.people:
            if p.state == "ride":
                car = self.cars[p.elevator]
                x, y = self.crowd.rider_xy(p, car.nearest_floor())
                out.append(PersonTruth(p.id, "", x, y, 0.0, 0.0, p.elevator))
            else:
                out.append(PersonTruth(p.id, p.floor_id, p.x, p.y, p.vx, p.vy, ""))
        return PeopleTruth(header=self._header("", "building"), people=out)

    def truth_elevator(self, elevator_id: str) -> ElevatorTruth:
        car = self._car(elevator_id)
        passengers = [p.id for p in self.crowd.riders(elevator_id)]
        lantern = car.lantern()
        return ElevatorTruth(
            header=self._header("", "building"),
            elevator_id=elevator_id,
            car_height_m=car.z,
            floor_id=car.nearest_floor(),
            moving=car.moving,
            direction=int(np.sign(car.v)) if car.moving else car.direction,
            door_opening=car.door,
            pending_calls=car.pending(),
            passengers=passengers,
            nudging=car.nudging,
            door_held_s=car.held_s,
            lantern=lantern,
            lantern_floor_id=(car.at_floor or "") if lantern else "",
        )

    # -- helpers -----------------------------------------------------------------------------------
    def _robot(self, robot: str) -> _RobotSim:
        try:
            return self.robots[robot]
        except KeyError:
            raise KeyError(
                f"no robot {robot!r} in the world; robots: {', '.join(self.robots) or '(none)'}"
            ) from None

    def _car(self, eid: str) -> Car:
        try:
            return self.cars[eid]
        except KeyError:
            raise KeyError(
                f"no elevator {eid!r}; elevators: {', '.join(self.cars) or '(none)'}"
            ) from None

    def _nearest_car(self, st: RobotState) -> str:
        cars = self.floors[st.floor_id].cars
        if not cars:
            return ""
        return min(cars, key=lambda e: math.hypot(cars[e].frame.x - st.x, cars[e].frame.y - st.y))

    def robot_state(self, robot: str) -> RobotState:
        return self._robot(robot).state

    @property
    def stamp_ns(self) -> int:
        return int(round(self.t_s * 1e9))
