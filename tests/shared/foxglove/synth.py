"""A small synthetic mission log in the recorder's format, on the real GDC building (floors 2, 3).

The robot drives along +x on floor 2 (odometry and nav agree up to a fixed map -> odom offset per
floor), rides the east car from 12 s to 18 s, and is localised on floor 3 from 18 s. Every message
is a real liftnav message encoded as on the bus; receive (log) times are wall times, header stamps
the sim clock (08:00 of day 0 + t), as `liftnav demo` records them.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from shared import keys
from shared.codec import encode
from shared.mcaplog import McapLogWriter
from shared.msgs import (
    CarOccupancy,
    Clock,
    DoorState,
    ElevatorTruth,
    FloorState,
    Header,
    Health,
    HelpRequest,
    LaserScan,
    NavStatus,
    OccupancyGrid,
    Odometry,
    PeopleTracks,
    PeopleTruth,
    PersonTruth,
    Pose2D,
    PoseEstimate,
    RGBDFrame,
    TaskStatus,
    Track,
)
from shared.msgs import Path as NavPath

R = "r1"
SIM_T0_NS = 28_800 * 1_000_000_000
WALL_T0_NS = 1_765_000_000 * 1_000_000_000
RECEIVE_DELAY_NS = 2_000_000
RIDE_START_S, RIDE_END_S = 12.0, 18.0
# map -> odom of each floor: where odometry's origin lies in that floor's map frame
MAP_ODOM = {"2": (1.0, -2.0, 0.3), "3": (-4.0, 5.0, -1.2)}
SCAN_BEAMS = 181


@dataclass(frozen=True)
class SynthLog:
    path: Path
    counts: dict[str, int]
    duration_s: float


def odom_pose(t: float) -> tuple[float, float, float]:
    """The robot's odometry pose: +x at 0.5 m/s, standing still during the ride."""
    d = 0.5 * min(t, RIDE_START_S) + 0.5 * max(0.0, t - RIDE_END_S)
    return (d, 0.0, 0.0)


def floor_at(t: float) -> str:
    return "2" if t < RIDE_END_S else "3"


def map_pose(t: float) -> tuple[float, float, float]:
    ox, oy, oyaw = MAP_ODOM[floor_at(t)]
    x, y, yaw = odom_pose(t)
    c, s = math.cos(oyaw), math.sin(oyaw)
    return (ox + c * x - s * y, oy + s * x + c * y, oyaw + yaw)


def door_state(t: float) -> tuple[str, str]:
    """(floor, state) the monitor reports for the east car at time t."""
    if t < RIDE_END_S:
        return "2", "open" if 8.0 <= t < RIDE_START_S else "closed"
    return "3", "open" if t < 20.0 else "closed"


def _jpeg(w: int = 32, h: int = 24) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.full((h, w, 3), (40, 120, 200), np.uint8)).save(buf, "JPEG")
    return buf.getvalue()


def _grid(floor: str, t_ns: int) -> OccupancyGrid:
    data = np.zeros((30, 40), np.int8)
    data[0, :] = data[-1, :] = 100
    data[:, 0] = data[:, -1] = 100
    data[10:12, 10:20] = -1
    return OccupancyGrid(
        header=Header(t_ns, f"{floor}/map", ""),
        building="gdc",
        floor_id=floor,
        resolution_m=0.5,
        origin=Pose2D(-10.0, -7.5, 0.0),
        data=data,
        version=1,
    )


def _messages(t: float, i: int, jpeg: bytes) -> list[tuple[str, object]]:
    """Everything published at tick i (t = i * 20 ms)."""
    ns = SIM_T0_NS + int(round(t * 1e9))
    out: list[tuple[str, object]] = [(keys.sim_clock(), Clock(header=Header(ns, "sim", "")))]
    x, y, yaw = odom_pose(t)
    out.append(
        (
            keys.odom(R),
            Odometry(header=Header(ns, "odom", R), pose=Pose2D(x, y, yaw), linear_mps=0.5),
        )
    )
    fl = floor_at(t)
    if i % 5 == 0:  # 10 Hz
        out += _at_10hz(t, ns, fl)
    if i % 10 == 0:  # 5 Hz
        out.append(_camera(ns, jpeg))
    if i % 25 == 0:  # 2 Hz
        out += _at_2hz(t, ns, fl)
    if i % 50 == 0:  # 1 Hz
        out.append(
            (
                keys.health("nav", R),
                Health(
                    header=Header(ns, "", R),
                    service="nav",
                    instance=R,
                    cpu_fraction=0.2 + 0.01 * t,
                    msgs_in={"scan": i},
                ),
            )
        )
    if i == 5 or i == int(RIDE_END_S * 50) + 5:
        out.append((keys.robot_map(R), _grid(fl, ns)))
    if i == 450:
        out.append(_help_request(ns))
    return out


