"""nav node over InMemoryBus on the real GDC floor 3 map: waits without a map, rejects goals on
another floor, off the map or in an obstacle (with reasons), elevator modes need an open door,
accepts a good goal (path, status, cmd_vel), cancels, and survives bad payloads."""

from __future__ import annotations

import numpy as np
import pytest

from services.nav.config import NavConfig
from services.nav.node import NavNode
from shared import keys
from shared.bus import InMemoryBus
from shared.clock import ManualClock
from shared.codec import decode
from shared.msgs import (
    DoorState,
    NavGoal,
    NavGoalReply,
    NavStatus,
    Odometry,
    Path,
    PoseEstimate,
    Twist,
)
from shared.msgs.base import Pose2D

R = "r1"


def make(gdc, with_map=True, located=True):
    b, grid = gdc
    net = InMemoryBus.Network()
    bus, peer = InMemoryBus(net), InMemoryBus(net)
    clock = ManualClock(1_000_000_000)
    node = NavNode(bus, NavConfig(), R, b, clock)
    node.activate()
    peer.publish(keys.odom(R), Odometry(pose=Pose2D(0.0, 0.0, 0.0)))
    if located:
        x, y, yaw = b.floor("3").locations["200"]
        peer.publish(
            keys.nav_initial_pose(R),
            PoseEstimate(
                floor_id="3",
                pose=Pose2D(x, y, yaw),
                covariance=list(np.diag([0.01, 0.01, 0.003]).ravel()),
            ),
        )
    if with_map:
        peer.publish(keys.robot_map(R), grid)
    node.step()
    return node, peer, clock


def ask(peer, goal: NavGoal) -> NavGoalReply:
    replies = peer.query(keys.nav_goal(R), goal)
    assert len(replies) == 1
    return decode(replies[0][1], NavGoalReply)


def last(bus, key, typ):
    msgs = [decode(p, typ) for k, p in bus.published if k == key]
    return msgs[-1] if msgs else None


def test_waits_without_a_map_and_says_so(gdc):
    node, peer, _ = make(gdc, with_map=False)
    st = last(node.node.bus, keys.nav_status(R), NavStatus)
    assert st.state == "waiting" and "map" in st.reason
    rep = ask(peer, NavGoal(goal_id="a", floor_id="3", x=-1.05, y=-12.3))
    assert not rep.accepted and "no map" in rep.reason
    tw = last(node.node.bus, keys.cmd_vel(R), Twist)
    assert tw.linear_mps == 0.0 and tw.angular_rps == 0.0


def test_map_found_by_query_at_start(gdc):
    b, grid = gdc
    net = InMemoryBus.Network()
    bus, mux = InMemoryBus(net), InMemoryBus(net)
    mux.serve(keys.robot_map(R), lambda k, p: grid)
    node = NavNode(bus, NavConfig(initial_floor="3", initial_location="200"), R, b, ManualClock(1))
    node.activate()
    node.step()
    assert node.ctrl.floor_id == "3" and node.ctrl.localized
    est = last(bus, keys.nav_pose(R), PoseEstimate)
    assert est.floor_id == "3" and abs(est.pose.x + 5.45) < 0.5


@pytest.mark.parametrize(
    "goal, reason",
    [
        (
            NavGoal(goal_id="f", floor_id="2", x=4.05, y=-5.15),
            "on floor '2' but the robot is on floor '3'",
        ),
        (NavGoal(goal_id="o", floor_id="3", x=500.0, y=0.0), "off the map"),
        (
            NavGoal(goal_id="w", floor_id="3", x=-5.45, y=-5.63),
            "inside an obstacle",
        ),  # the corridor wall
        (NavGoal(goal_id="u", floor_id="3", x=-59.0, y=-22.0), "unmapped"),
        (
            NavGoal(goal_id="e", floor_id="3", x=-4.775, y=-2.15, mode="enter_elevator"),
            "door of elevator 'east' is not open",
        ),
        (
            NavGoal(goal_id="t", floor_id="3", x=-5.45, y=-4.75, tolerance_m=0.0),
            "tolerances positive",
        ),
    ],
)
def test_bad_goals_are_rejected_with_their_reason(gdc, goal, reason):
    node, peer, _ = make(gdc)
    rep = ask(peer, goal)
    assert not rep.accepted and reason in rep.reason
    assert node.ctrl.state == "idle"


def test_not_localized_goal_rejected(gdc):
    node, peer, _ = make(gdc, located=False)
    rep = ask(peer, NavGoal(goal_id="a", floor_id="3", x=-1.05, y=-12.3))
    assert not rep.accepted and "not localized" in rep.reason
    assert last(node.node.bus, keys.nav_status(R), NavStatus).state == "waiting"


def test_good_goal_accepted_path_status_and_commands_then_cancel(gdc):
    node, peer, clock = make(gdc)
    rep = ask(peer, NavGoal(goal_id="g", floor_id="3", x=-1.05, y=-12.3, yaw=0.1))
    assert rep.accepted, rep.reason
    assert rep.header.stamp_ns == clock.now_ns() and rep.header.robot == R  # nav's (sim) clock
    path = last(node.node.bus, keys.nav_path(R), Path)
    assert path.goal_id == "g" and path.floor_id == "3" and len(path.poses) > 50
    assert np.allclose(path.poses[-1, :2], (-1.05, -12.3))
    n_before = sum(1 for k, _ in node.node.bus.published if k == keys.cmd_vel(R))
    for _ in range(5):
        clock.advance(0.1)
        node.step()
    assert (
        sum(1 for k, _ in node.node.bus.published if k == keys.cmd_vel(R)) == n_before + 5
    )  # every cycle while active
    st = last(node.node.bus, keys.nav_status(R), NavStatus)
    assert st.state == "active" and st.goal_id == "g" and st.distance_remaining_m > 10
    rep = ask(peer, NavGoal(goal_id="g", cancel=True))
    assert rep.accepted
    node.step()
    assert last(node.node.bus, keys.nav_status(R), NavStatus).state == "canceled"
    tw = last(node.node.bus, keys.cmd_vel(R), Twist)
    assert tw.linear_mps == 0.0 and tw.angular_rps == 0.0


def test_enter_elevator_needs_the_open_door_and_ends_facing_it(gdc):
    node, peer, _ = make(gdc)
    peer.publish(keys.elevator_door(R), DoorState(elevator_id="east", floor_id="3", state="open"))
    rep = ask(peer, NavGoal(goal_id="in", floor_id="3", x=-4.775, y=-2.15, mode="enter_elevator"))
    assert rep.accepted, rep.reason
    g = node.ctrl.goal
    assert g.elevator_id == "east" and g.yaw == pytest.approx(
        -np.pi / 2
    )  # the car lies +y of its door: face -y
    assert node.ctrl.plan.poses[-1, 1] > -3.15  # the path crosses the door line
    peer.publish(keys.elevator_door(R), DoorState(elevator_id="east", floor_id="3", state="closed"))
    rep = ask(peer, NavGoal(goal_id="in2", floor_id="3", x=-4.775, y=-2.15, mode="enter_elevator"))
    assert not rep.accepted and "not open" in rep.reason


def test_bad_payloads_are_counted_not_fatal(gdc):
    node, peer, _ = make(gdc)
    peer.publish(keys.scan(R), b"\x00garbage")
    assert peer.query(keys.nav_goal(R), b"\x93junk") == []
    node.step()
    errs = node.node.stats.decode_errors
    assert errs[keys.scan(R)] == 1 and errs[keys.nav_goal(R)] == 1
    assert node.ctrl.state == "idle"
