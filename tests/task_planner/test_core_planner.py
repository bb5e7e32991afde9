"""The mission statechart driven by scripted inputs: the happy path and every failure path."""

from __future__ import annotations

import math

import pytest

from services.task_planner.core_planner import PublishClaim, SendNavGoal
from shared.msgs import ElevatorClaim, NavGoalReply
from tests.task_planner.conftest import Script


def test_happy_path_through_all_five_phases(script: Script) -> None:
    script.to_riding()
    helps = script.helps()
    assert [h.action for h in helps] == ["call", "press"]
    assert helps[0].direction == "up" and helps[1].target_floor == "3"
    assert "press 3" in helps[1].text
    # the car passes floor 2 with the door closed, then opens at 3
    script.door("closed")
    script.floor("", confirmed=False, moving=True)
    script.tick(1.0, 5)
    assert script.path() == ["ride", "riding"]
    script.floor("3", confirmed=True)
    script.door("open", 0.9)
    script.tick(0.1, 2)
    assert script.path() == ["go_to_destination", "exiting"]  # doorway clear
    exit_goal = script.last_goal()
    assert exit_goal.mode == "exit_elevator" and exit_goal.floor_id == "3"
    script.nav("succeeded")
    script.pose(4.6, 6.9, "3", converged=True)
    script.tick()
    script.tick()
    assert script.path() == ["go_to_destination", "navigate"]
    final = script.last_goal()
    assert (final.floor_id, final.x, final.y) == ("3", 8.0, 2.0)
    script.nav("succeeded")
    script.tick()
    st = script.planner.status(script.now_ns)
    assert st.outcome == "succeeded" and st.rides == 1 and st.recalls == 0
    durations = script.planner.phase_durations_s()
    assert set(durations) == {"go_to_elevator", "wait_car", "enter", "ride", "go_to_destination"}
    assert durations["ride"] > 5.0
    claims = [a.claim.action for a in script.actions if isinstance(a, PublishClaim)]
    assert claims[0] == "claim" and claims[-1] == "release" and claims.count("release") == 1
    assert len(claims) > 3  # renewed while it waited and rode: a lease


def test_enter_goal_faces_the_door_and_ends_inside_the_car(script: Script) -> None:
    script.to_entering()
    g = script.last_goal()
    assert g.mode == "enter_elevator" and g.elevator_id == "A"
    assert g.y > 8.0  # beyond the door line (car lies at +y)
    assert math.isclose(g.yaw, -math.pi / 2, abs_tol=1e-6)  # facing the door, out of the car


def test_unknown_floor_and_location_are_rejected(script: Script) -> None:
    r = script.submit("9", "lobby")
    assert not r.accepted and "unknown floor '9'" in r.reason
    r = script.submit("3", "kitchen")
    assert not r.accepted and "unknown location 'kitchen'" in r.reason
    assert script.planner.outcome == "idle"


def test_floor_not_served_is_rejected(script: Script) -> None:
    script.planner.observe(
        __import__("shared.msgs", fromlist=["FloorState"]).FloorState(floor_id="2", confirmed=True)
    )
    r = script.planner.submit(
        __import__("shared.msgs", fromlist=["TaskGoal"]).TaskGoal(
            goal_id="x", floor_id="3", location="lobby"
        ),
        script.now_ns,
    )
    assert r.accepted  # elevator A serves 2 and 3
    assert script.planner.mission.start_floor == "2"


def test_same_floor_goal_skips_the_elevator(script: Script) -> None:
    assert script.submit("1", "office_101").accepted
    script.tick()
    assert script.path() == ["go_to_destination", "navigate"]
    script.nav("succeeded")
    script.tick()
    assert script.planner.outcome == "succeeded" and script.helps() == []


def test_second_goal_while_running_is_rejected(script: Script) -> None:
    script.to_waiting_for_door()
    r = script.submit("3", "lobby")
    assert not r.accepted and "running" in r.reason


