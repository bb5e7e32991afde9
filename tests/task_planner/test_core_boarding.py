"""The planner at the car, with scripted inputs: which car (a lobby of several), where to wait,
whether there is room and where to ride, and letting a car go."""

from __future__ import annotations

import math

import pytest

from services.task_planner.core_planner import PublishClaim
from shared.msgs import ElevatorClaim, HallLantern, Header, NavGoalReply
from tests.task_planner.conftest import Script


def test_full_car_waits_for_the_next(tiny_building) -> None:
    s = Script(tiny_building, boarding_policy="empty_only")
    s.to_letting_a_full_car_go()
    s.door("closed")
    s.tick()
    assert s.path() == ["wait_car", "wait_door"] and len(s.helps()) == 2
    s.door("open", 0.9)
    s.car(people=0)
    s.tick(0.5, 6)
    assert s.path() == ["enter", "entering"]


def test_all_lobby_cars_are_called_and_a_late_one_is_swapped_for_the_next(tiny_building) -> None:
    s = Script(tiny_building, call_all_cars=True, call_timeout_s=10.0)
    s.to_waiting_for_door()
    assert [(h.action, h.elevator_id) for h in s.helps()] == [("call", "A"), ("call", "B")]
    s.tick(1.0, 11)  # A does not come
    assert s.path() == ["go_to_elevator", "navigate_front"] and s.planner.mission.elevator.id == "B"
    g = s.last_goal()
    assert (
        abs(g.y - (8.0 - 1.1)) < 1e-6 and abs(g.x - 8.6) < 1.0
    )  # B's waiting pose, beside its door
    claims = [
        (a.claim.elevator_id, a.claim.action) for a in s.actions if isinstance(a, PublishClaim)
    ]
    assert claims[-2:] == [("A", "release"), ("B", "claim")]
    s.nav("succeeded")
    s.tick()
    assert s.path() == ["wait_car", "wait_door"] and s.planner.mission.recalls == 1
    s.door("open", 0.9, elevator="B")
    s.car(people=0, elevator="B")
    s.tick(0.5, 6)
    assert s.path() == ["enter", "entering"] and s.last_goal().elevator_id == "B"


def test_a_full_car_let_go_sends_the_robot_to_the_other_lobby_car(tiny_building) -> None:
    s = Script(tiny_building, boarding_policy="empty_only", call_all_cars=True)
    s.to_letting_a_full_car_go()
    s.door("closed")
    s.tick()
    assert s.path() == ["go_to_elevator", "navigate_front"] and s.planner.mission.elevator.id == "B"
    assert s.planner.mission.recalls == 0  # no timeout: the car came, full


def test_the_lobby_car_that_opens_first_is_taken(tiny_building) -> None:
    """Seed 108 of the default bench: the robot waited 60 s at car A, then walked to B as A
    arrived. The monitor reports every door in range: the robot goes to the first one open."""
    s = Script(tiny_building, call_all_cars=True)
    s.to_waiting_for_door()
    s.door("closed", elevator="A")
    s.door("open", 0.9, elevator="B")
    s.tick()
    assert s.path() == ["go_to_elevator", "navigate_front"] and s.planner.mission.elevator.id == "B"
    assert s.planner.mission.recalls == 0 and "B opened first" in s.planner.last_error
    s.nav("succeeded")
    s.tick()
    s.car(people=0, elevator="B")
    s.tick(0.5, 6)
    assert s.path() == ["enter", "entering"] and s.last_goal().elevator_id == "B"


def test_waiting_between_the_called_cars_and_not_for_one_another_robot_claimed(
    tiny_building,
) -> None:

    s = Script(tiny_building, call_all_cars=True)
    s.planner.observe(
        ElevatorClaim(elevator_id="B", claimant="r2", action="claim", expires_ns=10**15)
    )
    s.to_waiting_for_door()
    a, b = (s.building.elevators[e].stops["1"].center for e in ("A", "B"))
    wait = s.planner.car.waiting_pose(s.planner.mission)
    assert math.dist(wait[:2], b) < math.dist(
        (a[0], a[1] - 1.1), b
    )  # on A's side toward B: both doors in view
    s.door("open", 0.9, elevator="B")
    s.tick(0.5, 4)
    assert s.path() == ["wait_car", "wait_door"] and s.planner.mission.elevator.id == "A"


