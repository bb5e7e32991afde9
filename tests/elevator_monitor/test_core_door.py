"""Door core: eqs. (1)-(5) on hand-computed geometry, sides, inside the car, occlusion, noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.elevator_monitor.core_door import (
    Debouncer,
    DoorMonitor,
    DoorParams,
    door_geometry,
    door_in_laser,
    laser_pose_in_map,
    read_door,
    sigma_threshold,
)
from services.hw_bridge.raycast import cast_circles, cast_segments
from shared.building import Door

N = 1081
AMIN = -0.75 * math.pi
INC = 1.5 * math.pi / (N - 1)
DOOR = Door((-0.5, 2.0), (0.5, 2.0))  # 1 m door on y = 2, car at y > 2 (inward normal +y)
P = DoorParams(robot_width_m=0.4)  # sigma = 1.2 * 0.4 / 1.0 = 0.48


def scene(laser, opening=0.0, people=(), radius=0.2):
    """Exact scan of DOOR (centre-opening panels at y = 2.03), hallway wall, car walls, people."""
    x, y, yaw = laser
    half = 0.5 * (1.0 - opening)
    segs = [
        ((-5, 2.0), (-0.5, 2.0)),
        ((0.5, 2.0), (5, 2.0)),
        ((-1.0, 2.15), (-1.0, 4.0)),
        ((1.0, 2.15), (1.0, 4.0)),
        ((-1.0, 4.0), (1.0, 4.0)),
        ((-1.0, 2.15), (-0.5, 2.15)),
        ((0.5, 2.15), (1.0, 2.15)),
        ((-5, -2.0), (5, -2.0)),
    ]
    if half > 1e-3:
        segs += [((-0.5, 2.03), (-0.5 + half, 2.03)), ((0.5 - half, 2.03), (0.5, 2.03))]
    ang = yaw + AMIN + INC * np.arange(N)
    r = cast_segments(np.array(segs, float), x, y, ang, 30.0)
    if people:
        rp, _ = cast_circles(np.array(people, float), np.full(len(people), radius), x, y, ang, 30.0)
        r = np.minimum(r, rp)
    return r.astype(np.float32)


def read(laser, **kw):
    return read_door(scene(laser, **kw), AMIN, INC, 0.05, 30.0, DOOR, laser, P)


# -- equations ---------------------------------------------------------------------------------
def test_eq1_to_3_facing_the_door_squarely():
    # laser at the origin facing +y: corners at laser-frame (2, 0.5) [left] and (2, -0.5) [right]
    g = door_geometry(*door_in_laser(DOOR, (0.0, 0.0, math.pi / 2)))
    assert g.theta1 == pytest.approx(math.atan2(0.5, 2.0))  # eq. 1, counter-clockwise corner
    assert g.theta2 == pytest.approx(math.atan2(-0.5, 2.0))
    assert g.d1_m == pytest.approx(math.hypot(2, 0.5)) and g.width_m == pytest.approx(1.0)
    assert g.theta3 == pytest.approx(0.0, abs=1e-12)  # eq. 2: the normal is straight ahead
    assert g.v_m == pytest.approx(2.0)  # eq. 3


def test_eq2_eq3_oblique_by_hand():
    # corners (3, 1) and (3, 2) in the laser frame: the door line is x = 3, so theta3 = 0, v = 3
    g = door_geometry((3.0, 1.0), (3.0, 2.0))
    w, d1, d2 = 1.0, math.hypot(3, 2), math.hypot(3, 1)
    expect3 = math.atan2(1, 3) + (
        math.pi / 2 - math.acos((w * w + d2 * d2 - d1 * d1) / (2 * w * d2))
    )
    assert g.theta2 == pytest.approx(math.atan2(1, 3)) and g.theta1 == pytest.approx(
        math.atan2(2, 3)
    )
    assert g.theta3 == pytest.approx(expect3) and g.theta3 == pytest.approx(0.0, abs=1e-9)
    assert g.v_m == pytest.approx(
        abs(d2 * math.cos(g.theta2 - g.theta3))
    ) and g.v_m == pytest.approx(3.0)
    # a slanted line: corners (2, 0) and (0, 2): normal at 45 deg, distance sqrt(2)
    g = door_geometry((0.0, 2.0), (2.0, 0.0))
    assert g.theta3 == pytest.approx(math.pi / 4) and g.v_m == pytest.approx(math.sqrt(2))


def test_eq5_sigma():
    assert sigma_threshold(0.5, 1.2) == pytest.approx(0.5)
    assert sigma_threshold(0.4, 1.0) == pytest.approx(0.48)


def test_eq4_gamma_counts_rays_beyond_the_line_plus_thickness():
    laser = (0.0, 0.0, math.pi / 2)
    closed, full = read(laser), read(laser, opening=1.0)
    assert closed.state == "closed" and closed.gamma == 0.0 and closed.rays > 50
    assert full.state == "open" and full.gamma == 1.0
    half = read(laser, opening=0.5)  # centre gap 0.5 m; rays used within 0.45 m of the centre
    assert half.gamma == pytest.approx(math.atan(0.25 / 2) / math.atan(0.45 / 2), abs=0.02)
    # a ray exactly 0.15 m (the thickness) beyond the line does not count
    r = np.full(N, 2.0 + 0.14, np.float32) / np.cos(AMIN + INC * np.arange(N) - 0.0).astype(
        np.float32
    )
    assert read_door(np.abs(r), AMIN, INC, 0.05, 30.0, DOOR, (0.0, 0.0, math.pi / 2), P).beyond == 0


# -- robot placements ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "laser",
    [
        (-1.5, 0.5, math.atan2(1.5, 1.5)),  # left of the door, looking at it
        (1.5, 0.5, math.atan2(1.5, -1.5)),  # right of the door
        (0.0, 0.8, math.pi / 2),  # facing it
        (0.3, 0.5, 0.0),  # heading along the wall: the door is 80 deg to the left
    ],
)
def test_outside_left_right_facing(laser):
    assert read(laser).state == "closed"
    assert read(laser, opening=1.0).state == "open"
    assert read(laser, opening=0.1).state == "closed"


@pytest.mark.parametrize("yaw", [-math.pi / 2, -math.pi / 2 + 0.5, -math.pi / 2 - 0.5])
def test_inside_the_car_looking_out(yaw):
    laser = (0.1, 3.3, yaw)
    g = door_geometry(*door_in_laser(DOOR, laser))
    assert g.v_m == pytest.approx(1.3)
    assert read(laser).state == "closed"
    assert read(laser, opening=1.0).state == "open"


def test_not_in_view():
    assert read((0.0, 0.0, -math.pi / 2)).state == "unknown"  # door behind a 270 deg scanner
    far = read_door(
        scene((0.0, -1.9, math.pi / 2)),
        AMIN,
        INC,
        0.05,
        30.0,
        DOOR,
        (0.0, -1.9, math.pi / 2),
        DoorParams(max_range_m=3.0),
    )
    assert far.state == "unknown" and "away" in far.reason
    edge_on = read((4.0, 1.95, math.pi))
    assert edge_on.state == "unknown"


# -- people and noise ---------------------------------------------------------------------------
def test_person_in_front_of_closed_door_never_reads_open():
    laser = (0.0, 0.0, math.pi / 2)
    for px in np.linspace(-0.5, 0.5, 11):
        for py in (1.2, 1.6):
            r = read(laser, people=[(px, py)], radius=0.25)
            assert r.state in ("closed", "unknown")
    blocked = read(laser, people=[(0.0, 1.3)], radius=0.3)
    assert blocked.state == "unknown" and "occluded" in blocked.reason


def test_person_in_doorway_of_open_door_is_not_a_panel():
    laser = (0.0, 0.0, math.pi / 2)
    r = read(laser, opening=1.0, people=[(0.05, 2.05)], radius=0.12)
    assert r.state == "open"  # rays either side pass the line; the person floats in the gap
    assert r.occluded > 0


def test_noise_and_dropouts_never_flip_the_debounced_state():
    rng = np.random.default_rng(3)
    laser = (0.2, 0.3, math.pi / 2 + 0.2)
    mon = DoorMonitor({"E": {"F": DOOR}}, P, 2)
    for opening, want in ((0.0, "closed"), (1.0, "open")):
        base = scene(laser, opening=opening)
        states = []
        for _ in range(60):
            r = base + rng.normal(0, 0.03, N).astype(np.float32)
            r[rng.random(N) < 0.05] = np.inf
            states.append(
                mon.update(r, AMIN, INC, 0.05, 30.0, (0.0, 0.0, 0.0), laser, "F", "E").state
            )
        assert states[5:] == [want] * 55


def test_debouncer_needs_k_agreeing_scans():
    d = Debouncer(3)
    assert [d.update(s) for s in ["open", "open", "closed", "open", "open", "open"]] == [
        "unknown"
    ] * 5 + ["open"]
    assert d.update("closed", force=True) == "closed"
    with pytest.raises(ValueError):
        Debouncer(0)


def test_monitor_picks_planner_elevator_else_nearest_and_handles_no_pose():
    other = Door((4.5, 2.0), (5.5, 2.0))
    mon = DoorMonitor({"near": {"F": DOOR}, "far": {"F": other}}, P, 1)
    ranges = scene((0.0, 0.0, math.pi / 2))
    assert (
        mon.update(
            ranges, AMIN, INC, 0.05, 30.0, (0.0, 0.0, 0.0), (0.0, 0.0, math.pi / 2), "F"
        ).elevator_id
        == "near"
    )
    assert (
        mon.update(
            ranges, AMIN, INC, 0.05, 30.0, (0.0, 0.0, 0.0), (0.0, 0.0, math.pi / 2), "F", "far"
        ).elevator_id
        == "far"
    )
    rep = mon.update(ranges, AMIN, INC, 0.05, 30.0, (0.0, 0.0, 0.0), None, "F")
    assert rep.state == "unknown" and "pose" in rep.reason
    rep = mon.update(ranges, AMIN, INC, 0.05, 30.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "other_floor")
    assert rep.state == "unknown" and rep.elevator_id == ""


def test_a_door_watched_again_starts_from_unknown_not_its_stale_state():
    other = Door((4.5, 2.0), (5.5, 2.0))
    mon = DoorMonitor({"A": {"F": DOOR}, "B": {"F": other}}, P, 2)
    laser = (0.0, 0.0, math.pi / 2)

    def upd(ranges, hint):
        return mon.update(ranges, AMIN, INC, 0.05, 30.0, (0.0, 0.0, 0.0), laser, "F", hint).state

    open_a = scene(laser, opening=1.0)
    assert [upd(open_a, "A") for _ in range(3)][-1] == "open"
    upd(open_a, "B")  # the planner watches B for a while; A's door closes meanwhile
    assert upd(scene(laser, opening=0.0), "A") == "unknown"  # not A's old "open"


def test_laser_mount_is_composed_with_the_pose():
    assert laser_pose_in_map((1.0, 2.0, math.pi / 2), (0.2, 0.0, 0.0)) == pytest.approx(
        (1.0, 2.2, math.pi / 2)
    )