def test_nearest_elevator_serving_both_floors_is_chosen(script: Script) -> None:
    script.pose(9.0, 6.0, "1")
    assert script.submit("3", "lobby").accepted
    script.tick()
    assert script.planner.mission.elevator.id == "B"
    s2 = Script(script.building.path)
    s2.pose(9.0, 6.0, "1")
    s2.planner.observe(
        ElevatorClaim(elevator_id="B", claimant="r2", action="claim", expires_ns=10**12)
    )
    assert s2.submit("3", "lobby").accepted
    assert s2.planner.mission.elevator.id == "A"  # B is claimed by another robot


def test_no_help_coming_recalls_then_fails(tiny_building) -> None:
    s = Script(tiny_building, call_timeout_s=10.0, max_recalls=2)
    s.to_waiting_for_door()
    s.tick(1.0, 11)
    assert len(s.helps()) == 2 and s.planner.mission.recalls == 1
    s.tick(1.0, 11)
    assert len(s.helps()) == 3 and s.planner.mission.recalls == 2
    s.tick(1.0, 11)
    st = s.planner.status(s.now_ns)
    assert st.outcome == "failed" and "no help coming" in st.last_error
    assert s.path() == ["failed"]


def test_people_come_out_first(script: Script) -> None:
    script.to_waiting_for_door()
    script.door("open", 0.9)
    script.car(people=2, exiting=True, free_m2=1.0)
    script.tick(0.5, 10)
    assert script.path() == ["wait_car", "let_out"]
    script.car(people=0, exiting=False)
    script.tick(0.5, 2)
    assert script.path() == ["enter", "entering"]


def test_door_closing_mid_entry_backs_out_and_calls_again(script: Script) -> None:
    script.to_entering()
    assert script.path() == ["enter", "entering"]
    script.pose(4.6, 7.85, "1")  # front edge in the doorway, centre still in the hallway
    script.door("closed")  # the door started closing
    script.tick()
    assert script.path() == ["enter", "backing_out"]
    assert script.cancels() and script.last_goal().mode == "exit_elevator"
    script.nav("succeeded")
    script.tick()
    assert script.path() == ["wait_car", "wait_door"]
    assert len(script.helps()) == 2


def test_refused_entries_give_up_after_the_boarding_budget(tiny_building) -> None:
    """nav refusing the car goal again and again (the door open) ends the mission after
    max_entry_attempts boardings instead of cycling until the mission timeout."""
    s = Script(tiny_building, max_entry_attempts=3)
    s.to_entering()
    for attempt in range(1, 4):
        assert s.path() == ["enter", "entering"] and s.planner.mission.boardings == attempt
        s.planner.observe(
            NavGoalReply(
                goal_id=s.last_goal().goal_id, accepted=False, reason="goal inside an obstacle"
            )
        )
        s.tick()
        assert s.path() == ["enter", "backing_out"]
        s.nav("succeeded")  # back at the front; the door is still open onto an empty car
        s.tick(0.5, 6)
    st = s.planner.status(s.now_ns)
    assert st.outcome == "failed" and "could not board elevator A in 3 tries" in st.last_error
    assert "inside an obstacle" in st.last_error


def test_stopping_short_in_the_light_curtain_moves_deeper_before_riding(script: Script) -> None:
    script.to_entering()
    first = script.last_goal()
    assert first.tolerance_m == script.planner.config.enter_tolerance_m
    script.pose(4.6, 8.3, "1")  # nav says reached, but the centre is only 0.3 m past the door line
    script.nav("succeeded")
    script.tick()
    assert script.path() == ["enter", "entering"]
    second = script.last_goal()
    assert second.goal_id != first.goal_id and (second.x, second.y) == (first.x, first.y)
    assert "moving deeper" in script.planner.last_error
    script.pose(4.6, 8.9, "1")
    script.nav("succeeded")
    script.tick()
    assert script.path() == ["ride", "request_floor"] or script.path() == ["ride", "riding"]
    assert script.planner.mission.boardings == 1


