"""World: kinematics, collisions, doors seen by the lidar, riding the car to another floor,
truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.hw_bridge.core_robot import integrate_unicycle, limit
from services.hw_bridge.core_world import World
from shared.config import ConfigError

DT = 0.02


def test_unicycle_straight_and_full_circle():
    assert integrate_unicycle(0, 0, 0, 1.0, 0.0, 2.0) == pytest.approx((2.0, 0.0, 0.0))
    x, y, yaw = 0.0, 0.0, 0.0
    for _ in range(1000):  # one full circle of radius 0.5 m in 1000 steps
        x, y, yaw = integrate_unicycle(x, y, yaw, 0.5 * 2 * math.pi / 10, 2 * math.pi / 10, 0.01)
    assert (x, y) == pytest.approx((0.0, 0.0), abs=1e-9)
    x, y, yaw = integrate_unicycle(0, 0, 0, math.pi / 2, math.pi / 2, 1.0)  # quarter circle, r = 1
    assert (x, y, yaw) == pytest.approx((1.0, 1.0, math.pi / 2))


def test_velocity_and_acceleration_limits():
    assert limit(5.0, 0.0, 1.0, 1.0, 0.02) == pytest.approx(0.02)
    v = 0.0
    for _ in range(200):
        v = limit(5.0, v, 1.0, 1.0, 0.02)
    assert v == pytest.approx(1.0)


def test_robot_accelerates_moves_and_stops_at_a_wall(tiny_building):
    b, s = tiny_building
    w = World.from_files(b, s)
    st = w.robot_state("r1")
    st.x, st.y, st.yaw = 3.0, 3.0, math.pi  # facing the west wall at x = 0.5
    w.set_cmd_vel("r1", 0.5, 0.0)
    w.step(DT)
    assert st.v == pytest.approx(0.02)  # 1 m/s^2 limit
    for _ in range(600):
        w.step(DT)
    truth = w.truth_robot("r1")
    assert truth.collision_count == 1 and truth.collisions[0].what == "wall"
    assert st.v == 0.0
    assert 0.5 + 0.3 - 0.03 < st.x < 0.5 + 0.3 + 0.03  # footprint half-length 0.3 m from the wall
    odom = w.odometry("r1")
    assert odom.pose.x == pytest.approx(
        3.0 - st.x, rel=0.1
    )  # odom frame: start pose, forward = +x, a few % slip
    w.set_cmd_vel("r1", -0.3, 0.0)  # backing away is allowed
    for _ in range(50):
        w.step(DT)
    assert st.x > 0.85 and w.truth_robot("r1").collision_count == 1


def test_lidar_sees_closed_door_as_wall_and_open_door_as_gap(tiny_building):
    b, s = tiny_building
    w = World.from_files(b, s)
    st = w.robot_state("r1")  # at 1:hall (9.1, 8.0) facing +y, the door line at y = 9.9
    centre = len(w.lidar.rel_angles) // 2
    lidar_y = st.y + 0.2  # laser mounted 0.2 m ahead
    r_closed = w.scan("r1").ranges[centre]
    assert r_closed == pytest.approx(9.9 - lidar_y, abs=0.01)
    w.press_hall("lift", "1", +1)
    for _ in range(int(4.0 / DT)):
        w.step(DT)
    assert w.truth_elevator("lift").door_opening == 1.0
    r_open = w.scan("r1").ranges[centre]
    assert r_open == pytest.approx(
        9.9 + 1.8 - lidar_y, abs=0.03
    )  # through the door to the car's back wall
    assert (
        len(w.door_segments("1")) == 0 and len(w.door_segments("2")) == 2
    )  # floor 2's door stays shut


def test_robot_rides_the_car_to_another_floor(tiny_building):
    b, s = tiny_building
    w = World.from_files(b, s)
    st = w.robot_state("r1")
    w.press_hall("lift", "1", +1)
    for _ in range(int(4.0 / DT)):
        w.step(DT)
    # drive in: about 2.9 m forward, into the middle of the car
    w.set_cmd_vel("r1", 0.4, 0.0)
    for _ in range(int(7.5 / DT)):
        w.step(DT)
    w.set_cmd_vel("r1", 0.0, 0.0)
    for _ in range(50):  # brake to a stop
        w.step(DT)
    assert st.in_elevator == "lift", (st.x, st.y)
    depth_before = st.y - 9.9
    p_before = np.mean([w.pressure("r1").pressure_pa for _ in range(40)])
    w.press_car("lift", "2")
    saw_riding = False
    for _ in range(int(40 / DT)):
        w.step(DT)
        saw_riding |= w.truth_robot("r1").floor_id == ""
    t = w.truth_robot("r1")
    assert saw_riding and t.floor_id == "2" and t.in_elevator == "lift", (
        t,
        w.truth_elevator("lift"),
    )
    # same pose relative to the car: floor 2's door is 1 m further -x in its own frame
    assert st.x == pytest.approx(9.1 - 1.0, abs=0.05) and st.y - 9.9 == pytest.approx(
        depth_before, abs=1e-6
    )
    for _ in range(int(8 / DT)):  # let the door's pressure pulse decay
        w.step(DT)
    p_after = np.mean([w.pressure("r1").pressure_pa for _ in range(40)])
    assert p_before - p_after == pytest.approx(47.1, abs=4.0)


def test_bad_start_is_a_clear_error(tiny_building):
    b, s = tiny_building
    w = World.from_files(b, s)
    with pytest.raises(ConfigError, match="unknown floor"):
        w.add_robot("r2", "9:hall")
    with pytest.raises(ConfigError, match="neither a location"):
        w.add_robot("r2", "1:nowhere")
    with pytest.raises(KeyError, match="no robot"):
        w.scan("nobody")


def test_gdc_world_scan_and_people(gdc_building):
    w = World.from_files(gdc_building, None, seed=2)
    assert set(w.floors) == {"2", "3"} and set(w.cars) == {"east", "south", "west"}
    assert len(w.door_segments("3")) == 6  # three closed doors of two panels
    for _ in range(200):
        w.step(DT)
    scan = w.scan("r1")
    assert scan.ranges.shape == (1081,) and np.isfinite(scan.ranges).mean() > 0.8
    people = w.truth_people().people
    assert len(people) == 8 and all(p.floor_id in ("2", "3", "") for p in people)
    moved = [p for p in people if math.hypot(p.vx, p.vy) > 0.1]
    assert moved, "nobody walks"


def test_car_front_wall_lies_behind_the_door_line_not_in_the_hallway(tiny_building):
    b, s = tiny_building
    w = World.from_files(b, s)
    f = w.floors["1"]
    stop = f.cars["lift"]

    def blocked(depth_m: float, lateral_m: float) -> bool:
        return bool(f.is_blocked(stop.frame.apply(np.array([depth_m, lateral_m]))))

    side = stop.door.width_m / 2 + 0.15  # beside the door opening, within the car's width
    assert not blocked(-0.05, side)  # hallway in front of the wall: free, as the map says
    assert blocked(0.05, side)  # the car's front wall, behind the door line
    assert not blocked(0.05, 0.0) and not blocked(0.6, side)  # the doorway and the car interior


def _crowd_world(building, tmp_path, seed: int, per_floor: int = 3) -> World:
    """The tiny building with 3 people a floor who all ride the elevator, often; the robot far
    away."""
    sim = tmp_path / "crowd.yaml"
    sim.write_text(
        f"seed: {seed}\n"
        f"people: {{per_floor: {per_floor}, elevator_fraction: 1.0, pause_s: [0.5, 1.0]}}\n"
        "robot: {start: '1:far'}\ncamera: {enabled: false}\n"
    )
    return World.from_files(building, sim)


def test_riders_stand_clear_of_the_doorway(tiny_building, tmp_path):
    b, _ = tiny_building
    w = _crowd_world(b, tmp_path, seed=3)
    depths = {}
    for _ in range(int(150 / DT)):
        w.step(DT)
        for p in w.crowd.people:
            if p.state == "ride" and p.id not in depths:
                depths[p.id] = p.car_xy[0]  # depth past the door line where the rider stopped
    assert len(depths) >= 3
    assert min(depths.values()) >= 0.5, depths


def _empty_world(building, tmp_path, narrow_door: bool = False) -> World:
    """The tiny building with nobody in it (people are added by the test, and never ride on their
    own); ``narrow_door``: the generated building's car, 2.0 x 1.6 m behind a 1.0 m door."""
    if narrow_door:
        import yaml

        doc = yaml.safe_load(building.read_text())
        doc["elevators"][0].update(
            car_depth_m=1.6,
            stops={
                "1": {"door": [[8.6, 9.9], [9.6, 9.9]]},
                "2": {"door": [[7.6, 9.9], [8.6, 9.9]]},
            },
        )
        building.write_text(yaml.safe_dump(doc))
    sim = tmp_path / "alone.yaml"
    sim.write_text(
        "people: {per_floor: 0, elevator_fraction: 0.0}\n"
        "robot: {start: '1:far'}\ncamera: {enabled: false}\n"
    )
    return World.from_files(building, sim)


