"""The task_planner node over InMemoryBus with a scripted nav: goals, status, help, bad input."""

from __future__ import annotations

import time

from services.task_planner.config import TaskPlannerConfig
from services.task_planner.node import TaskPlannerNode
from shared import codec, keys
from shared.building import load_building
from shared.bus import InMemoryBus
from shared.clock import ManualClock
from shared.msgs import (
    FloorState,
    HelpRequest,
    NavGoal,
    NavGoalReply,
    NavStatus,
    Pose2D,
    PoseEstimate,
    TaskCancel,
    TaskGoal,
    TaskGoalReply,
    TaskStatus,
)


def _wait(pred, timeout_s=2.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return False


def test_node_runs_a_goal_through_a_scripted_nav(tiny_building) -> None:
    net = InMemoryBus.Network()
    bus, peer = InMemoryBus(net), InMemoryBus(net)
    clock = ManualClock(10**9)
    node = TaskPlannerNode(bus, load_building(tiny_building), TaskPlannerConfig(), "r1", clock)
    goals: list[NavGoal] = []
    peer.serve(
        keys.nav_goal("r1"),
        lambda k, p: (
            goals.append(codec.decode(p, NavGoal)),
            NavGoalReply(goal_id=goals[-1].goal_id, accepted=True),
        )[1],
    )
    statuses: list[TaskStatus] = []
    helps: list[HelpRequest] = []
    peer.subscribe(
        keys.task_status("r1"), lambda k, p: statuses.append(codec.decode(p, TaskStatus))
    )
    peer.subscribe(keys.hri_request("r1"), lambda k, p: helps.append(codec.decode(p, HelpRequest)))
    node.activate()
    try:
        peer.publish(
            keys.nav_pose("r1"), PoseEstimate(floor_id="1", pose=Pose2D(2, 2, 0), converged=True)
        )
        peer.publish(keys.elevator_floor("r1"), FloorState(floor_id="1", confirmed=True))
        # bad goals: unknown floor is rejected with its reason; garbage is counted, not fatal
        ((k, data),) = peer.query(
            keys.task_goal("r1"), TaskGoal(goal_id="bad", floor_id="99", location="lobby")
        )
        r = codec.decode(data, TaskGoalReply)
        assert not r.accepted and "unknown floor" in r.reason
        assert peer.query(keys.task_goal("r1"), b"\x00garbage") == []
        assert node.node.stats.decode_errors[keys.task_goal("r1")] == 1
        ((k, data),) = peer.query(
            keys.task_goal("r1"), TaskGoal(goal_id="g1", floor_id="3", location="lobby")
        )
        assert codec.decode(data, TaskGoalReply).accepted
        assert _wait(lambda: len(goals) == 1)
        assert goals[0].floor_id == "1" and goals[0].mode == "normal"
        peer.publish(keys.nav_status("r1"), NavStatus(goal_id=goals[0].goal_id, state="succeeded"))
        clock.advance(0.1)
        node.tick()
        assert helps and helps[0].action == "call"
        assert (
            statuses[-1].state_path == ["wait_car", "wait_door"]
            and statuses[-1].outcome == "running"
        )
        ((k, data),) = peer.query(keys.task_cancel("r1"), TaskCancel(goal_id="g1"))
        assert codec.decode(data, TaskGoalReply).accepted
        assert statuses[-1].outcome == "canceled"
        assert not any(g.cancel for g in goals)  # nav had no goal of ours to cancel
    finally:
        node.close()


def test_a_restarted_node_resumes_the_mission_from_its_state_file(tiny_building, tmp_path) -> None:
    b = load_building(tiny_building)
    state = tmp_path / "state" / "task_planner_r1.json"
    net = InMemoryBus.Network()
    peer = InMemoryBus(net)
    goals: list[NavGoal] = []
    peer.serve(
        keys.nav_goal("r1"),
        lambda k, p: (
            goals.append(codec.decode(p, NavGoal)),
            NavGoalReply(goal_id=goals[-1].goal_id, accepted=True),
        )[1],
    )
    clock = ManualClock(10**9)
    first = TaskPlannerNode(InMemoryBus(net), b, TaskPlannerConfig(), "r1", clock, state_file=state)
    first.activate()
    peer.publish(
        keys.nav_pose("r1"), PoseEstimate(floor_id="1", pose=Pose2D(2, 2, 0), converged=True)
    )
    peer.publish(keys.elevator_floor("r1"), FloorState(floor_id="1", confirmed=True))
    ((k, data),) = peer.query(
        keys.task_goal("r1"), TaskGoal(goal_id="g1", floor_id="3", location="lobby")
    )
    assert codec.decode(data, TaskGoalReply).accepted
    assert _wait(lambda: len(goals) == 1) and state.exists()
    first.close()  # as if killed: the file stays
    clock.advance(2.0)
    second = TaskPlannerNode(
        InMemoryBus(net), b, TaskPlannerConfig(), "r1", clock, state_file=state
    )
    statuses: list[TaskStatus] = []
    peer.subscribe(
        keys.task_status("r1"), lambda k, p: statuses.append(codec.decode(p, TaskStatus))
    )
    second.activate()
    try:
        peer.publish(
            keys.nav_pose("r1"), PoseEstimate(floor_id="1", pose=Pose2D(2, 2, 0), converged=True)
        )
        peer.publish(keys.elevator_floor("r1"), FloorState(floor_id="1", confirmed=True))
        clock.advance(0.1)
        second.tick()
        assert statuses[-1].goal_id == "g1" and statuses[-1].state_path == [
            "go_to_elevator",
            "navigate_front",
        ]
        assert (
            _wait(lambda: len(goals) == 2) and goals[1].goal_id != goals[0].goal_id
        )  # sent again, a new id
        ((k, data),) = peer.query(keys.task_cancel("r1"), TaskCancel(goal_id="g1"))
        assert (
            codec.decode(data, TaskGoalReply).accepted and not state.exists()
        )  # ended: nothing to resume
    finally:
        second.close()


def test_a_broken_state_file_is_reported_and_put_aside(tiny_building, tmp_path) -> None:
    state = tmp_path / "task_planner_r1.json"
    state.write_text("{half a file")
    node = TaskPlannerNode(
        InMemoryBus(),
        load_building(tiny_building),
        TaskPlannerConfig(),
        "r1",
        ManualClock(1),
        state_file=state,
    )
    node.activate()
    try:
        assert node.node.stats.status == "degraded" and "not resumed" in node.node.stats.detail
        assert not state.exists() and node.planner.mission is None
    finally:
        node.close()


def test_claims_and_poses_of_robots_outside_the_deployment_are_ignored_and_counted(
    tiny_building,
) -> None:
    from shared.msgs import ElevatorClaim

    net = InMemoryBus.Network()
    bus, peer = InMemoryBus(net), InMemoryBus(net)
    b = load_building(tiny_building)
    cfg = TaskPlannerConfig(robots=("r1", "r2"))
    node = TaskPlannerNode(bus, b, cfg, "r1", ManualClock(10**9))
    node.activate()
    try:
        eid = next(iter(b.elevators))
        for who in ("r2", "ghost"):
            peer.publish(
                keys.elevator_claim(b.name, eid),
                ElevatorClaim(claimant=who, elevator_id=eid, expires_ns=10**12),
            )
        peer.publish(keys.nav_pose("ghost"), PoseEstimate(floor_id="1", pose=Pose2D(1, 1, 0)))
        assert set(node.planner.obs.other_claims) == {"r2"}  # a car held for nobody: not heard
        assert node.node.stats.dropped["unknown_robot"] == 2
    finally:
        node.close()