def test_entering_that_takes_too_long_backs_out(tiny_building) -> None:
    s = Script(tiny_building, enter_timeout_s=20.0)
    s.to_entering()
    s.pose(4.6, 8.0, "1")  # stuck on the door line, nav still trying
    s.nav("active")
    s.tick(1.0, 19)
    assert s.path() == ["enter", "entering"]
    s.tick(1.0, 3)  # 20 s after its last progress (reaching the door line)
    assert s.path() == ["enter", "backing_out"] and s.cancels()
    assert "no way into the car for 20 s" in s.planner.last_error
    assert s.last_goal().mode == "exit_elevator"  # on the door line: leaves through the door


def test_entering_slowly_but_getting_deeper_goes_on(tiny_building) -> None:
    s = Script(tiny_building, enter_timeout_s=20.0)
    s.to_entering()
    s.nav("active")
    for k in range(8):  # 0.15 m deeper every 10 s (a robot slowed down on a busy machine)
        s.pose(4.6, 7.6 + 0.15 * k, "1")
        s.tick(1.0, 10)
        assert s.path() == ["enter", "entering"], k
    s.tick(1.0, 21)  # then stuck: backs out
    assert s.path() == ["enter", "backing_out"]


def test_wrong_floor_stop_stays_in_the_car(script: Script) -> None:
    script.to_riding()
    script.floor("2", confirmed=True)
    script.door("open", 0.9)
    script.tick(0.5, 4)
    assert script.path() == ["ride", "riding"]
    assert "staying in" in script.planner.last_error
    assert script.planner.mission.wrong_floor_stops == 1
    script.door("closed")
    script.floor("", confirmed=False, moving=True)
    script.tick(1.0, 3)
    script.floor("3", confirmed=True)
    script.door("open", 0.9)
    script.tick()
    assert script.path()[0] == "go_to_destination"


def test_ride_timeout_asks_again_to_press(tiny_building) -> None:
    s = Script(tiny_building, ride_timeout_s=20.0)
    s.to_riding()
    s.tick(1.0, 21)
    assert [h.action for h in s.helps()] == ["call", "press", "press"]
    assert s.path() == ["ride", "riding"]


def test_door_closes_before_exit_asks_for_the_floor_again(script: Script) -> None:
    script.to_riding()
    script.floor("3", confirmed=True)
    script.door("open", 0.9)
    script.car(people=1, blocked=True)
    script.tick()
    assert script.path() == ["go_to_destination", "wait_clear"]
    script.door("closed")
    script.tick()
    assert script.path() == ["ride", "riding"]
    assert [h.action for h in script.helps()][-1] == "press"


def test_door_shutting_on_a_robot_still_in_the_car_cancels_the_exit_and_rides_on(
    script: Script,
) -> None:
    script.to_riding()
    script.floor("3", confirmed=True)
    script.door("open", 0.9)
    script.tick(0.1, 2)
    assert (
        script.path() == ["go_to_destination", "exiting"]
        and script.last_goal().mode == "exit_elevator"
    )
    script.nav("active")
    script.tick()
    n_cancels = len(script.cancels())
    script.door("closed")  # still well inside: nav would find no path through the shut door
    script.tick()
    assert script.path() == ["ride", "riding"] and len(script.cancels()) == n_cancels + 1
    assert "door closed before the robot was out" in script.planner.last_error
    assert [h.action for h in script.helps()][-1] == "press"


def test_the_exit_waits_for_nav_to_be_on_the_new_floor(script: Script) -> None:
    script.to_riding()
    script.floor(
        "3", confirmed=True, nav_follows=False
    )  # nav switches maps a moment after the monitor
    script.door("open", 0.9)
    script.tick(0.1, 3)
    assert script.path() == ["go_to_destination", "wait_clear"]
    p = script.planner.obs.pose
    script.pose(p.pose.x, p.pose.y, "3")
    script.tick(0.1, 2)
    assert script.path() == ["go_to_destination", "exiting"] and script.last_goal().floor_id == "3"


