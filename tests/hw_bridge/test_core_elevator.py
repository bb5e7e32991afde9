"""Elevator car: motion limits, doors, and selective collective control."""

from __future__ import annotations

import numpy as np
import pytest

from services.hw_bridge.core_elevator import SAME_STOP_S, Car

DT = 0.02


def make_car(n_floors: int = 10, storey_m: float = 4.0) -> Car:
    heights = {str(i): i * storey_m for i in range(n_floors)}
    return Car.create(
        "east",
        heights,
        speed_mps=1.5,
        accel_mps2=1.0,
        door_time_s=2.5,
        dwell_s=3.0,
        start_floor="0",
    )


def run(car: Car, seconds: float, t0: float = 0.0, check=None) -> float:
    t = t0
    prev_v = car.v
    for _ in range(int(seconds / DT)):
        car.step(DT, t)
        t += DT
        assert not (car.moving and car.door > 0), "car moved with its door open"
        assert abs(car.v) <= car.speed_mps + 1e-9
        levelled = not car.moving and car.v == 0.0  # the final levelling snap is at most 0.1 m/s
        assert abs(car.v - prev_v) <= (0.1 if levelled else car.accel_mps2 * DT + 1e-9)
        prev_v = car.v
        if check:
            check(car, t)
    return t


def test_single_ride_speed_profile_and_door_timing():
    car = make_car()
    car.press_car("5")
    log = []
    run(car, 40.0, check=lambda c, t: log.append((t, c.z, c.v, c.door, c.phase)))
    zs = np.array([r[1] for r in log])
    vs = np.array([r[2] for r in log])
    assert zs[-1] == pytest.approx(20.0)
    assert vs.max() == pytest.approx(1.5, abs=0.02)  # reaches rated speed on a 20 m run
    t_arrive = next(t for t, z, v, d, p in log if p == "opening")
    # 20 m at 1.5 m/s with 1 m/s^2 ramps: 20/1.5 + 1.5 = 14.8 s
    assert t_arrive == pytest.approx(14.83, abs=0.2)
    t_open = next(t for t, z, v, d, p in log if p == "open")
    assert t_open - t_arrive == pytest.approx(2.5, abs=0.05)
    assert car.phase == "closed" and not car.has_calls()


def test_collective_control_serves_in_floor_order():
    car = make_car()
    car.press_car("7")
    t = run(car, 3.0)  # moving up now, at about 3.4 m (below floor 1 at 4 m)
    car.press_hall("4", +1)  # up call ahead: answered on the way
    car.press_hall("2", -1)  # down call behind: answered after reversing
    car.press_car("3")
    stops = []
    last = [None]

    def rec(c, tt):
        if c.phase == "opening" and last[0] != c.at_floor:
            stops.append(c.at_floor)
        last[0] = c.at_floor if c.phase != "closed" else None

    run(car, 120.0, t, check=rec)
    assert stops == ["3", "4", "7", "2"]  # up through 3 (car), 4 (up hall), 7; then down to 2
    assert not car.has_calls()


def test_every_random_call_served_and_door_never_open_while_moving():
    rng = np.random.default_rng(3)
    car = make_car()
    t = 0.0
    issued = 0
    for _ in range(40):
        f = str(rng.integers(0, 10))
        if rng.random() < 0.5:
            car.press_car(f)
        else:
            car.press_hall(f, int(rng.choice([-1, 1])))
        issued += 1
        t = run(car, float(rng.uniform(0.5, 8.0)), t)
    t = run(car, 600.0, t)
    assert not car.has_calls(), car.pending()
    assert car.served >= 10


def test_light_curtain_reopens_a_closing_door():
    car = make_car()
    car.press_hall("0", +1)
    t = 0.0
    while car.phase != "closing":
        car.step(DT, t)
        t += DT
    car.step(DT, t, doorway_blocked=True)
    assert car.phase == "opening"


def test_bad_calls_raise():
    car = make_car(3)
    with pytest.raises(ValueError, match="does not stop"):
        car.press_car("9")
    with pytest.raises(ValueError, match="direction"):
        car.press_hall("1", 0)


def _until(car: Car, cond, t: float = 0.0, limit_s: float = 120.0, **step) -> float:
    end = t + limit_s
    while not cond(car) and t < end:
        car.step(DT, t, **step)
        t += DT
    assert cond(car), (car.phase, car.at_floor, car.pending())
    return t