def test_one_car_lobby_is_called_once_and_waited_for(tiny_building) -> None:
    s = Script(tiny_building, call_all_cars=True, call_timeout_s=10.0)
    s.to_waiting_for_door(floor="2", location="lobby")  # only A serves floor 2
    s.tick(1.0, 11)
    assert [h.elevator_id for h in s.helps()] == ["A", "A"] and s.path() == [
        "wait_car",
        "wait_door",
    ]


def test_room_for_robot_policy_boards_a_car_with_space(tiny_building) -> None:
    s = Script(tiny_building, boarding_policy="room_for_robot")
    s.to_waiting_for_door()
    s.door("open", 0.9)
    s.car(people=1, free_m2=2.5)
    s.tick(0.5, 6)
    assert s.path() == ["enter", "entering"]


def test_room_for_robot_rides_beside_a_rider_not_onto_them(tiny_building) -> None:
    # car A on floor 1: door (4.0, 8.0)-(5.2, 8.0), 2.0 m wide, 1.8 m deep at +y;
    # car pose (4.6, 8.99)
    s = Script(tiny_building, boarding_policy="room_for_robot")
    s.to_waiting_for_door()
    s.door("open", 0.9)
    s.car(people=1, free_m2=2.5, riders_xy=[(4.5, 9.1)])  # someone in the middle, by the car pose
    s.tick(0.5, 6)
    assert s.path() == ["enter", "entering"]
    g = s.last_goal()
    assert (
        math.hypot(g.x - 4.5, g.y - 9.1) >= s.planner.config.spot_clearance_m
    )  # a spot clear of them ...
    assert (
        8.0 + 0.42 + 0.15 <= g.y <= 8.0 + 1.8 - 0.42 and abs(g.x - 4.6) <= 1.0 - 0.42
    )  # ... where the robot can turn
    assert math.isclose(g.yaw, -math.pi / 2, abs_tol=1e-6)  # facing the door
    s.pose(g.x, g.y, "1", yaw=g.yaw)
    s.nav("succeeded")
    s.tick()
    assert (
        s.path() == ["ride", "riding"] and s.last_goal() == g
    )  # rides there: not pushed to the car pose


def test_a_spot_nav_cannot_reach_is_swapped_for_the_next_clear_one(tiny_building) -> None:
    s = Script(tiny_building, boarding_policy="room_for_robot")
    s.to_waiting_for_door()
    s.door("open", 0.9)
    s.car(people=1, free_m2=2.5, riders_xy=[(4.6, 9.6)])  # someone at the back, on the centre line
    s.tick(0.5, 6)
    first = s.last_goal()
    assert (first.x, first.y) == pytest.approx(
        (4.6, 8.624)
    )  # the car pose (4.6, 8.99) is 0.61 m from them: the front row
    s.planner.observe(
        NavGoalReply(
            goal_id=first.goal_id, accepted=False, reason="no path: the goal is not connected"
        )
    )
    s.tick()
    assert s.path() == ["enter", "entering"]  # not backing out: another spot
    second = s.last_goal()
    assert (second.x, second.y) != (first.x, first.y)
    assert math.hypot(second.x - 4.6, second.y - 9.6) >= s.planner.config.spot_clearance_m


def test_a_rider_just_inside_the_door_means_no_room(tiny_building) -> None:
    s = Script(tiny_building, boarding_policy="room_for_robot")
    s.to_waiting_for_door()
    s.door("open", 0.9)
    s.car(people=1, free_m2=3.0, riders_xy=[(4.7, 8.5)])  # 0.5 m in, in front of the opening
    s.tick(0.5, 6)
    assert s.path() == ["wait_car", "wait_next"]


def test_room_for_robot_does_not_board_when_every_spot_is_taken(tiny_building) -> None:
    s = Script(tiny_building, boarding_policy="room_for_robot")
    s.to_waiting_for_door()
    s.door("open", 0.9)
    s.car(
        people=3, free_m2=2.0, riders_xy=[(4.1, 8.7), (5.1, 8.7), (4.6, 9.4)]
    )  # front corners and the back
    s.tick(0.5, 6)
    assert s.path() == ["wait_car", "wait_next"]  # free area alone would have said yes


def test_no_view_into_the_car_never_boards_blind(script: Script) -> None:
    script.to_waiting_for_door()
    script.door("open", 0.9)
    script.tick(0.5, 6)
    assert script.path() == ["wait_car", "wait_next"]