def test_no_way_out_in_front_of_the_door_tries_beside_it_before_riding_on(script: Script) -> None:
    script.to_riding()
    script.floor("3", confirmed=True)
    script.door("open", 0.9)
    script.tick(0.1, 2)
    front = script.last_goal()
    tried = [(front.x, front.y)]
    for _ in range(2):  # people waiting stand in front of the door: nav finds no path there
        script.nav("failed", "no path: the goal is not connected to the start through free space")
        script.tick(0.1, 3)
        assert (
            script.path() == ["go_to_destination", "exiting"] and script.last_goal().goal_id != ""
        ), "retry waits a moment"
        script.tick(0.5, 3)
        g = script.last_goal()
        assert g.mode == "exit_elevator" and g.floor_id == "3"
        tried.append((g.x, g.y))
    assert len(set(tried)) == 3  # the front pose, then beside the door on either side
    assert all(abs(math.dist(t, tried[0]) - 0.8) < 1e-6 for t in tried[1:])
    presses = [h.action for h in script.helps()].count("press")
    script.nav("failed", "no path")
    script.tick()
    assert [h.action for h in script.helps()].count(
        "press"
    ) == presses + 1  # no way out: back to riding


def test_a_named_front_location_too_close_to_turn_at_is_moved_out_for_the_exit(
    tiny_building,
) -> None:
    import yaml

    from services.task_planner.core_geometry import exit_poses, signed_door_distance
    from shared.building import load_building

    doc = yaml.safe_load(tiny_building.read_text())
    doc["floors"][2]["locations"]["elevator_A_front"] = [
        4.6,
        7.5,
        0.0,
    ]  # 0.5 m in front of A's door
    tiny_building.write_text(yaml.safe_dump(doc, sort_keys=False))
    b = load_building(tiny_building)
    e = b.elevators["A"]
    first = exit_poses(b, e, "3", 1.1, 0.8)[0]
    assert signed_door_distance(e.stops["3"], first[0], first[1]) == pytest.approx(-1.1)
    assert first[0] == pytest.approx(4.6) and first[2] == pytest.approx(
        math.pi / 2
    )  # facing the door


def test_door_closing_while_looking_for_a_way_out_rides_on(script: Script) -> None:
    script.to_riding()
    script.floor("3", confirmed=True)
    script.door("open", 0.9)
    script.tick(0.1, 2)
    script.nav("failed", "no path")
    script.tick()
    script.door("closed")
    script.tick(0.5, 4)
    assert script.path() == ["ride", "riding"]
    assert "door closed" in script.planner.status(script.now_ns).last_error
    script.door(
        "open", 0.9
    )  # the door opens again at the same stop: a second way out, not a second ride
    script.tick(0.5, 2)
    assert (
        script.path()[0] == "go_to_destination" and script.planner.status(script.now_ns).rides == 1
    )


def test_nav_failure_retries_later_then_fails(tiny_building) -> None:
    s = Script(tiny_building, nav_retries=2)
    assert s.submit("3", "lobby").accepted
    s.tick()
    for k in (
        1,
        2,
    ):  # the leg again 2 s x failures later, not at once (nav rejects again within a second)
        first = s.last_goal()
        s.nav("failed", "blocked")
        s.tick(0.1, int(20 * k) - 2)
        assert s.last_goal() == first and s.path() == ["go_to_elevator", "navigate_front"]
        s.tick(0.1, 3)
        assert s.last_goal() != first and s.last_goal().mode == "normal"
    s.nav("failed", "blocked")
    s.tick()
    st = s.planner.status(s.now_ns)
    assert st.outcome == "failed" and "blocked" in st.last_error and "3 tries" in st.last_error