def test_a_door_held_for_ever_is_nudged_shut_slowly_and_a_body_in_its_way_stops_it():
    car = make_car()
    car.press_hall("0", +1)
    t = _until(car, lambda c: c.phase == "open", doorway_blocked=True, hold=True)
    t_nudge = _until(car, lambda c: c.nudging, t, doorway_blocked=True, hold=True)
    assert car.held_s == pytest.approx(
        car.nudge_after_s, abs=DT
    )  # curtain and hold ignored from now on
    t_shut = _until(car, lambda c: c.phase == "closed", t_nudge, doorway_blocked=True, hold=True)
    assert t_shut - t_nudge == pytest.approx(
        car.nudge_door_time_s, abs=0.05
    )  # slowly: not the 2.5 s door time
    assert not car.nudging
    car.press_hall("0", -1)  # again (nobody else wants the car), someone in the panels' way
    t = _until(car, lambda c: c.nudging, t_shut, hold=True)
    for _ in range(int(20 / DT)):
        car.step(DT, t, hold=True, obstruction=0.4)
        t += DT
    assert car.door == pytest.approx(0.4) and car.phase == "closing" and not car.moving


def test_a_reopening_at_once_is_the_same_stop_and_a_stop_held_to_nudging_leaves():
    """bench crowd seed 106: with riders for other floors inside, a late arrival's call reopened
    car A's door the moment it had shut, and the nudge timer began again (the door stood open
    52 s). A reopening within SAME_STOP_S counts on; once the stop has been held to nudging, a
    call at the floor waits for the next pass while the car is wanted elsewhere."""
    car = make_car()
    car.press_hall("0", +1)
    t = _until(car, lambda c: c.phase == "open")
    car.press_car("5")  # a rider for floor 5
    t = _until(car, lambda c: c.phase == "closed", t)
    held = car.held_s
    car.press_hall("0", +1)  # someone arrives as the door shuts
    car.step(DT, t)
    assert car.phase == "opening" and car.held_s >= held > 0.0  # the same stop
    t = _until(car, lambda c: c.nudging, t + DT, hold=True)
    assert car.held_s + held < 40.0 and t < 30.0  # 25 s after the first opening
    t = _until(car, lambda c: c.phase == "closed", t, hold=True)
    car.press_hall("0", +1)
    t = _until(car, lambda c: c.moving, t)
    assert ("0", 1) in car.hall_calls and car.held_s == 0.0  # left; the call waits


def test_a_stop_held_to_nudging_shuts_before_it_opens_again_for_a_call_here():
    """bench crowd seed 100 (a robot parked at the back of car A): nobody else wanted the car,
    so the call of each late arrival reopened the nudged door the moment it shut, a fresh stop
    each time, and the door stood open 57 s with pauses under 1 s. A call at the floor of a
    stop held to nudging is answered once the door has stood shut SAME_STOP_S: a new stop."""
    car = make_car()
    car.press_hall("0", +1)
    t = _until(car, lambda c: c.nudging, hold=True)
    t_shut = _until(car, lambda c: c.phase == "closed", t, hold=True)
    car.press_hall("0", +1)  # someone arrives as the nudged door shuts
    t_open = _until(car, lambda c: c.phase == "opening", t_shut)
    assert t_open - t_shut >= SAME_STOP_S - DT  # shut a second first: the stop ended
    assert car.held_s < 2 * DT and not car.moving and car.at_floor == "0"  # a new stop, here


def test_the_hall_lantern_shows_the_direction_the_car_leaves_in():
    car = make_car()
    car.press_car("3")
    car.press_car("7")
    _until(car, lambda c: c.at_floor == "3" and c.phase == "open")
    assert car.lantern() == +1  # stopped at 3 on the way up to 7
    _until(car, lambda c: c.moving)
    assert car.lantern() == 0  # travelling: no lantern
    car.press_hall("5", -1)  # behind it: answered on the way down
    _until(car, lambda c: c.at_floor == "7" and c.phase == "open")
    assert car.lantern() == -1  # nothing further up: it turns here, down to the hall call at 5
    _until(car, lambda c: c.at_floor == "5" and c.phase == "open")
    assert car.lantern() == -1  # the down call it answers
    _until(car, lambda c: c.phase == "closed" and not c.has_calls())
    assert car.lantern() == 0
    car.press_hall("5", +1)  # idle car, its door opens here for an up call
    _until(car, lambda c: c.phase == "open")
    assert car.lantern() == +1


def test_a_call_for_the_floor_the_car_has_just_left_waits_for_the_next_pass():
    car = make_car()
    car.press_car("2")
    car.press_car("4")
    t = _until(car, lambda c: c.at_floor == "2" and c.phase == "open")
    t = _until(car, lambda c: c.moving, t)
    car.press_car(
        "2"
    )  # pressed as the car starts away from 2 (it used to stop there again at once)
    opened = []
    for _ in range(int(60 / DT)):
        car.step(DT, t)
        t += DT
        if car.phase == "opening" and (not opened or opened[-1] != car.at_floor):
            opened.append(car.at_floor)
    assert opened == ["4", "2"]