def test_riders_spread_to_the_back_leaving_room_at_the_front(tiny_building, tmp_path):
    b, _ = tiny_building
    w = _crowd_world(b, tmp_path, seed=3, per_floor=2)
    middle = (0.65, 0.0)  # a robot's riding place at the front of the car's middle
    pairs, middle_free = [], 0
    for i in range(int(200 / DT)):
        w.step(DT)
        riders = [p.car_xy for p in w.crowd.riders("lift")]
        boarding = any(
            p.state == "board" for p in w.crowd.people
        )  # (a third on its way to the spot left for it)
        if len(riders) == 2 and not boarding and i % 10 == 0:
            pairs.append(math.dist(*riders))
            middle_free += all(math.dist(middle, r) >= 0.7 for r in riders)
    assert len(pairs) >= 20
    assert float(np.median(pairs)) >= 1.0  # two riders keep apart ...
    assert middle_free >= 0.8 * len(pairs)  # ... and leave room at the front to a newcomer


def test_people_wait_for_a_robot_in_the_doorway(tiny_building, tmp_path):
    b, _ = tiny_building
    w = _crowd_world(b, tmp_path, seed=3)
    stop = w.floors["1"].cars["lift"]
    st = w.robot_state("r1")
    st.x, st.y = (
        float(v) for v in stop.frame.apply(np.array([0.0, 0.0]))
    )  # parked on floor 1's door line
    state = {p.id: p.state for p in w.crowd.people}
    waiting = boarded = in_the_way = 0
    for _ in range(int(120 / DT)):
        w.step(DT)
        for p in w.crowd.people:
            if p.floor_id != "1":
                continue
            if state[p.id] != "ride" and p.state == "ride":
                boarded += 1
            d, lat = stop.to_car(p.x, p.y)
            in_the_way += -1.0 < d < -0.2 and abs(lat) < 0.5  # where the robot has to back out to
            waiting += p.state in ("wait_car", "board")
            state[p.id] = p.state
    assert waiting > 0  # people did come to ride from floor 1 ...
    assert boarded == 0  # ... none squeezed past the robot on the door line ...
    assert in_the_way < 2 / DT  # ... and they stood aside, not in front of it