def test_a_lapsed_goal_lease_resends_the_leg_at_once_counting_no_try(tiny_building) -> None:
    """nav dropped the goal because this planner's status was late (a stall): not the leg's
    fault, so the same goal goes again at once, under a new id, as often as it happens."""
    s = Script(tiny_building, nav_retries=1)
    assert s.submit("3", "lobby").accepted
    s.tick()
    for _ in range(4):
        first = s.last_goal()
        s.nav("canceled", "goal lease expired: no word of goal x from the task planner for 3 s")
        s.tick()
        again = s.last_goal()
        assert again.goal_id != first.goal_id
        assert (again.floor_id, again.x, again.y, again.mode) == (
            first.floor_id,
            first.x,
            first.y,
            first.mode,
        )
    assert s.path() == ["go_to_elevator", "navigate_front"]
    assert s.planner.mission.leg_failures == 0
    s.nav("canceled", "canceled by the operator")  # any other cancel is a failed try
    s.tick()
    assert s.planner.mission.leg_failures == 1


def test_nav_retries_count_per_leg(tiny_building) -> None:
    s = Script(tiny_building, nav_retries=1)
    assert s.submit("3", "lobby").accepted
    s.tick()
    s.nav("failed", "blocked")
    s.tick(0.1, 25)
    s.nav(
        "succeeded"
    )  # the front reached on the second try: the next leg starts with a fresh budget
    s.tick()
    assert s.path()[0] == "wait_car" and s.planner.mission.leg_failures == 0


def test_nav_rejection_counts_as_failure(script: Script) -> None:
    assert script.submit("3", "lobby").accepted
    script.tick()
    script.planner.observe(
        NavGoalReply(
            goal_id=script.last_goal().goal_id, accepted=False, reason="goal inside an obstacle"
        )
    )
    script.tick()
    assert "inside an obstacle" in script.planner.last_error
    assert script.planner.mission.nav_failures == 1


def test_restarted_nav_gets_the_goal_again(script: Script) -> None:
    assert script.submit("3", "lobby").accepted
    script.tick()
    sent = sum(isinstance(a, SendNavGoal) for a in script.actions)
    from shared.msgs import NavStatus

    script.planner.observe(
        NavStatus(goal_id="", state="waiting", reason="no map yet")
    )  # nav came back empty
    script.tick(1.0, 4)
    resent = [a for a in script.actions if isinstance(a, SendNavGoal)]
    assert len(resent) == sent + 1 and resent[-1].goal == resent[0].goal


def test_status_reports_path_phase_and_elapsed(script: Script) -> None:
    script.to_waiting_for_door()
    script.tick(1.0, 3)
    st = script.planner.status(script.now_ns)
    assert st.state_path == ["wait_car", "wait_door"] and st.phase == "wait_car"
    assert 3.0 <= st.elapsed_s <= 3.5 and st.elevator_id == "A" and st.floor_id == "1"


def test_door_closing_after_the_robot_passed_the_line_keeps_entering(script: Script) -> None:
    script.to_entering()
    script.pose(4.6, 8.2, "1")  # centre 0.2 m beyond the door line: the curtain holds the door
    script.door("closed")
    script.tick()
    assert script.path() == ["enter", "entering"]


def test_backing_out_blocked_by_a_closed_door_inside_the_car_rides(script: Script) -> None:
    script.to_entering()
    script.door("closed")
    script.tick()
    assert script.path() == ["enter", "backing_out"]
    script.pose(
        4.6, 9.0, "1", yaw=1.2
    )  # well inside the car, facing its back, when nav gives up on backing out
    script.nav("failed", "exit_elevator: the door is not open")
    script.tick()
    assert script.path() == ["ride", "riding"]
    assert script.helps()[-1].action == "press"
    turn = (
        script.last_goal()
    )  # GDC bench: riding facing the back wall, the lidar never saw the door open
    assert (
        turn.mode == "normal"
        and (turn.x, turn.y) == (4.6, 9.0)
        and math.isclose(turn.yaw, -math.pi / 2, abs_tol=0.05)
    )
    script.nav("succeeded")
    script.tick()
    assert script.path() == ["ride", "riding"]  # turned: still riding
    script.floor("3")
    script.pose(4.6, 9.0, "3", yaw=-math.pi / 2)
    script.door("open", 0.9)
    script.tick(0.5, 2)
    assert script.path()[0] == "go_to_destination"


