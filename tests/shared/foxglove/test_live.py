"""`liftnav view`'s server, watched by a client speaking Foxglove's WebSocket protocol (the
`websockets` package): it subscribes and receives scans (decoded with the advertised protobuf
schema), follows the sim clock, gets latched maps late, and sends goals to the task planner."""

from __future__ import annotations

import asyncio
import base64
import json
import threading

import numpy as np
import pytest
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory

from shared import keys
from shared.building import load_building
from shared.bus import InMemoryBus
from shared.codec import decode, encode
from shared.foxglove.live import LiveView
from shared.foxglove.wsclient import FoxgloveClient
from shared.msgs import Clock, Header, LaserScan, OccupancyGrid, Pose2D, TaskGoal, TaskGoalReply
from tests.conftest import GDC_BUILDING

T0 = 28_800 * 10**9


def _scan(i: int) -> bytes:
    r = np.full(90, 2.5, np.float32)
    r[0] = np.inf
    return encode(
        LaserScan(
            header=Header(T0 + i * 50_000_000, "laser", "r1"),
            angle_min=-1.0,
            angle_increment=2.0 / 89,
            range_min=0.1,
            range_max=8.0,
            ranges=r,
        )
    )


class Planner:
    """A fake task planner serving task/goal on the in-memory bus."""

    def __init__(self, bus: InMemoryBus) -> None:
        self.goals: list[TaskGoal] = []
        self.got = threading.Event()
        bus.serve(keys.task_goal("r1"), self.on_goal)

    def on_goal(self, key: str, payload: bytes | None):
        g = decode(payload, TaskGoal, key)
        self.goals.append(g)
        self.got.set()
        return TaskGoalReply(
            goal_id=g.goal_id, accepted=g.location != "nowhere", reason="unknown location nowhere"
        )


def _sender(bus: InMemoryBus):
    def send(robot, floor, location, pose):
        replies = bus.query(
            keys.task_goal(robot),
            TaskGoal(goal_id="g", floor_id=floor, location=location, pose=pose),
        )
        if not replies:
            return False, "no planner"
        r = decode(replies[0][1], TaskGoalReply)
        return r.accepted, r.reason

    return send


@pytest.fixture
def view():
    bus = InMemoryBus()
    v = LiveView(bus, port=0, send_goal=_sender(bus), building=load_building(GDC_BUILDING)).start()
    try:
        yield bus, v
    finally:
        v.close()


def _run(coro):
    return asyncio.run(asyncio.wait_for(coro, 60))


def test_client_subscribes_and_receives_scans_it_can_decode(view):
    bus, v = view

    async def main():
        async with FoxgloveClient(f"ws://127.0.0.1:{v.port}") as c:
            await c.pump(5.0, until=lambda g: g.server_info)
            assert c.got.server_info["op"] == "serverInfo"
            assert {"time", "clientPublish"} <= set(c.got.server_info["capabilities"])
            bus.publish(keys.scan("r1"), _scan(0))  # the first scan makes the channels
            await c.pump(15.0, until=lambda g: "/r1/scan" in g.topic_channels())
            await c.pump(0.5)
            assert v.channels.counts.get("/r1/scan", 0) == 0  # nobody listened: nothing built
            assert await c.subscribe(["/r1/scan"]) == ["/r1/scan"]
            await c.pump(0.3)
            for i in range(1, 11):
                bus.publish(keys.scan("r1"), _scan(i))
            await c.pump(15.0, until=lambda g: g.counts["/r1/scan"] >= 10)
            return c.got

    got = _run(main())
    assert got.counts["/r1/scan"] == 10
    ch = got.topic_channels()["/r1/scan"]
    assert ch["schemaName"] == "foxglove.LaserScan" and ch["encoding"] == "protobuf"
    schema = Schema(
        id=1, name=ch["schemaName"], encoding="protobuf", data=base64.b64decode(ch["schema"])
    )
    scan = DecoderFactory().decoder_for("protobuf", schema)(got.last["/r1/scan"])
    assert scan.frame_id == "r1/laser" and len(scan.ranges) == 90
    assert np.isnan(scan.ranges[0]) and scan.ranges[1] == pytest.approx(2.5)
    assert scan.timestamp.seconds * 10**9 + scan.timestamp.nanos == T0 + 10 * 50_000_000


