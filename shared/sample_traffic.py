"""Plausible sample messages of every type on its own key, for the demo, benches and system tests.

``sample_message(Type, rng, i)`` builds one message of ``Type`` with values drawn from ``rng``;
``key_for(Type, robot)`` is the key that type travels on; ``mixed_traffic(robot, rng)`` yields
an endless (key, message) stream in which every type appears, sensor streams most often.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from shared import keys
from shared.msgs import (
    ALL_MESSAGE_TYPES,
    CarOccupancy,
    Clock,
    DeviceHealth,
    DevicePlug,
    DoorState,
    ElevatorCall,
    ElevatorClaim,
    ElevatorTruth,
    FloorState,
    FloorTransform,
    HallLantern,
    Header,
    Health,
    HelpRequest,
    LaserScan,
    Message,
    NavGoal,
    NavGoalReply,
    NavStatus,
    OccupancyGrid,
    Odometry,
    Path,
    PeopleTracks,
    PeopleTruth,
    PersonTruth,
    Pose2D,
    PoseEstimate,
    Pressure,
    RGBDFrame,
    RobotTruth,
    TaskCancel,
    TaskGoal,
    TaskGoalReply,
    TaskStatus,
    Track,
    Twist,
)

BUILDING = "gdc"
SCAN_BEAMS = 1081

_KEYS = {
    LaserScan: lambda r: keys.scan(r),
    Odometry: lambda r: keys.odom(r),
    Pressure: lambda r: keys.pressure(r),
    RGBDFrame: lambda r: keys.rgbd(r),
    Twist: lambda r: keys.cmd_vel(r),
    DoorState: lambda r: keys.elevator_door(r),
    FloorState: lambda r: keys.elevator_floor(r),
    HallLantern: lambda r: keys.elevator_lantern(r),
    ElevatorClaim: lambda r: keys.elevator_claim(BUILDING, "east"),
    ElevatorCall: lambda r: keys.elevator_call(BUILDING, "east"),
    OccupancyGrid: lambda r: keys.robot_map(r),
    FloorTransform: lambda r: keys.building_transform(BUILDING, "3"),
    PoseEstimate: lambda r: keys.nav_pose(r),
    Path: lambda r: keys.nav_path(r),
    NavGoal: lambda r: keys.nav_goal(r),
    NavGoalReply: lambda r: keys.nav_goal(r),
    NavStatus: lambda r: keys.nav_status(r),
    PeopleTracks: lambda r: keys.people(r),
    TaskGoal: lambda r: keys.task_goal(r),
    TaskGoalReply: lambda r: keys.task_goal(r),
    TaskCancel: lambda r: keys.task_cancel(r),
    TaskStatus: lambda r: keys.task_status(r),
    HelpRequest: lambda r: keys.hri_request(r),
    Clock: lambda r: keys.sim_clock(),
    RobotTruth: lambda r: keys.truth_robot(r),
    PeopleTruth: lambda r: keys.truth_people(),
    ElevatorTruth: lambda r: keys.truth_elevator("east"),
    Health: lambda r: keys.health("sample", r),
    DevicePlug: lambda r: keys.sim_device_plug(r),
}
assert set(_KEYS) == set(ALL_MESSAGE_TYPES), "every message type needs a sample key"


def key_for(typ: type[Message], robot: str = "r1") -> str:
    return _KEYS[typ](robot)


def scan(
    rng: np.random.Generator, stamp_ns: int = 0, robot: str = "r1", beams: int = SCAN_BEAMS
) -> LaserScan:
    ranges = rng.uniform(0.1, 30.0, beams).astype(np.float32)
    ranges[rng.random(beams) < 0.02] = np.inf
    return LaserScan(
        header=Header(stamp_ns, "laser", robot),
        angle_min=-2.356,
        angle_increment=4.712 / (beams - 1),
        range_min=0.05,
        range_max=30.0,
        ranges=ranges,
        mount=Pose2D(0.2, 0.0, 0.0),
    )


@dataclass(frozen=True)
class _Draw:
    """What every sample builder gets: the generator, index, robot, stamp, header and a pose."""

    rng: np.random.Generator
    i: int
    robot: str
    t: int
    h: Header
    pose: Pose2D

    def u(self, a: float = 0.0, b: float = 1.0) -> float:
        return float(self.rng.uniform(a, b))


def sample_message(
    typ: type[Message],
    rng: np.random.Generator,
    i: int = 0,
    robot: str = "r1",
    stamp_ns: int | None = None,
) -> Message:
    """One plausible message of ``typ`` (index ``i`` varies ids and counters)."""
    t = time.time_ns() if stamp_ns is None else stamp_ns
    u = lambda a=0.0, b=1.0: float(rng.uniform(a, b))  # noqa: E731
    pose = Pose2D(u(-20, 20), u(-20, 20), u(-3.1, 3.1))  # drawn for every type, first
    build = _SAMPLES.get(typ)
    if build is None:
        raise KeyError(f"no sample for {typ.__name__}")
    return build(_Draw(rng, i, robot, t, Header(t, "3/map", robot), pose))


def _odometry(d: _Draw) -> Odometry:
    return Odometry(
        header=Header(d.t, "odom", d.robot),
        pose=d.pose,
        linear_mps=d.u(0, 1),
        angular_rps=d.u(-1, 1),
    )


def _pressure(d: _Draw) -> Pressure:
    return Pressure(
        header=d.h, pressure_pa=d.u(101000, 101400), variance_pa2=0.5, temperature_c=d.u(18, 25)
    )


def _rgbd(d: _Draw) -> RGBDFrame:
    w, hgt = 32, 24
    return RGBDFrame(
        header=Header(d.t, "camera", d.robot),
        width=w,
        height=hgt,
        rgb_jpeg=d.rng.bytes(256),
        depth_mm=d.rng.integers(0, 8000, (hgt, w), dtype=np.uint16),
        fx=30.0,
        fy=30.0,
        cx=16.0,
        cy=12.0,
    )


def _twist(d: _Draw) -> Twist:
    return Twist(header=d.h, linear_mps=d.u(0, 0.6), angular_rps=d.u(-1, 1))


def _door(d: _Draw) -> DoorState:
    return DoorState(
        header=d.h,
        elevator_id="east",
        floor_id="3",
        state=("open", "closed", "unknown")[d.i % 3],
        gamma=d.u(),
        sigma=0.9,
    )


def _floor(d: _Draw) -> FloorState:
    return FloorState(
        header=d.h,
        floor_id="3",
        level=3,
        moving=bool(d.i % 2),
        confirmed=True,
        confidence=d.u(),
        reference_pa=101325.0,
        delta_pa=d.u(-50, 50),
    )


def _lantern(d: _Draw) -> HallLantern:
    return HallLantern(
        header=d.h,
        elevator_id="east",
        floor_id="3",
        direction=("up", "down", "none")[d.i % 3],
        confidence=d.u(),
    )


def _claim(d: _Draw) -> ElevatorClaim:
    return ElevatorClaim(
        header=d.h,
        elevator_id="east",
        claimant=d.robot,
        from_floor="2",
        to_floor="3",
        expires_ns=d.t + 60_000_000_000,
    )


def _call(d: _Draw) -> ElevatorCall:
    return ElevatorCall(
        header=d.h, elevator_id="east", floor_id="2", kind="hall_up", source=d.robot
    )


def _grid(d: _Draw) -> OccupancyGrid:
    return OccupancyGrid(
        header=d.h,
        building=BUILDING,
        floor_id="3",
        resolution_m=0.05,
        origin=Pose2D(-10.0, -5.0, 0.0),
        data=d.rng.choice(np.array([-1, 0, 100], np.int8), (40, 60)),
        version=d.i,
    )


def _floor_transform(d: _Draw) -> FloorTransform:
    return FloorTransform(
        header=d.h,
        building=BUILDING,
        floor_id="3",
        to_floor="2",
        x=d.u(),
        y=d.u(),
        yaw=d.u(-0.1, 0.1),
        rms_m=0.03,
        method="features",
    )


def _pose_estimate(d: _Draw) -> PoseEstimate:
    return PoseEstimate(
        header=d.h,
        floor_id="3",
        pose=d.pose,
        covariance=list(np.diag([d.u(0, 0.1), d.u(0, 0.1), d.u(0, 0.05)]).ravel()),
        particles=500,
        converged=True,
    )


def _path(d: _Draw) -> Path:
    return Path(header=d.h, floor_id="3", goal_id=f"g{d.i}", poses=d.rng.uniform(-10, 10, (25, 3)))


def _nav_goal(d: _Draw) -> NavGoal:
    return NavGoal(
        header=d.h,
        goal_id=f"g{d.i}",
        floor_id="3",
        x=d.pose.x,
        y=d.pose.y,
        yaw=d.pose.yaw,
        mode="enter_elevator",
        elevator_id="east",
    )


def _nav_status(d: _Draw) -> NavStatus:
    return NavStatus(
        header=d.h,
        goal_id=f"g{d.i}",
        state="active",
        progress=d.u(),
        distance_remaining_m=d.u(0, 30),
    )


def _people(d: _Draw) -> PeopleTracks:
    u = d.u
    tracks = [
        Track(
            id=j,
            x=u(-5, 5),
            y=u(-5, 5),
            vx=u(-1, 1),
            vy=u(-1, 1),
            covariance=list(np.diag(d.rng.uniform(0, 0.2, 4)).ravel()),
            confidence=u(),
            sensors=["legs"],
        )
        for j in range(int(d.rng.integers(0, 5)))
    ]
    return PeopleTracks(
        header=d.h,
        floor_id="3",
        tracks=tracks,
        car=CarOccupancy(
            elevator_id="east", people_in_car=len(tracks), free_area_m2=u(0, 4), observed=True
        ),
    )


def _task_status(d: _Draw) -> TaskStatus:
    return TaskStatus(
        header=d.h,
        goal_id=f"t{d.i}",
        state_path=["ride", "wait_target_floor"],
        phase="ride",
        elapsed_s=d.u(0, 100),
        outcome="running",
        floor_id="2",
        elevator_id="east",
        rides=1,
    )


def _help(d: _Draw) -> HelpRequest:
    return HelpRequest(
        header=d.h,
        request_id=f"h{d.i}",
        elevator_id="east",
        floor_id="2",
        action="press",
        target_floor="3",
        text="Could you press 3, please?",
    )


def _robot_truth(d: _Draw) -> RobotTruth:
    return RobotTruth(
        header=d.h, floor_id="3", pose=d.pose, linear_mps=d.u(0, 1), collision_count=0
    )


def _people_truth(d: _Draw) -> PeopleTruth:
    return PeopleTruth(
        header=d.h,
        people=[PersonTruth(id=j, floor_id="3", x=d.u(-5, 5), y=d.u(-5, 5)) for j in range(3)],
    )


def _elevator_truth(d: _Draw) -> ElevatorTruth:
    return ElevatorTruth(
        header=d.h,
        elevator_id="east",
        car_height_m=d.u(0, 8),
        floor_id="2",
        moving=True,
        direction=1,
        pending_calls=["3"],
        passengers=[1],
    )


def _health(d: _Draw) -> Health:
    return Health(
        header=d.h,
        service="sample",
        instance=d.robot,
        uptime_s=float(d.i),
        cpu_fraction=d.u(),
        msgs_in={"a": d.i},
        msgs_out={"b": 2 * d.i},
        devices={
            "lidar": DeviceHealth(
                driver="hokuyo_scip",
                endpoint="127.0.0.1:10940",
                state="connected",
                connects=1,
                readings=d.i,
            )
        },
    )


_SAMPLES: dict[type[Message], Callable[[_Draw], Message]] = {
    LaserScan: lambda d: scan(d.rng, d.t, d.robot),
    Odometry: _odometry,
    Pressure: _pressure,
    RGBDFrame: _rgbd,
    Twist: _twist,
    DoorState: _door,
    FloorState: _floor,
    HallLantern: _lantern,
    ElevatorClaim: _claim,
    ElevatorCall: _call,
    OccupancyGrid: _grid,
    FloorTransform: _floor_transform,
    PoseEstimate: _pose_estimate,
    Path: _path,
    NavGoal: _nav_goal,
    NavGoalReply: lambda d: NavGoalReply(header=d.h, goal_id=f"g{d.i}", accepted=True),
    NavStatus: _nav_status,
    PeopleTracks: _people,
    TaskGoal: lambda d: TaskGoal(header=d.h, goal_id=f"t{d.i}", floor_id="3", location="302"),
    TaskGoalReply: lambda d: TaskGoalReply(header=d.h, goal_id=f"t{d.i}", accepted=True),
    TaskCancel: lambda d: TaskCancel(header=d.h, goal_id=f"t{d.i}"),
    TaskStatus: _task_status,
    HelpRequest: _help,
    Clock: lambda d: Clock(header=Header(d.t, "", ""), real_time_factor=1.0),
    RobotTruth: _robot_truth,
    PeopleTruth: _people_truth,
    ElevatorTruth: _elevator_truth,
    Health: _health,
    DevicePlug: lambda d: DevicePlug(header=d.h, device="lidar", plugged=bool(d.i % 2)),
}


# Relative rates of the mixed stream: sensors dominate, as on a robot.
_WEIGHTS = {
    LaserScan: 20,
    Odometry: 25,
    Pressure: 10,
    Twist: 10,
    RGBDFrame: 2,
    PoseEstimate: 5,
    PeopleTracks: 5,
}


def mixed_traffic(
    robot: str = "r1", rng: np.random.Generator | None = None
) -> Iterator[tuple[str, Message]]:
    """Endless (key, message) stream; the first len(ALL_MESSAGE_TYPES) items cover every type
    once."""
    rng = rng or np.random.default_rng(0)
    types = list(ALL_MESSAGE_TYPES)
    weights = np.array([_WEIGHTS.get(t, 1) for t in types], float)
    weights /= weights.sum()
    i = 0
    for typ in types:
        yield key_for(typ, robot), sample_message(typ, rng, i, robot)
        i += 1
    while True:
        typ = types[int(rng.choice(len(types), p=weights))]
        yield key_for(typ, robot), sample_message(typ, rng, i, robot)
        i += 1
