"""Floor switch: carrying a pose by the car door and by the building transforms (hand-computed),
choice of method and its errors, and relocalisation on GDC after a ride."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.nav.bench.localization_sim import (
    DriftingOdometry,
    ScanSimulator,
    drive_route,
    plan_route,
    room_grid,
)
from services.nav.core_amcl import Amcl, AmclParams
from services.nav.core_floor_switch import (
    FloorSwitchConfig,
    FloorSwitchError,
    carry_by_door,
    carry_by_transform,
    carry_pose,
    carry_pose_detailed,
    door_frame,
    pose_error,
    relocalize,
)
from shared.building import Door, load_building
from shared.geometry import SE2
from shared.msgs import FloorTransform


def test_door_frame_points_into_the_car() -> None:
    f = door_frame(Door((0.0, 0.0), (2.0, 0.0)))
    assert (f.x, f.y) == (1.0, 0.0)
    assert f.yaw == pytest.approx(math.pi / 2)  # (right - left) turned 90 deg ccw = +y


def test_carry_by_door_hand_computed() -> None:
    # Old floor: door along +x at y = 0, car towards +y.
    # New floor: door along +y at x = 10, car towards -x.
    old, new = Door((0.0, 0.0), (2.0, 0.0)), Door((10.0, 5.0), (10.0, 7.0))
    # 1 m inside the car, facing the hallway: relative to the door (x into the car) that is
    # (1, 0, pi).
    pose, cov = carry_by_door((1.0, 1.0, -math.pi / 2), np.diag([0.04, 0.01, 0.001]), old, new)
    assert pose[0] == pytest.approx(9.0)
    assert pose[1] == pytest.approx(6.0)
    assert math.cos(pose[2]) == pytest.approx(1.0)  # facing +x, out of the car
    # Rotated by +90 deg (x and y variances swap) plus 2 * 0.05^2 for the two doors;
    # yaw + 4 * 0.05^2 / 2^2.
    np.testing.assert_allclose(
        np.diag(cov), [0.01 + 0.005, 0.04 + 0.005, 0.001 + 0.0025], atol=1e-12
    )


def test_door_width_mismatch_and_floor_of_uncertainty_inflate_the_covariance() -> None:
    old, new = Door((0.0, 0.0), (2.0, 0.0)), Door((0.0, 0.0), (1.4, 0.0))
    _, cov = carry_by_door(
        (1.0, 1.0, 0.0),
        np.zeros((3, 3)),
        old,
        new,
        FloorSwitchConfig(min_sigma_xy_m=0.0, min_sigma_yaw_rad=0.0),
    )
    assert cov[0, 0] == pytest.approx(2 * 0.05**2 + 0.3**2)
    _, cov = carry_by_door((1.0, 1.0, 0.0), np.zeros((3, 3)), old, old)
    assert cov[0, 0] == pytest.approx(0.1**2)  # min_sigma_xy_m
    assert cov[2, 2] == pytest.approx(0.05**2)  # min_sigma_yaw_rad


def test_carry_by_transform_hand_computed() -> None:
    # from -> ref: shift by (1, 0); to -> ref: rotate by +90 deg.
    # (1, 1, 0) -> ref (2, 1, 0) -> to (1, -2, -pi/2).
    pose, cov = carry_by_transform(
        (1.0, 1.0, 0.0),
        np.diag([0.01, 0.0, 0.0]),
        SE2(1.0, 0.0, 0.0),
        SE2(0.0, 0.0, math.pi / 2),
        rms_m=0.2,
    )
    np.testing.assert_allclose(pose, (1.0, -2.0, -math.pi / 2), atol=1e-12)
    np.testing.assert_allclose(
        np.diag(cov), [0.0 + 0.04, 0.01 + 0.04, max(0.05**2, (0.2 / 5.0) ** 2)], atol=1e-12
    )


def test_carry_pose_on_gdc_picks_the_method(gdc_building) -> None:
    b = load_building(gdc_building)
    p, cov = (-4.8, -2.4, math.pi / 2), np.diag([0.01, 0.01, 0.001])
    door = carry_pose_detailed(p, cov, "2", "3", b, "east")
    assert door.method == "door"
    assert door.pose == pytest.approx(
        carry_by_door(p, cov, b.elevators["east"].stops["2"], b.elevators["east"].stops["3"])[0]
    )
    tr = carry_pose_detailed(p, cov, "2", "3", b)
    assert tr.method == "transform"
    expect = b.transform_to_reference("3").inverse() @ b.transform_to_reference("2") @ SE2(*p)
    assert tr.pose == pytest.approx(expect.as_tuple())
    # The two ways agree to within the alignment's residual, and the transform is the less certain.
    assert math.dist(door.pose[:2], tr.pose[:2]) < 0.5
    assert tr.cov[0, 0] > door.cov[0, 0]
    # map_mux's FloorTransform messages (floor -> reference) may stand in for the building's fit.
    msgs = {
        f: FloorTransform(
            building="gdc", floor_id=f, to_floor="2", x=t.x, y=t.y, yaw=t.yaw, rms_m=0.3
        )
        for f, t in ((f, b.transform_to_reference(f)) for f in ("2", "3"))
    }
    pose_m, cov_m = carry_pose(p, cov, "2", "3", b, transforms=msgs)
    assert pose_m == pytest.approx(tr.pose)
    assert cov_m[0, 0] == pytest.approx(0.01 + 2 * 0.3**2)


def test_carry_pose_rejects_bad_requests(gdc_building) -> None:
    b = load_building(gdc_building)
    cov = np.eye(3) * 0.01
    with pytest.raises(FloorSwitchError, match="unknown floor '9'"):
        carry_pose((0, 0, 0), cov, "2", "9", b)
    with pytest.raises(FloorSwitchError, match="unknown elevator 'north'"):
        carry_pose((0, 0, 0), cov, "2", "3", b, "north")
    with pytest.raises(FloorSwitchError, match="3 finite numbers"):
        carry_pose((0, float("inf"), 0), cov, "2", "3", b, "east")
    with pytest.raises(FloorSwitchError, match="3x3"):
        carry_pose((0, 0, 0), np.eye(2), "2", "3", b, "east")
    same = carry_pose_detailed((1, 2, 3), cov, "3", "3", b, "east")
    assert same.method == "same_floor" and same.pose == (1, 2, 3)


@pytest.mark.parametrize("method", ["door", "transform"])
def test_relocalises_within_2_m_after_a_ride_on_gdc(gdc_building, method: str) -> None:
    b = load_building(gdc_building)
    rng = np.random.default_rng(8)
    e = b.elevators["east"]
    d2, d3 = e.stops["2"], e.stops["3"]
    nx, ny = d2.inward_normal
    truth2 = (
        d2.center[0] + nx,
        d2.center[1] + ny,
        math.atan2(-ny, -nx) + 0.2,
    )  # in the car, facing out
    est2 = (truth2[0] + 0.04, truth2[1] - 0.03, truth2[2] + 0.02)  # AMCL's estimate before the ride
    cov2 = np.diag([0.05**2, 0.05**2, 0.02**2])
    t3, _ = carry_by_door(truth2, cov2, d2, d3)
    truth3 = (t3[0] + 0.04, t3[1] + 0.03, t3[2] - 0.015)  # the door annotations are a few cm off
    carried = carry_pose_detailed(est2, cov2, "2", "3", b, "east" if method == "door" else None)
    assert carried.method == method
    m = b.load_map("3")
    amcl = Amcl(AmclParams(), rng)
    relocalize(amcl, m.grid, m.resolution_m, m.origin[:2], carried)
    assert amcl.floor_id == "3"
    n3x, n3y = d3.inward_normal
    out = (d3.center[0] - 2.5 * n3x, d3.center[1] - 2.5 * n3y)
    truth = drive_route(
        plan_route(
            m.grid, m.resolution_m, m.origin[:2], [truth3[:2], out], clearance_m=0.25, cell_m=0.15
        ),
        truth3[2],
        speed_mps=0.4,
    )
    truth[0] = truth3
    sim = ScanSimulator(m.grid, m.resolution_m, m.origin[:2])
    odom = DriftingOdometry(start_xyyaw=(3.0, 1.0, 0.5))
    driven, at_2m = 0.0, None
    prev = truth[0]
    for k, p in enumerate(truth):
        if k:
            step = math.hypot(p[0] - prev[0], p[1] - prev[1])
            driven += step
            odom.step(step, float((p[2] - prev[2] + math.pi) % (2 * math.pi) - math.pi), rng)
        prev = p
        r, a = sim.scan(tuple(p), rng)
        amcl.update(odom.pose, r, a, sim.lidar.mount_xyyaw, sim.lidar.range_max_m)
        if at_2m is None and driven >= 2.0:
            at_2m = pose_error(amcl.estimate()[0], p)
    assert driven > 2.0
    assert at_2m is not None
    assert at_2m[0] <= 0.10
    assert at_2m[1] <= math.radians(3)


def _drive_errors(
    amcl: Amcl, grid: np.ndarray, truth: np.ndarray, rng: np.random.Generator
) -> list[tuple[float, float, float]]:
    """(driven [m], position error, yaw error) per scan while driving ``truth`` on ``grid`` (5 cm,
    origin 0)."""
    sim = ScanSimulator(grid, 0.05, (0.0, 0.0))
    odom = DriftingOdometry()
    out, driven, prev = [], 0.0, truth[0]
    for k, p in enumerate(truth):
        if k:
            step = math.hypot(p[0] - prev[0], p[1] - prev[1])
            driven += step
            odom.step(step, float((p[2] - prev[2] + math.pi) % (2 * math.pi) - math.pi), rng)
        prev = p
        r, a = sim.scan(tuple(p), rng)
        amcl.update(odom.pose, r, a, sim.lidar.mount_xyyaw, sim.lidar.range_max_m)
        out.append((driven, *pose_error(amcl.estimate()[0], p)))
    return out


@pytest.mark.parametrize("carried", [True, False])
def test_carrying_is_what_relocalises_in_a_rotated_frame(carried: bool) -> None:
    """Floor B's map is floor A's room turned by -90 deg (its own SLAM frame): B = T_BA . A with
    T_BA = (0, 12 m, -90 deg). The door-carried pose relocalises within 2 m; the raw one does
    not."""
    grid_a = room_grid()
    grid_b = np.rot90(grid_a, 1).copy()  # out[i, j] = a[j, W - 1 - i]: (x, y) -> (y, 12 - x)
    t_ba = SE2(0.0, 12.0, -math.pi / 2)
    door_a = Door((6.0, 2.0), (7.0, 2.0))
    door_b = Door(
        tuple(t_ba.apply(np.array(door_a.left))), tuple(t_ba.apply(np.array(door_a.right)))
    )
    truth_a = (6.5, 2.6, -math.pi / 2 + 0.3)
    pose_b, cov_b = carry_by_door(truth_a, np.diag([0.05**2, 0.05**2, 0.02**2]), door_a, door_b)
    truth_b = t_ba.apply_pose(*truth_a)
    assert pose_error(pose_b, truth_b)[0] < 1e-9 and pose_error(pose_b, truth_b)[1] < 1e-9
    rng = np.random.default_rng(9)
    amcl = Amcl(AmclParams(), rng)
    amcl.set_map(grid_b, 0.05, (0.0, 0.0), "B")
    amcl.initialize(pose_b if carried else truth_a, cov_b)
    goal = t_ba.apply(np.array([9.5, 3.5]))
    truth = drive_route(
        plan_route(
            grid_b, 0.05, (0.0, 0.0), [truth_b[:2], tuple(goal)], clearance_m=0.35, cell_m=0.2
        ),
        truth_b[2],
    )
    truth[0] = truth_b
    errs = _drive_errors(amcl, grid_b, truth, rng)
    at_2m = next(e for e in errs if e[0] >= 2.0)
    if carried:
        assert at_2m[1] <= 0.10 and at_2m[2] <= math.radians(3)
    else:
        assert at_2m[1] > 1.0