def test_people_leaving_the_car_walk_past_a_robot_waiting_beside_the_door(tiny_building, tmp_path):
    b, _ = tiny_building
    w = _crowd_world(b, tmp_path, seed=4)
    stop = w.floors["1"].cars["lift"]
    st = w.robot_state("r1")
    st.x, st.y = (
        float(v) for v in stop.frame.apply(np.array([-1.1, 0.8]))
    )  # where task_planner waits
    exits, on_line_s, worst_s = 0, {}, 0.0
    for _ in range(int(150 / DT)):
        w.step(DT)
        for p in w.crowd.people:
            if p.floor_id != "1" or p.state != "exit":
                on_line_s.pop(p.id, None)
                continue
            if p.id not in on_line_s:
                exits += 1
                on_line_s[p.id] = 0.0
            if abs(stop.to_car(p.x, p.y)[0]) < 0.3:
                on_line_s[p.id] += DT
                worst_s = max(worst_s, on_line_s[p.id])
    assert exits >= 2
    assert worst_s < 5.0  # nobody stuck in the doorway (holding the door open) by the waiting robot


@pytest.mark.parametrize("car_width_m", [2.0, 1.6])  # room beside the robot / none
def test_nobody_blocks_the_door_of_a_car_with_a_robot_in_it(tiny_building, tmp_path, car_width_m):
    import yaml

    b, _ = tiny_building
    doc = yaml.safe_load(b.read_text())
    doc["elevators"][0]["car_width_m"] = car_width_m
    b.write_text(yaml.safe_dump(doc))
    w = _crowd_world(b, tmp_path, seed=5)
    stop = w.floors["1"].cars["lift"]
    st = w.robot_state("r1")
    st.x, st.y = (
        float(v) for v in stop.frame.apply(np.array([0.75, 0.0]))
    )  # riding in the car's middle
    in_curtain, worst, closed_s = {}, 0.0, 0.0
    for _ in range(int(120 / DT)):
        w.step(DT)
        closed_s += DT * (w.truth_elevator("lift").door_opening == 0.0)
        for p in w.crowd.people:
            d, lat = stop.to_car(p.x, p.y)
            if (
                p.floor_id == "1"
                and p.state != "ride"
                and abs(d) < 0.3
                and abs(lat) < stop.door.width_m / 2 + 0.1
            ):
                in_curtain[p.id] = in_curtain.get(p.id, 0.0) + DT
                worst = max(worst, in_curtain[p.id])
            else:
                in_curtain.pop(p.id, None)
    # nobody stands in the light curtain for long: at most a boarder who finds no way in, for
    # its patience (people.stall_s, 5 s) and the step back
    assert worst < 7.0
    assert closed_s > 5.0  # nor holds the door open: the car leaves again