def test_no_way_into_the_car_lets_it_go_and_takes_the_next(tiny_building) -> None:
    s = Script(tiny_building, max_entry_attempts=2)
    s.to_entering()
    for _ in range(3):  # the car pose and two other spots: someone stands in the way
        s.planner.observe(
            NavGoalReply(
                goal_id=s.last_goal().goal_id, accepted=False, reason="no path: not connected"
            )
        )
        s.tick()
    assert s.path() == ["enter", "backing_out"]
    s.nav("succeeded")
    s.tick(0.5, 6)
    assert s.path() == ["wait_car", "wait_next"]  # not another try at this stop
    s.door("closed")
    s.tick()
    assert s.path() == ["wait_car", "wait_door"]  # calls again
    s.door("open", 0.9)
    s.car(people=0)
    s.tick(0.5, 6)
    assert (
        s.path() == ["enter", "entering"] and s.planner.outcome == "running"
    )  # the next car: boarding 2 of 2


def test_waiting_pose_faces_the_door_even_if_the_named_location_does_not(tiny_building) -> None:
    from services.task_planner.core_geometry import front_pose

    s = Script(tiny_building)
    e = s.building.elevators["A"]
    s.building.floors["1"].locations["elevator_A_front"] = (4.6, 6.8, -1.57)  # facing away
    x, y, yaw = front_pose(s.building, e, "1", 1.0)
    assert (x, y) == (4.6, 6.8) and math.isclose(yaw, math.pi / 2, abs_tol=1e-6)


def test_robot_waits_beside_the_door_not_in_the_way_out(tiny_building) -> None:
    s = Script(tiny_building)  # wait_side_m 0.8; door A on floor 1: (4.0, 8.0)-(5.2, 8.0)
    assert s.submit("3", "lobby").accepted
    s.tick()
    g = s.last_goal()
    assert math.isclose(g.y, 8.0 - 1.1, abs_tol=1e-6) and math.isclose(
        abs(g.x - 4.6), 0.8, abs_tol=1e-6
    )
    assert g.x < 4.6  # the side away from elevator B's door at x 8.6
    assert math.isclose(
        g.yaw, math.atan2(8.0 - g.y, 4.6 - g.x), abs_tol=1e-6
    )  # facing the door centre


def test_waiting_side_with_no_room_is_skipped_and_zero_means_on_the_axis(tiny_building) -> None:
    from services.task_planner.core_geometry import waiting_pose

    s = Script(tiny_building)
    e = s.building.elevators["A"]
    grid = s.building.load_map("1").grid
    grid[int(6.9 / 0.05), int(3.8 / 0.05)] = 100  # a bin on the preferred (west) side
    x, _, _ = waiting_pose(s.building, e, "1", 1.1, 0.8)
    assert math.isclose(x, 4.6 + 0.8, abs_tol=1e-6)
    x, y, yaw = waiting_pose(s.building, e, "1", 1.1, 0.0)
    assert (x, y) == (4.6, 6.9) and math.isclose(yaw, math.pi / 2, abs_tol=1e-6)


def _stop_at(s, floor: str) -> None:
    """Riding: the car stops at ``floor`` and opens there."""
    s.floor("", confirmed=False, moving=True)
    s.tick()
    s.floor(floor)
    s.door("open", 0.9)
    s.pose(4.6, 9.0, floor, yaw=-math.pi / 2)


def test_a_rider_behind_the_robot_gets_room_to_walk_out(tiny_building) -> None:
    s = Script(tiny_building)
    s.to_riding()
    _stop_at(s, "2")
    s.car(
        people=1, riders_xy=((4.5, 9.6),)
    )  # behind the robot, by the back wall: this is their floor
    s.tick(0.5, 4)
    assert s.path() == ["ride", "riding"]  # people get out on their own first
    s.tick(0.5, 6)
    assert s.path() == ["ride", "making_room"], s.planner.last_error
    g = s.last_goal()
    assert g.mode == "enter_elevator" and g.floor_id == "2"
    door_x = 4.6
    assert abs(g.x - door_x) > 0.4  # aside, out of the straight way from the back to the door
    s.pose(g.x, g.y, "2", yaw=g.yaw)
    s.nav("succeeded")
    s.tick()
    assert s.path() == ["ride", "riding"]
    s.tick(0.5, 8)
    assert s.path() == ["ride", "riding"]  # once per stop


