"""Plausible sample messages of every type on its own key, for the demo, benches and system tests.

``sample_message(Type, rng, i)`` builds one message of ``Type`` with values drawn from ``rng``;
``key_for(Type, robot)`` is the key that type travels on; ``mixed_traffic(robot, rng)`` yields
an endless (key, message) stream in which every type appears, sensor streams most often.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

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


def sample_message(
    typ: type[Message],
    rng: np.random.Generator,
    i: int = 0,
    robot: str = "r1",
    stamp_ns: int | None = None,
) -> Message:
    """One plausible message of ``typ`` (index ``i`` varies ids and counters)."""
    t = time.time_ns() if stamp_ns is None else stamp_ns
    h = Header(t, "3/map", robot)
    u = lambda a=0.0, b=1.0: float(rng.uniform(a, b))  # noqa: E731
    pose = Pose2D(u(-20, 20), u(-20, 20), u(-3.1, 3.1))
    if typ is LaserScan:
        return scan(rng, t, robot)
    if typ is Odometry:
        return Odometry(
            header=Header(t, "odom", robot), pose=pose, linear_mps=u(0, 1), angular_rps=u(-1, 1)
        )
    if typ is Pressure:
        return Pressure(
            header=h, pressure_pa=u(101000, 101400), variance_pa2=0.5, temperature_c=u(18, 25)
        )
    if typ is RGBDFrame:
        w, hgt = 32, 24
        return RGBDFrame(
            header=Header(t, "camera", robot),
            width=w,
            height=hgt,
            rgb_jpeg=rng.bytes(256),
            depth_mm=rng.integers(0, 8000, (hgt, w), dtype=np.uint16),
            fx=30.0,
            fy=30.0,
            cx=16.0,
            cy=12.0,
        )
    if typ is Twist:
        return Twist(header=h, linear_mps=u(0, 0.6), angular_rps=u(-1, 1))
    if typ is DoorState:
        return DoorState(
            header=h,
            elevator_id="east",
            floor_id="3",
            state=("open", "closed", "unknown")[i % 3],
            gamma=u(),
            sigma=0.9,
        )
    if typ is FloorState:
        return FloorState(
            header=h,
            floor_id="3",
            level=3,
            moving=bool(i % 2),
            confirmed=True,
            confidence=u(),
            reference_pa=101325.0,
            delta_pa=u(-50, 50),
        )
    if typ is HallLantern:
        return HallLantern(
            header=h,
            elevator_id="east",
            floor_id="3",
            direction=("up", "down", "none")[i % 3],
            confidence=u(),
        )
    if typ is ElevatorClaim:
        return ElevatorClaim(
            header=h,
            elevator_id="east",
            claimant=robot,
            from_floor="2",
            to_floor="3",
            expires_ns=t + 60_000_000_000,
        )
    if typ is ElevatorCall:
        return ElevatorCall(
            header=h, elevator_id="east", floor_id="2", kind="hall_up", source=robot
        )
    if typ is OccupancyGrid:
        return OccupancyGrid(
            header=h,
            building=BUILDING,
            floor_id="3",
            resolution_m=0.05,
            origin=Pose2D(-10.0, -5.0, 0.0),
            data=rng.choice(np.array([-1, 0, 100], np.int8), (40, 60)),
            version=i,
        )
    if typ is FloorTransform:
        return FloorTransform(
            header=h,
            building=BUILDING,
            floor_id="3",
            to_floor="2",
            x=u(),
            y=u(),
            yaw=u(-0.1, 0.1),
            rms_m=0.03,
            method="features",
        )
    if typ is PoseEstimate:
        return PoseEstimate(
            header=h,
            floor_id="3",
            pose=pose,
            covariance=list(np.diag([u(0, 0.1), u(0, 0.1), u(0, 0.05)]).ravel()),
            particles=500,
            converged=True,
        )
    if typ is Path:
        return Path(header=h, floor_id="3", goal_id=f"g{i}", poses=rng.uniform(-10, 10, (25, 3)))
    if typ is NavGoal:
        return NavGoal(
            header=h,
            goal_id=f"g{i}",
            floor_id="3",
            x=pose.x,
            y=pose.y,
            yaw=pose.yaw,
            mode="enter_elevator",
            elevator_id="east",
        )
    if typ is NavGoalReply:
        return NavGoalReply(header=h, goal_id=f"g{i}", accepted=True)
    if typ is NavStatus:
        return NavStatus(
            header=h, goal_id=f"g{i}", state="active", progress=u(), distance_remaining_m=u(0, 30)
        )
    if typ is PeopleTracks:
        tracks = [
            Track(
                id=j,
                x=u(-5, 5),
                y=u(-5, 5),
                vx=u(-1, 1),
                vy=u(-1, 1),
                covariance=list(np.diag(rng.uniform(0, 0.2, 4)).ravel()),
                confidence=u(),
                sensors=["legs"],
            )
            for j in range(int(rng.integers(0, 5)))
        ]
        return PeopleTracks(
            header=h,
            floor_id="3",
            tracks=tracks,
            car=CarOccupancy(
                elevator_id="east", people_in_car=len(tracks), free_area_m2=u(0, 4), observed=True
            ),
        )
    if typ is TaskGoal:
        return TaskGoal(header=h, goal_id=f"t{i}", floor_id="3", location="302")
    if typ is TaskGoalReply:
        return TaskGoalReply(header=h, goal_id=f"t{i}", accepted=True)
    if typ is TaskCancel:
        return TaskCancel(header=h, goal_id=f"t{i}")
    if typ is TaskStatus:
        return TaskStatus(
            header=h,
            goal_id=f"t{i}",
            state_path=["ride", "wait_target_floor"],
            phase="ride",
            elapsed_s=u(0, 100),
            outcome="running",
            floor_id="2",
            elevator_id="east",
            rides=1,
        )
    if typ is HelpRequest:
        return HelpRequest(
            header=h,
            request_id=f"h{i}",
            elevator_id="east",
            floor_id="2",
            action="press",
            target_floor="3",
            text="Could you press 3, please?",
        )
    if typ is Clock:
        return Clock(header=Header(t, "", ""), real_time_factor=1.0)
    if typ is RobotTruth:
        return RobotTruth(header=h, floor_id="3", pose=pose, linear_mps=u(0, 1), collision_count=0)
    if typ is PeopleTruth:
        return PeopleTruth(
            header=h,
            people=[PersonTruth(id=j, floor_id="3", x=u(-5, 5), y=u(-5, 5)) for j in range(3)],
        )
    if typ is ElevatorTruth:
        return ElevatorTruth(
            header=h,
            elevator_id="east",
            car_height_m=u(0, 8),
            floor_id="2",
            moving=True,
            direction=1,
            pending_calls=["3"],
            passengers=[1],
        )
    if typ is Health:
        return Health(
            header=h,
            service="sample",
            instance=robot,
            uptime_s=float(i),
            cpu_fraction=u(),
            msgs_in={"a": i},
            msgs_out={"b": 2 * i},
            devices={
                "lidar": DeviceHealth(
                    driver="hokuyo_scip",
                    endpoint="127.0.0.1:10940",
                    state="connected",
                    connects=1,
                    readings=i,
                )
            },
        )
    if typ is DevicePlug:
        return DevicePlug(header=h, device="lidar", plugged=bool(i % 2))
    raise KeyError(f"no sample for {typ.__name__}")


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