def test_people_waiting_clear_the_way_out_for_a_robot_in_the_car(tiny_building, tmp_path):
    b, _ = tiny_building
    w = _crowd_world(b, tmp_path, seed=6)
    stop = w.floors["1"].cars["lift"]
    st = w.robot_state("r1")
    st.x, st.y = (
        float(v) for v in stop.frame.apply(np.array([0.9, 0.0]))
    )  # in the car, about to come out
    open_s, watched, in_lane = 0.0, 0, 0
    for _ in range(int(150 / DT)):
        w.step(DT)
        car = w.cars["lift"]
        open_s = open_s + DT if car.phase == "open" and car.at_floor == "1" else 0.0
        if not 3.0 < open_s < 7.0:  # people had 3 s to step aside; the robot's grace is 8 s
            continue
        for p in w.crowd.people:
            if p.floor_id == "1" and (
                p.state == "board" or p.state == "wait_car" and p.timer_s > 2.0
            ):  # (newcomers: 2 s to step aside)
                watched += 1
                d, lat = stop.to_car(p.x, p.y)
                in_lane += (
                    p.state == "board" or -1.5 < d < 0.1 and abs(lat) < stop.door.width_m / 2 + 0.2
                )
    assert watched > 2 / DT  # people waited at floor 1 while the car stood open there ...
    assert in_lane == 0  # ... beside the opening, none boarding before the robot had its chance