def test_time_follows_the_sim_clock(view):
    bus, v = view

    async def main():
        async with FoxgloveClient(f"ws://127.0.0.1:{v.port}") as c:
            await c.pump(0.5)
            for k in range(5):
                bus.publish(keys.sim_clock(), Clock(header=Header(T0 + k * 20_000_000, "sim", "")))
            await c.pump(1.0)
            return c.got.times

    times = _run(main())
    assert (
        times and T0 <= times[-1] <= T0 + 80_000_000 + 100_000_000
    )  # the last clock + at most 0.1 s


def test_a_map_sent_before_the_client_subscribed_comes_latched(view):
    bus, v = view
    grid = OccupancyGrid(
        header=Header(T0, "2/map", ""),
        floor_id="2",
        resolution_m=0.5,
        origin=Pose2D(1.0, 2.0, 0.0),
        data=np.zeros((6, 8), np.int8),
        version=3,
    )
    bus.publish(keys.robot_map("r1"), grid)

    async def main():
        async with FoxgloveClient(f"ws://127.0.0.1:{v.port}") as c:
            await c.pump(15.0, until=lambda g: "/maps/2" in g.topic_channels())
            await c.pump(0.5)  # the server registers a channel just after advertising it
            await c.subscribe(["/maps/2"])
            await c.pump(15.0, until=lambda g: g.counts["/maps/2"] >= 1)
            return c.got

    got = _run(main())
    assert got.counts["/maps/2"] >= 1
    ch = got.topic_channels()["/maps/2"]
    schema = Schema(
        id=1, name=ch["schemaName"], encoding="protobuf", data=base64.b64decode(ch["schema"])
    )
    g = DecoderFactory().decoder_for("protobuf", schema)(got.last["/maps/2"])
    assert g.frame_id == "2/map" and g.column_count in (
        8,
        1800,
    )  # the last emitted: the log's or the building's


@pytest.mark.parametrize(
    ("goal", "accepted", "floor", "location", "text"),
    [
        ({"target": "3:414a"}, True, "3", "414a", "accepted"),
        (
            {
                "header": {"frame_id": "2/map"},
                "pose": {
                    "position": {"x": 1.5, "y": -2.0, "z": 0.0},
                    "orientation": {"x": 0, "y": 0, "z": 0.7071068, "w": 0.7071068},
                },
            },
            True,
            "2",
            "",
            "accepted",
        ),
        ({"target": "3:nowhere"}, False, "3", "nowhere", "rejected: unknown location nowhere"),
        ({"target": "9:414a"}, False, None, None, "floor '9' is not in the building"),
        ({"target": "414a"}, False, None, None, "write FLOOR:LOCATION"),
    ],
)
def test_goal_published_from_foxglove_reaches_the_planner(
    view, goal, accepted, floor, location, text
):
    bus, v = view
    planner = Planner(bus)

    async def main():
        async with FoxgloveClient(f"ws://127.0.0.1:{v.port}") as c:
            await c.pump(0.5)
            cid = await c.advertise("/r1/goal")
            await c.pump(0.3)
            await c.publish(cid, json.dumps(goal).encode())
            await c.pump(15.0, until=lambda g: g.statuses)
            return c.got.statuses

    statuses = _run(main())
    assert statuses and text in statuses[-1]["message"]
    assert statuses[-1]["level"] == (0 if accepted else 2)
    if floor is None:
        assert not planner.goals  # refused before asking the planner
        return
    g = planner.goals[-1]
    assert (g.floor_id, g.location) == (floor, location)
    if not location:
        assert (g.pose.x, g.pose.y) == (1.5, -2.0) and g.pose.yaw == pytest.approx(
            np.pi / 2, abs=1e-6
        )