def test_held_at_a_stop_for_long_the_robot_steps_out_and_calls_again(tiny_building) -> None:
    s = Script(tiny_building)
    s.to_riding()
    _stop_at(s, "2")
    s.car(
        people=2, riders_xy=((4.0, 9.5), (5.2, 9.5))
    )  # riders on both sides: nowhere better to stand
    presses = len([h for h in s.helps() if h.action == "press"])
    s.tick(1.0, 22)  # nobody may have pressed its floor: it asks again, once at this stop
    asked = [h for h in s.helps() if h.action == "press"][presses:]
    assert len(asked) == 1 and asked[0].floor_id == "2" and asked[0].target_floor == "3"
    s.tick(1.0, 22)  # longer than the car's nudging takes: it may still leave
    assert s.path() == ["ride", "riding"]
    assert len([h for h in s.helps() if h.action == "press"]) == presses + 1
    s.tick(1.0, 3)
    assert s.path() == ["ride", "stepping_out"], s.planner.last_error
    g = s.last_goal()
    assert (
        g.mode == "exit_elevator" and g.floor_id == "2" and g.y < 8.0
    )  # out into floor 2's hallway
    s.pose(g.x, g.y, "2")
    s.nav("succeeded")
    s.door("closed")
    s.tick()
    assert s.path()[0] == "wait_car" and s.planner.mission.start_floor == "2"
    call = s.helps()[-1]
    assert call.action == "call" and call.floor_id == "2" and call.direction == "up"


def test_the_door_closing_on_a_robot_stepping_out_has_it_ride_on(tiny_building) -> None:
    """bench faults seed 300: the robot began stepping out as the door closed; the car took it
    on to its target floor with the step-out goal (floor 2) still running, and there the exit
    came too late. A door that closes on a robot still inside ends the step out: it rides."""
    s = Script(tiny_building)
    s.to_riding()
    _stop_at(s, "2")
    s.car(people=2, riders_xy=((4.0, 9.5), (5.2, 9.5)))
    s.tick(1.0, 47)
    assert s.path() == ["ride", "stepping_out"], s.planner.last_error
    before = len(s.cancels())
    s.door("closed")  # the robot still stands inside, at (4.6, 9.0)
    s.tick()
    assert s.path() == ["ride", "riding"] and len(s.cancels()) == before + 1
    assert "the door closed before the robot was out" in s.planner.last_error


def test_the_robot_does_not_step_out_where_it_boarded(tiny_building) -> None:
    s = Script(tiny_building)
    s.to_riding()  # boarded at floor 1; the door stays open there (people boarding after it)
    s.door("open", 0.9)
    s.tick(1.0, 50)
    assert s.path()[0] == "ride" and s.path()[1] != "stepping_out"


@pytest.mark.parametrize(
    "shown, boards", [("down", False), ("up", True), ("none", True), ("unknown", True)]
)
def test_the_robot_boards_only_a_car_going_its_way(tiny_building, shown, boards) -> None:
    s = Script(tiny_building)  # the mission goes up: floor 1 -> 3
    s.to_waiting_for_door()
    s.planner.observe(
        HallLantern(
            header=Header(stamp_ns=s.now_ns), elevator_id="A", floor_id="1", direction=shown
        )
    )
    s.door("open", 0.9)
    s.car(people=0)
    s.tick(0.5, 6)
    assert (s.path() == ["enter", "entering"]) == boards, (shown, s.path(), s.planner.last_error)
    if not boards:
        assert (
            s.path() == ["wait_car", "wait_next"] and "going down, not up" in s.planner.last_error
        )
        assert s.planner.mission.wrong_way_cars == 1


def test_a_stale_lantern_reading_is_not_trusted(tiny_building) -> None:
    s = Script(tiny_building)
    s.to_waiting_for_door()
    s.planner.observe(
        HallLantern(
            header=Header(stamp_ns=s.now_ns), elevator_id="A", floor_id="1", direction="down"
        )
    )
    s.tick(1.0, 5)  # 5 s later the car has left and come back: the reading is old
    s.door("open", 0.9)
    s.car(people=0)
    s.tick(0.5, 6)
    assert s.path() == ["enter", "entering"]