def test_a_turn_to_face_the_door_cut_short_by_the_ride_is_tried_again_at_a_stop(
    script: Script,
) -> None:
    """Fleet run: the turn failed each time the floor changed under it, and the robot rode
    2 min facing the back wall (press again, turn, fail) with its target floor passing by."""
    script.to_entering()
    script.door("closed")
    script.tick()
    script.pose(4.6, 9.0, "1", yaw=1.2)  # inside, facing the car's back
    script.nav("failed", "exit_elevator: the door is not open")
    script.tick()
    assert script.path() == ["ride", "riding"]
    first = script.last_goal()
    script.floor("2", moving=True)
    script.nav("failed", "floor changed to '2' during the goal")
    script.tick(0.5, 6)
    assert script.last_goal() == first  # the car moves: no turn that would be cut short again
    script.floor("2", moving=False)  # a stop on the way
    script.tick(0.5, 2)
    turn = script.last_goal()
    assert turn != first and turn.floor_id == "2" and turn.mode == "normal"
    assert math.isclose(turn.yaw, -math.pi / 2, abs_tol=0.05)


def test_the_car_leaving_mid_entry_means_riding(script: Script) -> None:
    """Default bench: the door shut and the car left while the robot was still entering 0.7 m
    deep; it backed out at floor 5 (with floor 3's goal)."""
    script.to_entering()
    script.pose(4.6, 8.5, "1", yaw=math.pi / 2)  # 0.5 m past the door line
    script.floor("", confirmed=False, moving=True)
    script.tick()
    assert (
        script.path() == ["ride", "riding"] and script.cancels()[-1].reason == "the car is moving"
    )
    turn = (
        script.last_goal()
    )  # no back-out goal at another floor: it turns where it is to face the door
    assert (
        turn.mode == "normal"
        and (turn.x, turn.y) == (4.6, 8.5)
        and math.isclose(turn.yaw, -math.pi / 2, abs_tol=0.05)
    )


def test_the_door_shutting_on_a_robot_backing_out_inside_the_car_rides_at_once(
    tiny_building,
) -> None:
    """bench faults seed 314: entering stalled, the robot backed out from inside the car, the
    nudged door shut, and nav kept trying (recovery after recovery) while the car stood 100 s
    at the floor with nobody's call. The door shut with the robot inside: it rides."""
    s = Script(tiny_building, enter_timeout_s=20.0)
    s.to_entering()
    s.pose(4.6, 9.0, "1", yaw=-math.pi / 2)  # inside the car facing the door, stuck there
    s.nav("active")
    s.tick(1.0, 22)
    assert s.path() == ["enter", "backing_out"]
    before = len(s.cancels())
    s.nav("active")  # nav still backing out
    s.door("closed")
    s.tick()
    assert s.path() == ["ride", "riding"] and len(s.cancels()) == before + 1
    assert "the door closed with the robot in the car" in s.planner.last_error
    assert s.helps()[-1].action == "press"


def test_backing_out_blocked_in_the_hallway_calls_again(script: Script) -> None:
    script.to_entering()
    script.door("closed")
    script.tick()
    assert script.last_goal().mode == "normal"  # still in the hallway: an ordinary move back
    script.nav("failed", "blocked")
    script.tick()
    assert script.path() == ["wait_car", "wait_door"]
