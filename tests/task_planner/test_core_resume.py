"""A mission that survives a planner restart: the snapshot round trip, and where a restarted
planner re-enters the mission from what it observes (core_resume)."""

from __future__ import annotations

import json
import math

import pytest

from services.task_planner.config import TaskPlannerConfig
from services.task_planner.core_planner import PublishClaim, SendNavGoal, TaskPlanner
from services.task_planner.core_resume import ResumeError
from shared.msgs import FloorState
from tests.task_planner.conftest import Script


def _restart(s: Script) -> tuple[Script, dict]:
    """A new planner (as supervisord starts one) given the old one's snapshot, through JSON."""
    snap = json.loads(json.dumps(s.planner.snapshot()))
    fresh = Script.__new__(Script)
    fresh.building, fresh.now_ns, fresh.actions = s.building, s.now_ns + int(3e9), []
    fresh.planner = TaskPlanner(s.building, TaskPlannerConfig(), "r1")
    fresh.planner.resume(snap, fresh.now_ns)
    return fresh, snap


def test_snapshot_round_trip_keeps_goal_car_counters_and_sequence(script: Script) -> None:
    script.to_riding()
    script.planner.mission.recalls = 2
    new, snap = _restart(script)
    m, old = new.planner.mission, script.planner.mission
    assert snap["state_path"] == ["ride", "riding"]
    assert (m.goal, m.target_floor, m.start_floor, m.elevator.id) == (
        old.goal,
        "3",
        "1",
        old.elevator.id,
    )
    assert (m.recalls, m.boardings, m.accepted_ns, m.target_pose) == (
        2,
        old.boardings,
        old.accepted_ns,
        old.target_pose,
    )
    assert new.planner._nav_seq == script.planner._nav_seq and new.planner.outcome == "running"


def test_resumes_riding_and_renews_the_claim_once_the_robot_is_observed(script: Script) -> None:
    script.to_riding()
    new, _ = _restart(script)
    new.tick()
    assert new.path() == ["idle"]  # no pose and floor observed yet: waiting
    new.pose(4.6, 9.0, "1", yaw=-math.pi / 2)
    new.planner.observe(FloorState(floor_id="1", level=1, confirmed=True))
    out = new.tick()
    assert new.path() == ["ride", "riding"]
    assert [a.claim.action for a in out if isinstance(a, PublishClaim)] == ["claim"]
    assert (
        "resumed after a planner restart in ride/riding"
        in new.planner.status(new.now_ns).last_error
    )
    st = new.planner.status(new.now_ns)
    assert st.goal_id == "g1" and st.elapsed_s > 3.0  # the mission's clock goes on


@pytest.mark.parametrize(
    "where, pose, moving, expect",
    [
        ("hallway", (4.6, 7.0), False, ["wait_car", "wait_door"]),  # backed out: call again
        ("door line", (4.6, 8.2), False, ["enter", "entering"]),  # on the line: go on in
        ("in the car, moving", (4.6, 8.2), True, ["ride", "riding"]),
    ],
)
def test_a_planner_killed_while_entering_re_enters_by_where_the_robot_is(
    script, where, pose, moving, expect
) -> None:
    script.to_entering()
    assert script.path() == ["enter", "entering"]
    new, _ = _restart(script)
    new.pose(*pose, "1", yaw=math.pi / 2)
    new.planner.observe(FloorState(floor_id="1", level=1, confirmed=not moving, moving=moving))
    new.tick()
    new.tick()
    assert new.path() == expect, where
    if expect == ["enter", "entering"]:
        assert isinstance(new.actions[-1], SendNavGoal) or any(
            isinstance(a, SendNavGoal) for a in new.actions
        )
        assert new.last_goal().mode == "enter_elevator"


def test_on_the_wrong_floor_out_of_any_car_the_mission_fails_with_the_reason(
    script: Script,
) -> None:
    script.to_riding()
    script.floor("3")
    script.door("open", 0.9)
    script.tick()
    assert script.path()[0] == "go_to_destination"
    new, _ = _restart(script)
    new.pose(2.0, 2.0, "2")  # somewhere on floor 2, far from the car
    new.planner.observe(FloorState(floor_id="2", level=2, confirmed=True))
    new.tick()
    st = new.planner.status(new.now_ns)
    assert st.outcome == "failed" and "on floor 2, not 3, and in no car" in st.last_error


def test_no_observation_for_long_fails_the_resume(script: Script) -> None:
    script.to_waiting_for_door()
    new, _ = _restart(script)
    new.planner.obs.pose = None
    new.planner.obs.floor = None
    new.tick(1.0, 16)
    st = new.planner.status(new.now_ns)
    assert st.outcome == "failed" and "floor is not known" in st.last_error


def test_a_foreign_or_broken_snapshot_is_refused(script: Script) -> None:
    script.to_waiting_for_door()
    snap = script.planner.snapshot()
    p = TaskPlanner(script.building, TaskPlannerConfig(), "r2")
    with pytest.raises(ResumeError, match="robot 'r1'"):
        p.resume(snap, 0)
    broken = {**snap, "mission": {**snap["mission"], "elevator_id": "Z"}}
    with pytest.raises(ResumeError, match="elevator 'Z'"):
        TaskPlanner(script.building, TaskPlannerConfig(), "r1").resume(broken, 0)
    with pytest.raises(ResumeError, match="broken"):
        TaskPlanner(script.building, TaskPlannerConfig(), "r1").resume({**snap, "mission": {}}, 0)


def test_finished_missions_leave_no_snapshot_and_goals_carry_the_lease(script: Script) -> None:
    script.to_waiting_for_door()
    assert script.last_goal().lease_s == TaskPlannerConfig().goal_lease_s > 0
    assert (
        script.planner.status(script.now_ns).nav_goal_id == ""
    )  # the front was reached: no goal out
    script.planner.cancel(script.now_ns)
    script.tick()
    assert script.planner.snapshot() is None
