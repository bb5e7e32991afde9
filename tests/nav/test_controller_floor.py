"""Floor switch in the controller: a new floor's map after a ride re-initialises AMCL at the pose
carried through the car door, rebuilds the costmaps for that floor, and fails the old floor's
goal."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from services.nav.config import NavConfig
from services.nav.core_floor_switch import carry_pose
from services.nav.navigator import Navigator
from shared.building import load_building
from shared.msgs import DoorState, NavGoal, OccupancyGrid, Odometry, PoseEstimate
from shared.msgs.base import Pose2D


def grid_of(b, floor: str, version: int = 1) -> OccupancyGrid:
    m = b.load_map(floor)
    return OccupancyGrid(
        building=b.name,
        floor_id=floor,
        resolution_m=m.resolution_m,
        origin=Pose2D(*m.origin),
        data=m.grid,
        version=version,
    )


def test_ride_switches_floor_through_the_car_door(gdc_building):
    b = load_building(gdc_building)
    ctrl = Navigator(NavConfig(), b, np.random.default_rng(0))
    ctrl.on_odom(Odometry(pose=Pose2D(0.0, 0.0, 0.0)))
    in_car = (-4.775, -2.15, -math.pi / 2)
    ctrl.on_initial_pose(
        PoseEstimate(
            floor_id="3", pose=Pose2D(*in_car), covariance=list(np.diag([1e-4, 1e-4, 1e-5]).ravel())
        )
    )
    assert ctrl.on_map(grid_of(b, "3")) == "loaded" and ctrl.localized
    ctrl.on_door(DoorState(elevator_id="east", floor_id="3", state="open"))
    rep = ctrl.handle_goal(
        NavGoal(goal_id="out", floor_id="3", x=-4.8, y=-4.6, mode="exit_elevator"), 0
    )
    assert rep.accepted, rep.reason
    est_before = ctrl.amcl.estimate()
    what = ctrl.on_map(grid_of(b, "2"))
    assert what == "switched floor 3 -> 2 by elevator east"
    assert (
        ctrl.amcl.nomotion_updates == NavConfig().floor_switch_updates
    )  # settles while standing at the car
    assert ctrl.floor_id == "2" and ctrl.maps.floor_id == "2"
    assert ctrl.state == "failed" and "floor changed" in ctrl.reason
    expected, _ = carry_pose(est_before[0], est_before[1], "3", "2", b, "east")
    (x, y, yaw), cov, _, _ = ctrl.amcl.estimate()
    assert (
        math.hypot(x - expected[0], y - expected[1]) < 0.08
        and abs(math.remainder(yaw - expected[2], 2 * math.pi)) < 0.05
    )
    assert math.hypot(x + 4.8, y + 2.45) < 0.15  # 1 m inside the floor-2 door of the east car
    assert ctrl.maps.global_cm.master.data.shape == b.load_map("2").grid.shape
    assert ctrl.pose_estimate().floor_id == "2"


def test_same_floor_new_version_keeps_the_pose(gdc_building):
    b = load_building(gdc_building)
    ctrl = Navigator(
        NavConfig(initial_floor="3", initial_location="200"), b, np.random.default_rng(1)
    )
    ctrl.on_odom(Odometry(pose=Pose2D(0.0, 0.0, 0.0)))
    assert ctrl.on_map(grid_of(b, "3", 1)) == "loaded"
    p0 = ctrl.pose()
    assert ctrl.on_map(grid_of(b, "3", 1)) == "unchanged"
    assert ctrl.on_map(grid_of(b, "3", 2)) == "updated"
    assert ctrl.pose() == pytest.approx(p0, abs=0.05)


def test_amcl_map_has_the_car_box_behind_the_door():
    """map_with_cars: walls occupied, interior free, the door line as mapped, elsewhere
    untouched."""
    from services.nav.costmaps import map_with_cars
    from shared.building import Building, Door, Elevator, Floor

    grid = np.zeros((80, 80), np.int8)
    grid[40:43, :] = 100  # the wall holding the door, y in [2.0, 2.15)
    grid[43:, :] = -1  # the shaft behind it was never seen
    door = Door((1.5, 2.0), (2.5, 2.0))  # inward normal +y
    b = Building(
        name="t",
        path=Path("."),
        floor_height_m=4.0,
        pressure_per_floor_pa=None,
        reference_floor="1",
        floors={"1": Floor(id="1", level=1, map_path=Path("."), height_m=0.0)},
        elevators={"A": Elevator(id="A", car_width_m=1.6, car_depth_m=1.5, stops={"1": door})},
    )
    assert door.inward_normal == pytest.approx((0.0, 1.0))
    out = map_with_cars(grid, 0.05, (0.0, 0.0), b, "1")

    def at(x: float, y: float) -> int:
        return int(out[int(y / 0.05), int(x / 0.05)])

    assert at(2.0, 2.8) == 0 and at(1.4, 3.3) == 0  # the car's interior
    assert (
        at(2.0, 3.55) == 100 and at(1.15, 2.8) == 100 and at(2.85, 2.8) == 100
    )  # back and side walls
    assert at(2.0, 2.02) == 100  # the door line keeps the map's value (mapped closed)
    assert at(3.5, 3.0) == -1 and at(2.0, 1.0) == 0  # beyond the car and the hallway: as mapped
    assert grid[56, 40] == -1  # the input is not modified


def test_riders_in_the_car_being_entered_do_not_keep_the_robot_out(gdc_building):
    from shared.msgs import PeopleTracks, Track

    b = load_building(gdc_building)
    ctrl = Navigator(NavConfig(), b, np.random.default_rng(0))
    ctrl.on_odom(Odometry(pose=Pose2D(0.0, 0.0, 0.0)))
    front = (-4.85, -3.85, math.pi / 2)
    ctrl.on_initial_pose(
        PoseEstimate(
            floor_id="3", pose=Pose2D(*front), covariance=list(np.diag([1e-4, 1e-4, 1e-5]).ravel())
        )
    )
    ctrl.on_map(grid_of(b, "3"))
    ctrl.on_door(DoorState(elevator_id="east", floor_id="3", state="open"))
    tracks = PeopleTracks(
        floor_id="3",
        tracks=[
            Track(id=1, x=-4.3, y=-1.5, confidence=1.0),
            Track(id=2, x=-3.0, y=-4.5, confidence=1.0),
        ],
    )
    ctrl.on_people(tracks)
    assert len(ctrl.people) == 2  # no goal: everyone counts
    rep = ctrl.handle_goal(
        NavGoal(
            goal_id="in", floor_id="3", x=-4.775, y=-2.15, mode="enter_elevator", elevator_id="east"
        ),
        0,
    )
    assert rep.accepted, rep.reason
    ctrl.on_people(tracks)
    assert ctrl.people[:, :2].tolist() == [
        [-3.0, -4.5]
    ]  # the rider in the east car is left to the lidar
    assert ctrl.riders.tolist() == [[-4.3, -1.5]]  # ... and to the safety stop's rider test
    ctrl.on_people(PeopleTracks(floor_id="3", tracks=[Track(id=3, x=-4.775, y=-2.65)]))
    assert ctrl.riders.shape == (0, 2)  # in the car on its door strip: not a rider


def localised(b, pose: tuple[float, float, float], cfg: NavConfig | None = None) -> Navigator:
    """A navigator with floor 3's map, localised at ``pose``."""
    ctrl = Navigator(cfg or NavConfig(), b, np.random.default_rng(0))
    ctrl.on_odom(Odometry(pose=Pose2D(0.0, 0.0, 0.0)))
    ctrl.on_initial_pose(
        PoseEstimate(
            floor_id="3", pose=Pose2D(*pose), covariance=list(np.diag([1e-4, 1e-4, 1e-5]).ravel())
        )
    )
    ctrl.on_map(grid_of(b, "3"))
    return ctrl