def test_a_rider_at_the_back_gets_out_past_a_robot_riding_near_the_door(tiny_building, tmp_path):
    from services.hw_bridge.core_people import Person

    w = _empty_world(tiny_building[0], tmp_path, narrow_door=True)
    stop = w.floors["1"].cars["lift"]
    st = w.robot_state("r1")
    st.x, st.y = (
        float(v) for v in stop.frame.apply(np.array([0.77, 0.17]))
    )  # riding off-centre near the front
    x, y = stop.frame.apply(np.array([1.35, -0.5]))
    w.crowd.people.append(
        Person(
            1,
            "1",
            float(x),
            float(y),
            1.0,
            1.7,
            (0, 0, 0),
            (0, 0, 0),
            (0, 0, 0),
            state="ride",
            elevator="lift",
            dest_floor="2",
            car_xy=(1.35, -0.5),
        )
    )  # in the back corner
    out_s = None
    for i in range(int(60 / DT)):
        w.step(DT)
        if out_s is None and w.crowd.people[0].state == "walk":
            out_s = i * DT
    assert w.robot_state("r1").floor_id == "2"  # the car took both to floor 2 ...
    assert out_s is not None and out_s < 30.0  # ... where the rider got out past the robot
    assert w.truth_elevator("lift").door_opening < 1.0  # and nobody holds the door after


def test_someone_standing_where_a_rider_walks_out_to_does_not_hold_the_door(
    tiny_building, tmp_path
):
    from services.hw_bridge.core_people import Person

    w = _empty_world(tiny_building[0], tmp_path)
    rider = Person(
        1,
        "1",
        0.0,
        0.0,
        1.0,
        1.7,
        (0, 0, 0),
        (0, 0, 0),
        (0, 0, 0),
        state="ride",
        elevator="lift",
        dest_floor="2",
        car_xy=(1.2, 0.0),
    )
    w.crowd.people.append(rider)
    stander = None
    for _ in range(int(60 / DT)):
        w.step(DT)
        if (
            rider.state == "exit" and stander is None
        ):  # people stop around the spot the rider heads for
            tx, ty = rider.target
            for i, dx in enumerate((-0.45, 0.0, 0.45)):
                for j, dy in enumerate((-0.45, 0.0, 0.45)):
                    stander = Person(
                        2 + 3 * i + j,
                        "2",
                        tx + dx,
                        ty + dy,
                        1.0,
                        1.7,
                        (0, 0, 0),
                        (0, 0, 0),
                        (0, 0, 0),
                        state="pause",
                        timer_s=1e9,
                    )
                    w.crowd.people.append(stander)
    assert stander is not None and rider.state != "exit"  # the rider got out ...
    assert w.truth_elevator("lift").door_opening < 1.0  # ... and the door closed behind it


@pytest.mark.parametrize(
    "corners", [((1.35, -0.5), (1.35, 0.5)), ((0.9, -0.55), (0.9, 0.55), (1.35, 0.0))]
)
def test_riders_in_the_corners_all_get_out_through_a_narrow_door(tiny_building, tmp_path, corners):
    from services.hw_bridge.core_people import Person

    w = _empty_world(tiny_building[0], tmp_path, narrow_door=True)
    for i, xy in enumerate(corners):
        w.crowd.people.append(
            Person(
                i + 1,
                "1",
                0.0,
                0.0,
                1.0,
                1.7,
                (0, 0, 0),
                (0, 0, 0),
                (0, 0, 0),
                state="ride",
                elevator="lift",
                dest_floor="2",
                car_xy=xy,
            )
        )
    for _ in range(int(60 / DT)):
        w.step(DT)
    assert [
        p.state for p in w.crowd.people if p.state in ("ride", "exit")
    ] == []  # everyone got out ...
    assert w.truth_elevator("lift").door_opening < 1.0  # ... and the door closed behind them


def test_a_rider_a_robot_shuts_in_rides_on_instead_of_holding_the_door(tiny_building, tmp_path):
    from services.hw_bridge.core_people import Person

    w = _empty_world(tiny_building[0], tmp_path, narrow_door=True)
    stop = w.floors["1"].cars["lift"]
    st = w.robot_state("r1")
    st.x, st.y = (
        float(v) for v in stop.frame.apply(np.array([0.70, 0.04]))
    )  # in front of the door: no way past
    st.yaw = stop.frame.yaw + math.pi
    rider = Person(
        1,
        "1",
        0.0,
        0.0,
        1.0,
        1.7,
        (0, 0, 0),
        (0, 0, 0),
        (0, 0, 0),
        state="ride",
        elevator="lift",
        dest_floor="2",
        car_xy=(1.3, 0.6),
    )
    w.crowd.people.append(rider)
    opened_at = closed_after = None
    for i in range(int(60 / DT)):
        w.step(DT)
        car = w.cars["lift"]
        if opened_at is None and car.at_floor == "2" and car.phase == "open":
            opened_at = i * DT
        if opened_at is not None and closed_after is None and car.phase == "closed":
            closed_after = i * DT - opened_at
    assert (
        opened_at is not None and closed_after is not None and closed_after < 25.0
    )  # the door did close ...
    assert (
        rider.state == "ride" and w.robot_state("r1").in_elevator == "lift"
    )  # ... with the rider still in