def _at_10hz(t: float, ns: int, fl: str) -> list[tuple[str, object]]:
    """Scan, pose, people, door, elevator and people truth, floor."""
    out: list[tuple[str, object]] = [_scan(ns)]
    mx, my, myaw = map_pose(t)
    out.append(
        (
            keys.nav_pose(R),
            PoseEstimate(
                header=Header(ns, f"{fl}/map", R),
                floor_id=fl,
                pose=Pose2D(mx, my, myaw),
                converged=True,
            ),
        )
    )
    tracks = [
        Track(id=7, x=mx + 2.0, y=my + 1.0, vx=0.3, confidence=0.9, sensors=["legs"]),
        Track(id=12, x=mx - 1.0, y=my - 2.0, confidence=0.8, sensors=["camera"]),
    ]
    out.append(
        (
            keys.people(R),
            PeopleTracks(
                header=Header(ns, f"{fl}/map", R),
                floor_id=fl,
                tracks=tracks,
                car=CarOccupancy(elevator_id="east", observed=False),
            ),
        )
    )
    dfloor, dstate = door_state(t)
    out.append(
        (
            keys.elevator_door(R),
            DoorState(
                header=Header(ns, f"{dfloor}/map", R),
                elevator_id="east",
                floor_id=dfloor,
                state=dstate,
                gamma=0.7 if dstate == "open" else 0.1,
                sigma=0.4,
            ),
        )
    )
    riding = RIDE_START_S <= t < RIDE_END_S
    out.append(
        (
            keys.truth_elevator("east"),
            ElevatorTruth(
                header=Header(ns, "sim", ""),
                elevator_id="east",
                floor_id="2" if t < 15.0 else "3",
                moving=riding,
                direction=1 if riding else 0,
                door_opening=1.0 if dstate == "open" else 0.0,
            ),
        )
    )
    out.append(
        (
            keys.truth_people(),
            PeopleTruth(
                header=Header(ns, "sim", ""),
                people=[PersonTruth(id=1, floor_id=fl, x=mx + 2.1, y=my + 1.0)],
            ),
        )
    )
    out.append(_floor_state(ns, fl, riding))
    return out


def _floor_state(ns: int, fl: str, riding: bool) -> tuple[str, object]:
    """The barometer's floor: none while the car rides."""
    return (
        keys.elevator_floor(R),
        FloorState(
            header=Header(ns, "base", R),
            floor_id="" if riding else fl,
            level=None if riding else int(fl),
            moving=riding,
            confirmed=not riding,
            reference_pa=None,
        ),
    )


def _scan(ns: int) -> tuple[str, object]:
    ranges = np.full(SCAN_BEAMS, 4.0, np.float32)
    ranges[::10] = np.inf
    return (
        keys.scan(R),
        LaserScan(
            header=Header(ns, "laser", R),
            angle_min=-math.pi / 2,
            angle_increment=math.pi / (SCAN_BEAMS - 1),
            range_min=0.05,
            range_max=10.0,
            ranges=ranges,
            mount=Pose2D(0.2, 0.0, 0.0),
        ),
    )


def _camera(ns: int, jpeg: bytes) -> tuple[str, object]:
    return (
        keys.rgbd(R),
        RGBDFrame(
            header=Header(ns, "camera", R),
            width=32,
            height=24,
            rgb_jpeg=jpeg,
            depth_mm=np.full((24, 32), 1500, np.uint16),
            fx=30.0,
            fy=30.0,
            cx=16.0,
            cy=12.0,
            mount=Pose2D(0.1, 0.0, 0.0),
            mount_height_m=1.2,
        ),
    )


def _at_2hz(t: float, ns: int, fl: str) -> list[tuple[str, object]]:
    """Task status, nav status and nav path."""
    out: list[tuple[str, object]] = []
    phase, path = _phase(t)
    out.append(
        (
            keys.task_status(R),
            TaskStatus(
                header=Header(ns, "", R),
                goal_id="g1",
                state_path=path,
                phase=phase,
                elapsed_s=t,
                outcome="succeeded" if t >= 28.0 else "running",
                floor_id=fl,
                elevator_id="east",
                rides=int(t >= RIDE_END_S),
            ),
        )
    )
    out.append(
        (
            keys.nav_status(R),
            NavStatus(
                header=Header(ns, "", R),
                goal_id="n1",
                state="failed" if 20.0 <= t < 21.0 else "active",
            ),
        )
    )
    px, py, _ = map_pose(t)
    poses = np.array([[px + k * 0.5, py, 0.0] for k in range(5)])
    out.append(
        (
            keys.nav_path(R),
            NavPath(header=Header(ns, f"{fl}/map", R), floor_id=fl, goal_id="n1", poses=poses),
        )
    )
    return out


def _help_request(ns: int) -> tuple[str, object]:
    return (
        keys.hri_request(R),
        HelpRequest(
            header=Header(ns, "", R),
            request_id="h1",
            elevator_id="east",
            floor_id="2",
            action="press",
            target_floor="3",
            text="please press 3",
        ),
    )


def _phase(t: float) -> tuple[str, list[str]]:
    if t < 8.0:
        return "go_to_elevator", ["go_to_elevator", "drive"]
    if t < RIDE_START_S:
        return "enter", ["enter", "drive_in"]
    if t < RIDE_END_S:
        return "ride", ["ride", "wait_target_floor"]
    if t < 28.0:
        return "go_to_destination", ["go_to_destination", "drive"]
    return "done", ["done"]


def write_synth_log(path: Path, duration_s: float = 30.0) -> SynthLog:
    """Write the log (one file, recorder layout); returns per-key counts."""
    w = McapLogWriter(path)
    counts: dict[str, int] = {}
    jpeg = _jpeg()
    for i in range(int(round(duration_s * 50))):
        t = i * 0.02
        for key, msg in _messages(t, i, jpeg):
            ns = msg.header.stamp_ns
            w.write(
                key,
                encode(msg),
                ns - SIM_T0_NS + WALL_T0_NS + RECEIVE_DELAY_NS,
                ns,
                msg.__struct_config__.tag,
            )
            counts[key] = counts.get(key, 0) + 1
    w.close()
    return SynthLog(path, counts, duration_s)
