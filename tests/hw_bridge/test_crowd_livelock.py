"""The crowd never livelocks a car: scripted reproductions of what held doors open for minutes
in the mission bench, each with a robot body parked where the mission left it.

The car is the generated building's (2.0 x 1.6 m behind a 1.0 m door) in the tiny two-floor
building of ``conftest.py``; nobody else is in the building.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from services.hw_bridge.core_people import Person
from services.hw_bridge.core_world import World

DT = 0.02


def _world(building, tmp_path, car_at: str = "1") -> World:
    doc = yaml.safe_load(building.read_text())
    doc["elevators"][0].update(
        car_depth_m=1.6,
        stops={"1": {"door": [[8.6, 9.9], [9.6, 9.9]]}, "2": {"door": [[7.6, 9.9], [8.6, 9.9]]}},
    )
    building.write_text(yaml.safe_dump(doc))
    sim = tmp_path / "alone.yaml"
    sim.write_text(
        "people: {per_floor: 0, elevator_fraction: 0.0}\n"
        "robot: {start: '1:far'}\ncamera: {enabled: false}\n"
        f"elevators: {{start_floor: '{car_at}'}}\n"
    )
    return World.from_files(building, sim)


def _park(
    w: World, floor_id: str, depth_m: float, lateral_m: float, facing_hall: bool = True
) -> None:
    """The robot body standing still at (depth, lateral) of the car frame of ``floor_id``."""
    stop = w.floors[floor_id].cars["lift"]
    st = w.robot_state("r1")
    st.floor_id = floor_id
    st.x, st.y = (float(v) for v in stop.frame.apply(np.array([depth_m, lateral_m])))
    st.yaw = stop.frame.yaw + (math.pi if facing_hall else 0.0)


def _person(pid: int, floor_id: str, xy=(0.0, 0.0), **kw) -> Person:
    return Person(
        pid, floor_id, float(xy[0]), float(xy[1]), 1.0, 1.7, (0, 0, 0), (0, 0, 0), (0, 0, 0), **kw
    )


def _door_open_spans(w: World, seconds: float, each=None) -> list[float]:
    """Step ``seconds``; the lengths of the spans the car's door was not fully closed at a floor."""
    spans, open_s = [], 0.0
    car = w.cars["lift"]
    for i in range(int(seconds / DT)):
        w.step(DT)
        if each:
            each(i * DT)
        if car.phase != "closed":
            open_s += DT
        elif open_s:
            spans.append(open_s)
            open_s = 0.0
    return spans + ([open_s] if open_s else [])


def test_a_rider_shut_in_at_its_floor_does_not_walk_out_and_back_in(tiny_building, tmp_path):
    """Mission demo of issue 15: the robot rode mid-car to floor 2, a rider in the front corner
    could not get past it and flipped between getting out and riding on every 8-17 s (its car
    call for the floor the car was leaving brought the car straight back)."""
    w = _world(tiny_building[0], tmp_path, car_at="1")
    _park(w, "1", 0.75, 0.0)
    rider = _person(1, "1", state="ride", elevator="lift", dest_floor="2", car_xy=(0.45, 0.7))
    w.crowd.people.append(rider)
    w.press_car("lift", "2")
    car = w.cars["lift"]
    states, floors_seen = [], []

    def watch(t_s: float) -> None:
        if car.at_floor == "2" and "exit" in states and not floors_seen.count("1"):
            w.press_hall("lift", "1", 1)  # someone downstairs: the car has to go back to floor 1
        if not states or states[-1] != rider.state:
            states.append(rider.state)
        if car.at_floor and (not floors_seen or floors_seen[-1] != car.at_floor):
            floors_seen.append(car.at_floor)

    spans = _door_open_spans(w, 150.0, watch)
    tries = sum(1 for a, b in zip(states, states[1:], strict=False) if (a, b) == ("ride", "exit"))
    assert floors_seen[:2] == ["2", "1"], (
        floors_seen,
        states,
    )  # the car did leave floor 2 again ...
    assert tries <= 2, states  # ... after one try to get out there (not one every 15 s) ...
    assert max(spans) <= 35.0, spans  # ... and no door stood open for long