def test_someone_standing_in_front_of_the_door_steps_aside_for_a_robot_coming_out(
    tiny_building, tmp_path
):
    from services.hw_bridge.core_people import Person

    w = _empty_world(tiny_building[0], tmp_path)
    stop = w.floors["1"].cars["lift"]
    st = w.robot_state("r1")
    st.x, st.y = (
        float(v) for v in stop.frame.apply(np.array([0.3, 0.0]))
    )  # on its way out of the car
    x, y = stop.hall_point(0.75, -0.3)
    w.crowd.people.append(
        Person(1, "1", x, y, 1.0, 1.7, (0, 0, 0), (0, 0, 0), (0, 0, 0), state="pause", timer_s=1e9)
    )
    w.press_hall("lift", "1", 1)
    for _ in range(int(8 / DT)):  # the door opens after ~3 s
        w.step(DT)
    assert w.cars["lift"].phase == "open"
    d, lat = stop.to_car(w.crowd.people[0].x, w.crowd.people[0].y)
    assert abs(lat) > stop.door.width_m / 2 + 0.4  # beside the way out, not in it


def test_door_stays_open_while_a_robot_drives_up_to_it(tiny_building):
    b, s = tiny_building
    w = World.from_files(b, s)
    stop = w.floors["1"].cars["lift"]
    st = w.robot_state("r1")
    st.x, st.y = (float(v) for v in stop.frame.apply(np.array([-1.4, 0.8])))
    w.press_hall("lift", "1", +1)
    for _ in range(int(4.0 / DT)):
        w.step(DT)
    assert w.truth_elevator("lift").door_opening == 1.0
    w.set_cmd_vel(
        "r1", 0.03, 0.0
    )  # creeping towards the door (0.6 m in 20 s: still in front of it)
    for _ in range(int(20 / DT)):  # far longer than the dwell
        w.step(DT)
    assert w.truth_elevator("lift").door_opening == 1.0
    w.set_cmd_vel("r1", 0.0, 0.0)  # standing still: the door closes after its dwell
    for _ in range(int(15 / DT)):
        w.step(DT)
    assert w.truth_elevator("lift").door_opening < 1.0


def test_a_person_who_stepped_into_the_robot_does_not_hold_it(tiny_building):
    """A rider stopped with their centre 0.22 m from the footprint (radius 0.25): the robot may
    drive off them (no contact), but backing further into them is refused and counted once.
    Before, every start was refused and counted: 17 "collisions" of a robot standing still."""
    from services.hw_bridge.core_robot import step_robot

    b, s = tiny_building
    w = World.from_files(b, s)
    st = w.robot_state("r1")
    st.x, st.y, st.yaw = 3.0, 3.0, 0.0
    floor = w.floors[st.floor_id]
    rider = np.array([[3.0 - 0.4, 3.0 - 0.5]])  # behind and to the right
    args = (floor, np.zeros((0, 2, 2)), rider, np.array([0.25]), ["person:15"], DT)
    st.cmd_v, st.cmd_w = -0.2, 0.0
    for k in range(5):
        step_robot(st, *args, stamp_ns=k)
    assert st.collision_count == 1 and st.x == 3.0 and st.contact == "person:15"
    st.cmd_v = 0.3
    for k in range(50):
        step_robot(st, *args, stamp_ns=10 + k)
    assert st.x > 3.1 and st.collision_count == 1 and st.contact == ""
