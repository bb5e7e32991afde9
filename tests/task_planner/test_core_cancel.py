"""Canceling a mission in each phase: at once, or off the door line first onto the floor the
robot is on; a cancel names the mission it cancels."""

from __future__ import annotations

from shared.msgs import NavGoalReply
from tests.task_planner.conftest import Script


def test_cancel_in_each_phase_ends_safe(tiny_building) -> None:
    # go_to_elevator, wait_car, ride: cancel at once
    for setup in ("navigate_front", "wait_door", "riding"):
        s = Script(tiny_building)
        if setup == "navigate_front":
            s.submit("3", "lobby")
            s.tick()
        elif setup == "wait_door":
            s.to_waiting_for_door()
        else:
            s.to_riding()
        r = s.planner.cancel(s.now_ns)
        assert r.accepted and s.path() == ["canceled"], setup
        assert s.planner.status(s.now_ns).outcome == "canceled"


def test_cancel_on_the_door_line_moves_off_it_first(script: Script) -> None:
    script.to_entering()
    assert script.path() == ["enter", "entering"]
    r = script.planner.cancel(script.now_ns)
    assert r.accepted and r.reason == "canceling"
    assert script.path() == ["safe_stop"]
    script.tick()
    g = script.last_goal()
    assert g.mode == "exit_elevator" and g.floor_id == "1" and g.y < 8.0  # back in the hallway
    script.nav("succeeded")
    script.tick()
    assert script.path() == ["canceled"]


def test_cancel_while_exiting_finishes_leaving(script: Script) -> None:
    script.to_riding()
    script.floor("3", confirmed=True)
    script.door("open", 0.9)
    script.tick(0.1, 2)
    assert script.path() == ["go_to_destination", "exiting"]
    script.planner.cancel(script.now_ns)
    script.tick()
    g = script.last_goal()
    assert g.floor_id == "3" and g.mode == "exit_elevator"
    script.nav("succeeded")
    script.tick()
    assert script.path() == ["canceled"]


def test_cancel_while_exiting_after_a_refused_goal_leaves_onto_the_floor_it_is_on(
    script: Script,
) -> None:
    """bench faults seed 305: at floor 8 nav refused every exit goal (no path), and the
    demo's cancel then sent the robot to car A's front at the start floor, 3 (nav: "goal is on
    floor '3' but the robot is on floor '8'")."""
    script.to_riding()
    script.floor("3", confirmed=True)
    script.door("open", 0.9)
    script.tick(0.1, 2)
    assert script.path() == ["go_to_destination", "exiting"]
    script.planner.observe(
        NavGoalReply(goal_id=script.last_goal().goal_id, accepted=False, reason="no path")
    )
    script.tick()
    script.planner.cancel(script.now_ns)
    script.tick()
    g = script.last_goal()
    assert g.floor_id == "3" and g.mode == "exit_elevator"


def test_cancel_without_mission_is_refused(script: Script) -> None:
    r = script.planner.cancel(script.now_ns)
    assert not r.accepted and "no mission" in r.reason


def test_cancel_names_the_mission_it_cancels(script) -> None:
    script.to_waiting_for_door()
    r = script.planner.cancel(script.now_ns, "someone-elses")
    assert (
        not r.accepted
        and "'someone-elses' is not running" in r.reason
        and script.planner.outcome == "running"
    )
    assert script.planner.cancel(script.now_ns, "g1").accepted