def test_no_replanning_on_the_final_approach(gdc_building, monkeypatch):
    from services.nav.core_global_planner import PlanningError

    ctrl = localised(load_building(gdc_building), (-4.775, -2.15, 0.0))
    ctrl.on_door(DoorState(elevator_id="east", floor_id="3", state="open"))
    rep = ctrl.handle_goal(
        NavGoal(
            goal_id="face",
            floor_id="3",
            x=-4.775,
            y=-2.15,
            yaw=-math.pi / 2,
            mode="enter_elevator",
            tolerance_m=0.3,
        ),
        0,
    )
    assert rep.accepted, rep.reason

    def no_path(*_a, **_k):
        raise PlanningError("start is in an obstacle (riders all round)")

    monkeypatch.setattr(ctrl, "_plan_to", no_path)
    phases = {
        ctrl.step(i * 100_000_000).phase for i in range(1, 60)
    }  # 6 s: the route would be replanned 5 times
    assert ctrl.state == "active" and phases == {"align"}  # turning to face the door: no recovery


def test_the_door_closing_while_the_robot_turns_in_the_car_does_not_stop_it(gdc_building):
    """GDC bench: the west car's door closed while the robot turned to face it; the closed car
    turned lethal around the robot, the safety stop froze it for 20 s and it backed out."""
    b = load_building(gdc_building)
    ctrl = Navigator(NavConfig(), b, np.random.default_rng(0))
    ctrl.on_odom(Odometry(pose=Pose2D(0.0, 0.0, 0.0)))
    ctrl.on_initial_pose(
        PoseEstimate(
            floor_id="2",
            pose=Pose2D(-1.09, -1.98, math.radians(100)),
            covariance=list(np.diag([1e-4, 1e-4, 1e-5]).ravel()),
        )
    )
    ctrl.on_map(grid_of(b, "2"))
    ctrl.on_door(DoorState(elevator_id="west", floor_id="2", state="open"))
    rep = ctrl.handle_goal(
        NavGoal(
            goal_id="face",
            floor_id="2",
            x=-1.1,
            y=-1.85,
            yaw=-math.pi / 2,
            mode="enter_elevator",
            elevator_id="west",
            tolerance_m=0.3,
        ),
        0,
    )
    assert rep.accepted, rep.reason
    ctrl.step(100_000_000)
    ctrl.on_door(DoorState(elevator_id="west", floor_id="2", state="closed"))
    res = [ctrl.step(i * 100_000_000) for i in range(2, 12)]
    assert all(r.phase == "align" and abs(r.w_rps) > 0.1 for r in res), [
        (r.phase, r.w_rps) for r in res
    ]


