"""Node on InMemoryBus: door state per scan, floor state per pressure sample, bad input, startup."""

from __future__ import annotations

import math

import numpy as np

from services.elevator_monitor.config import MonitorConfig
from services.elevator_monitor.node import ElevatorMonitorNode
from shared import keys
from shared.building import load_building
from shared.bus import InMemoryBus
from shared.clock import ManualClock
from shared.codec import decode
from shared.msgs import (
    DoorState,
    FloorState,
    Header,
    LaserScan,
    Pose2D,
    PoseEstimate,
    Pressure,
    TaskStatus,
)

N = 1081
AMIN = -0.75 * math.pi
INC = 1.5 * math.pi / (N - 1)


def rig(gdc_building, **cfg):
    net = InMemoryBus.Network()
    bus, probe = InMemoryBus(net), InMemoryBus(net)
    got: dict[str, list] = {"door": [], "floor": []}
    probe.subscribe(
        keys.elevator_door("r1"), lambda k, b: got["door"].append(decode(b, DoorState, k))
    )
    probe.subscribe(
        keys.elevator_floor("r1"), lambda k, b: got["floor"].append(decode(b, FloorState, k))
    )
    clock = ManualClock(1_000_000_000)
    b = load_building(gdc_building)
    node = ElevatorMonitorNode(bus, "r1", b, MonitorConfig(initial_floor="2", **cfg), clock)
    return node, probe, got, clock, b


def flat_wall_scan(stamp_ns: int, dist_m: float) -> LaserScan:
    """A scan from a laser facing a wall at dist_m straight ahead (perpendicular)."""
    a = AMIN + INC * np.arange(N)
    r = np.where(np.cos(a) > 0.05, dist_m / np.maximum(np.cos(a), 1e-3), np.inf).astype(np.float32)
    return LaserScan(
        header=Header(stamp_ns, "laser", "r1"),
        angle_min=AMIN,
        angle_increment=INC,
        range_min=0.05,
        range_max=30.0,
        ranges=r,
    )


def test_door_state_per_scan_with_pose_and_planner_elevator(gdc_building):
    node, probe, got, clock, b = rig(gdc_building)
    door = b.elevators["east"].stops["2"]  # y = -3.45, car at +y; front location faces it
    probe.publish(
        keys.task_status("r1"),
        TaskStatus(
            header=Header(clock.now_ns(), "", "r1"),
            phase="wait_car",
            floor_id="2",
            elevator_id="east",
        ),
    )
    probe.publish(
        keys.nav_pose("r1"),
        PoseEstimate(
            header=Header(clock.now_ns(), "2/map", "r1"),
            floor_id="2",
            pose=Pose2D(door.center[0], door.center[1] - 1.0, math.pi / 2),
        ),
    )
    for i in range(3):
        probe.publish(
            keys.scan("r1"), flat_wall_scan(clock.now_ns() + i, 1.0)
        )  # closed door 1 m ahead
    east = [d for d in got["door"] if d.elevator_id == "east"]
    assert [d.state for d in east] == ["unknown", "closed", "closed"] and east[-1].sigma > 0
    assert got["door"][0].elevator_id == "east"  # the planner's door first in each scan's batch
    for i in range(3):
        probe.publish(
            keys.scan("r1"), flat_wall_scan(clock.now_ns() + 10 + i, 3.0)
        )  # nothing at the line: open
    east = [d for d in got["door"] if d.elevator_id == "east"]
    assert east[-1].state == "open" and east[-1].gamma == 1.0