def test_two_riders_in_the_front_corners_behind_a_robot_mid_car_do_not_hold_the_door(
    tiny_building, tmp_path
):
    """Mission bench seeds 107/108: the robot 0.75 m deep in the middle of the car, two riders in
    the front corners with this floor as destination; the door stood open for minutes."""
    w = _world(tiny_building[0], tmp_path, car_at="1")
    _park(w, "1", 0.75, 0.0)
    riders = [
        _person(i + 1, "1", state="ride", elevator="lift", dest_floor="2", car_xy=(0.45, lat))
        for i, lat in enumerate((0.7, -0.7))
    ]
    w.crowd.people.extend(riders)
    w.press_car("lift", "2")
    spans = _door_open_spans(w, 90.0)
    assert spans and max(spans) <= 35.0, spans  # the door closed again soon ...
    assert all(
        p.state in ("ride", "walk", "pause") for p in riders
    )  # ... and nobody is left half way out


@pytest.mark.parametrize("state", ["wait_car", "board"])
def test_nobody_is_left_standing_in_the_doorway_while_the_car_is_away(
    tiny_building, tmp_path, state
):
    """A waiting person on the door line, or a boarder who missed the car, stood there (holding the
    door when it came back and blocking the robot's way in) instead of stepping back to wait."""
    w = _world(tiny_building[0], tmp_path, car_at="2")
    stop = w.floors["1"].cars["lift"]
    into_car = stop.hall_point(-0.6, 0.0) if state == "board" else None
    p = _person(
        1,
        "1",
        stop.hall_point(0.05, 0.1),
        state=state,
        elevator="lift",
        dest_floor="2",
        target=into_car,
    )
    w.crowd.people.append(p)
    for _ in range(int(3 / DT)):  # (the car it calls is back and open after about 6 s)
        w.step(DT)
    assert w.cars["lift"].door_opening_at("1") == 0.0
    d, lat = stop.to_car(p.x, p.y)
    assert p.state == "wait_car"
    assert d < -0.6 or abs(lat) > stop.door.width_m / 2 + 0.3, (
        d,
        lat,
    )  # off the door line, in the hall


def test_a_boarder_in_a_front_corner_when_the_door_closes_rides_with_the_car(
    tiny_building, tmp_path
):
    """A boarder inside the car but short of its spot when the door closed was left behind in the
    empty shaft when the car left, and could not get back out through the closed door."""
    w = _world(tiny_building[0], tmp_path, car_at="1")
    _park(w, "1", 1.1, 0.0)  # the robot deep in the middle: the boarder stops in the front corner
    stop = w.floors["1"].cars["lift"]
    w.press_hall("lift", "1", 1)
    for _ in range(int(4 / DT)):
        w.step(DT)
    p = _person(
        1,
        "1",
        stop.frame.apply(np.array([0.4, 0.7])),
        state="board",
        elevator="lift",
        dest_floor="2",
        target=tuple(stop.frame.apply(np.array([1.3, 0.7]))),
        best_to_go_m=math.inf,
    )
    w.crowd.people.append(p)
    w.press_car("lift", "2")
    away = []
    for _ in range(int(60 / DT)):
        w.step(DT)
        if w.cars["lift"].at_floor != "1" and p.floor_id == "1" and p.state != "ride":
            away.append(stop.contains(p.x, p.y))
    assert not any(away), "a person stood in the car's place on floor 1 while the car was away"
    assert p.state in ("ride", "exit", "walk", "pause") and (p.state == "ride" or p.floor_id == "2")


def test_a_bystander_in_the_doorway_steps_back_and_the_door_closes(tiny_building, tmp_path):
    """Someone standing about in the light curtain held the door open for ever."""
    w = _world(tiny_building[0], tmp_path, car_at="1")
    stop = w.floors["1"].cars["lift"]
    w.crowd.people.append(_person(1, "1", stop.hall_point(0.1, 0.0), state="pause", timer_s=1e9))
    w.press_hall("lift", "1", 1)
    spans = _door_open_spans(w, 60.0)
    assert spans and spans[0] <= 25.0 + 12.0, spans  # at the latest nudged shut after 25 s
    assert w.truth_elevator("lift").door_opening == 0.0