def test_a_failed_periodic_replan_keeps_a_route_that_is_still_clear(gdc_building, monkeypatch):
    """No route found (a person's legs at the goal, say) while the route held is clear: keep
    driving it; the same failures with the route blocked start a recovery."""
    from services.nav import replanning
    from services.nav.core_global_planner import PlanningError

    ctrl = localised(load_building(gdc_building), (-5.45, -4.75, 0.025))
    rep = ctrl.handle_goal(NavGoal(goal_id="g", floor_id="3", x=-2.6, y=-4.6, yaw=0.0), 0)
    assert rep.accepted, rep.reason

    def no_path(*_a, **_k):
        raise PlanningError("no path: the goal is not connected to the start through free space")

    monkeypatch.setattr(ctrl, "_plan_to", no_path)
    for i in range(1, 50):  # 5 s: four periodic replans, all failing
        ctrl.step(i * 100_000_000)
    assert ctrl.state == "active" and not ctrl.recovery_name
    monkeypatch.setattr(replanning, "path_blocked", lambda *_a: True)
    phases = [ctrl.step(i * 100_000_000).phase for i in range(50, 60)]
    assert "recovery:relocalize" in phases, phases


@pytest.mark.parametrize("y, in_car", [(-2.15, True), (-3.6, False)])
def test_no_backing_up_in_a_car(gdc_building, y, in_car):
    """Riders stand behind a robot in a car, out of the lidar's view (a bench faults run backed
    into one 17 times): the back-up recovery ends at once there; in the hall it backs."""
    from services.nav.core_recovery import RecoveryParams

    cfg = NavConfig(recovery=RecoveryParams(behaviors=("back_up",)))
    ctrl = localised(load_building(gdc_building), (-4.775, y, math.pi / 2), cfg)
    ctrl.on_door(DoorState(elevator_id="east", floor_id="3", state="open"))
    assert (ctrl.maps.zone_of(ctrl.pose()[:2]) is not None) == in_car
    rep = ctrl.handle_goal(
        NavGoal(goal_id="g", floor_id="3", x=-4.775, y=y + 0.6, yaw=math.pi / 2, tolerance_m=0.2),
        0,
    )
    assert rep.accepted, rep.reason
    ctrl.step(100_000_000)
    assert ctrl._begin_recovery(200_000_000, ctrl.pose(), "test").phase == "recovery:back_up"
    res = ctrl.step(300_000_000)
    if in_car:
        assert res.v_mps >= 0.0 and ctrl.recovery.current is None
    else:
        assert res.v_mps < 0.0 and res.phase == "recovery:back_up"