def test_every_door_of_the_floor_in_range_is_reported_per_scan(gdc_building):
    """A robot waiting at the east car also sees the west car 3.7 m away (a lobby of cars: take
    the first that comes)."""
    node, probe, got, clock, b = rig(gdc_building)
    door = b.elevators["east"].stops["2"]
    probe.publish(
        keys.task_status("r1"),
        TaskStatus(
            header=Header(clock.now_ns(), "", "r1"),
            phase="wait_car",
            floor_id="2",
            elevator_id="east",
        ),
    )
    probe.publish(
        keys.nav_pose("r1"),
        PoseEstimate(
            header=Header(clock.now_ns(), "2/map", "r1"),
            floor_id="2",
            pose=Pose2D(door.center[0], door.center[1] - 1.0, math.pi / 2),
        ),
    )
    for i in range(3):
        probe.publish(keys.scan("r1"), flat_wall_scan(clock.now_ns() + i, 1.0))
    per_scan = {}
    for d in got["door"]:
        per_scan.setdefault(d.header.stamp_ns, []).append(d.elevator_id)
    in_range = sorted(
        e.id
        for e in b.elevators.values()
        if "2" in e.stops
        and math.dist(e.stops["2"].center, (door.center[0], door.center[1] - 1.0)) <= 6.0
    )
    assert len(in_range) >= 2 and all(
        ids[0] == "east" and sorted(ids) == in_range for ids in per_scan.values()
    )
    node.config = MonitorConfig(initial_floor="2", watch_other_doors=False)
    n = len(got["door"])
    probe.publish(keys.scan("r1"), flat_wall_scan(clock.now_ns() + 5, 1.0))
    assert [d.elevator_id for d in got["door"][n:]] == ["east"]


def test_scan_without_pose_is_unknown_and_bad_scan_is_dropped(gdc_building):
    node, probe, got, clock, _ = rig(gdc_building)
    probe.publish(keys.scan("r1"), flat_wall_scan(1, 1.0))
    assert got["door"][-1].state == "unknown" and "pose" in got["door"][-1].reason
    bad = LaserScan(
        header=Header(2, "laser", "r1"),
        angle_min=0.0,
        angle_increment=0.0,
        range_max=30.0,
        ranges=np.ones(10, np.float32),
    )
    probe.publish(keys.scan("r1"), bad)
    probe.publish(keys.scan("r1"), b"\x00garbage")
    assert len(got["door"]) == 1
    # the codec's value rules refuse a zero angle increment as they refuse garbage
    assert node.node.stats.decode_errors[keys.scan("r1")] == 2


def test_floor_state_waits_for_startup_then_publishes_initial_floor(gdc_building):
    node, probe, got, clock, _ = rig(gdc_building, startup_wait_s=1.0)
    probe.publish(
        keys.pressure("r1"), Pressure(header=Header(clock.now_ns(), "", "r1"), pressure_pa=100500.0)
    )
    assert got["floor"] == []  # held back: the planner may still say "ride"
    clock.advance(1.1)
    node.tick()
    assert got["floor"][-1].floor_id == "2" and got["floor"][-1].confirmed
    for i in range(40):
        clock.advance(0.1)
        probe.publish(
            keys.pressure("r1"),
            Pressure(
                header=Header(clock.now_ns(), "", "r1"), pressure_pa=100500.0 + float(np.sin(i))
            ),
        )
    assert got["floor"][-1].confirmed and got["floor"][-1].reference_pa is not None
    probe.publish(
        keys.pressure("r1"),
        Pressure(header=Header(clock.now_ns(), "", "r1"), pressure_pa=float("nan")),
    )
    assert node.node.stats.decode_errors[keys.pressure("r1")] == 1  # the codec refuses NaN


def hear_the_planner_riding(probe, clock, pressure_pa: float = 100500.0) -> None:
    """What a monitor restarted mid-ride hears first: the planner riding, then the barometer."""
    probe.publish(
        keys.task_status("r1"),
        TaskStatus(
            header=Header(clock.now_ns(), "", "r1"), phase="ride", floor_id="2", elevator_id="east"
        ),
    )
    for _ in range(5):
        clock.advance(0.1)
        probe.publish(
            keys.pressure("r1"),
            Pressure(header=Header(clock.now_ns(), "", "r1"), pressure_pa=pressure_pa),
        )


def test_restart_mid_ride_publishes_unknown(gdc_building):
    node, probe, got, clock, _ = rig(gdc_building)
    hear_the_planner_riding(probe, clock)
    assert got["floor"] and all(f.floor_id == "" and not f.confirmed for f in got["floor"])