def test_nudging_closes_a_door_held_open_for_ever(tiny_building, tmp_path):
    """A robot creeping up to the door keeps its approach sensor holding the door: after
    ``nudge_after_s`` the controller closes it slowly with the buzzer on, shown on the truth."""
    w = _world(tiny_building[0], tmp_path, car_at="1")
    _park(w, "1", -1.45, 0.8, facing_hall=False)
    w.press_hall("lift", "1", 1)
    w.set_cmd_vel("r1", 0.03, 0.0)  # 1.05 m in 35 s: still in front of the door
    truth = []
    spans = _door_open_spans(w, 35.0, lambda t: truth.append(w.truth_elevator("lift")))
    nudge_after_s = w.cfg.elevators.nudge_after_s
    assert spans and nudge_after_s <= spans[0] <= nudge_after_s + 8.0, (
        spans
    )  # held until nudged, then closed
    nudging = [t for t in truth if t.nudging]
    assert nudging and nudging[0].door_held_s == pytest.approx(nudge_after_s, abs=0.1)
    closing_s = len(nudging) * DT  # closes slowly: the nudging door's time, not the normal 2-3 s
    assert closing_s == pytest.approx(w.cfg.elevators.nudge_door_time_s, abs=0.2)
    assert truth[-1].door_opening == 0.0 and not truth[-1].nudging


def test_nudging_and_stall_settings_are_checked(tmp_path):
    from services.hw_bridge.sim_config import load_sim_config
    from shared.config import ConfigError

    for text, field in (
        ("elevators: {nudge_after_s: 3.0}", "nudge_after_s"),
        ("elevators: {nudge_door_time_s: 1.0}", "nudge_door_time_s"),
        ("people: {stall_s: 0}", "stall_s"),
    ):
        path = tmp_path / "sim.yaml"
        path.write_text(text + "\n")
        with pytest.raises(ConfigError, match=field):
            load_sim_config(path)


@pytest.mark.parametrize("seed", range(6))
def test_a_rider_beside_a_robot_lets_it_out_first(tiny_building, tmp_path, seed):
    """Mission bench (seed 1, floor 6): a rider beside the robot 0.6 m deep, both getting out
    there, in each other's way through the 1 m door; the rider stalled against the robot and
    rode on, and the robot, hemmed in, did not get out either, three stops running. The rider
    steps back: the robot's way to the door is free, and the rider leaves once it has."""
    w = _world(tiny_building[0], tmp_path, car_at="1")
    w.rng = np.random.default_rng(seed)
    _park(w, "1", 0.6, 0.3)
    rider = _person(1, "1", state="ride", elevator="lift", dest_floor="1", car_xy=(0.6, -0.35))
    w.crowd.people.append(rider)
    w.press_car("lift", "1")  # the door opens at the rider's floor
    stop = w.floors["1"].cars["lift"]
    for _ in range(int(12 / DT)):
        w.step(DT)
    assert not w.crowd.counts["ride_given_up"]  # out past the robot, or standing back for it
    if rider.making_way:
        d, lat = stop.to_car(rider.x, rider.y)
        assert d > 0.9 and lat < -0.4  # back and aside, off the robot's way to the door
    _park(w, "1", -1.5, 0.8)  # the robot is out in the hall
    for _ in range(int(8 / DT)):
        w.step(DT)
    assert rider.state != "exit" and rider.floor_id == "1" and not rider.elevator, rider.state


@pytest.mark.parametrize("seed", range(4))
def test_a_walker_goes_round_a_robot_parked_in_front_of_the_door(tiny_building, tmp_path, seed):
    """bench crowd, robot parked 1 m in front of car A's door: walkers along the door's wall
    passed between the robot and the wall, were pressed into the door's recess by the robot's
    repulsion and stood there (the full step was refused) for minutes, holding the door open
    whenever the car came. Now a route keeps out of a robot's disc where it can, and a step into
    a wall or a closed door keeps its part along it."""
    w = _world(tiny_building[0], tmp_path, car_at="2")
    _park(w, "1", -1.0, 0.0, facing_hall=False)
    stop = w.floors["1"].cars["lift"]
    rng = np.random.default_rng(seed)
    lat0 = float(rng.uniform(2.0, 4.0))
    start = stop.hall_point(0.4 + float(rng.uniform(0, 0.3)), lat0)
    goal = stop.hall_point(0.4 + float(rng.uniform(0, 0.3)), -lat0)
    p = _person(1, "1", start)
    w.crowd.people.append(p)
    w.step(DT)
    w.step(DT)  # (the crowd, stepped every other physics step, has seen the robot)
    assert w.crowd.walk_to(p, goal)
    at_door_s = 0.0
    for _ in range(int(30 / DT)):
        w.step(DT)
        at_door_s += DT * (abs(stop.to_car(p.x, p.y)[0]) < 0.15)
        if p.state != "walk":
            break
    assert p.state == "pause" and math.dist((p.x, p.y), goal) < 1.0, (p.state, p.x, p.y)
    assert at_door_s < 2.0
