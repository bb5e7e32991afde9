"""Car occupancy summary: counting, free area, doorway, people coming out, view check."""

from __future__ import annotations

import math

import numpy as np

from services.people_tracker.core_car_occupancy import (
    CarParams,
    car_in_view,
    car_occupancy,
    points_in_polygon,
)
from shared.building import Door
from shared.msgs import Track

DOOR = Door((0.0, 0.0), (1.2, 0.0))  # car lies at y > 0 (inward normal +y)
POLY = DOOR.car_polygon(2.0, 1.8)
P = CarParams()


def test_polygon_geometry():
    assert points_in_polygon(np.array([[0.6, 0.9], [0.6, -0.5], [2.0, 0.9]]), POLY).tolist() == [
        True,
        False,
        False,
    ]


def test_empty_car_has_full_area():
    occ = car_occupancy("east", [], POLY, DOOR.left, DOOR.right, P)
    assert (
        occ.observed
        and occ.people_in_car == 0
        and not occ.doorway_blocked
        and not occ.someone_exiting
    )
    assert abs(occ.free_area_m2 - 3.6) < 0.1


def test_two_people_inside_and_one_in_doorway_coming_out():
    tracks = [
        Track(id=1, x=0.2, y=1.3),
        Track(id=2, x=1.0, y=1.4),
        Track(id=3, x=0.6, y=0.1, vx=0.0, vy=-0.6),
    ]
    occ = car_occupancy("east", tracks, POLY, DOOR.left, DOOR.right, P)
    assert occ.people_in_car == 3 - 0  # the doorway person at y=0.1 is inside the car too
    assert occ.doorway_blocked and occ.someone_exiting
    # Three discs of 0.3 m (0.28 m^2 each, partly clipped) taken out of 3.6 m^2.
    assert 2.7 < occ.free_area_m2 < 3.0


def test_person_walking_in_is_not_exiting_and_hall_person_not_in_car():
    tracks = [Track(id=1, x=0.6, y=-0.2, vy=0.8), Track(id=2, x=0.6, y=-1.5, vy=-1.0)]
    occ = car_occupancy("east", tracks, POLY, DOOR.left, DOOR.right, P)
    assert occ.people_in_car == 0 and occ.doorway_blocked and not occ.someone_exiting
    assert abs(occ.free_area_m2 - 3.6) < 0.1


def test_obstacle_points_take_area_but_car_walls_do_not():
    walls = np.array(
        [[x, 1.8] for x in np.linspace(-0.4, 1.6, 40)]
    )  # back wall on the polygon edge
    cart = np.array([[0.5 + dx, 1.0 + dy] for dx in (-0.1, 0.0, 0.1) for dy in (-0.1, 0.0, 0.1)])
    occ = car_occupancy(
        "east", [], POLY, DOOR.left, DOOR.right, P, obstacles_xy=np.vstack([walls, cart])
    )
    assert 3.6 - 0.3 < occ.free_area_m2 < 3.6 - 0.08


def test_car_in_view():
    assert car_in_view((0.6, -2.0, math.pi / 2), DOOR.center, P)
    assert not car_in_view((0.6, -2.0, -math.pi / 2), DOOR.center, P)  # facing away
    assert not car_in_view((0.6, -9.0, math.pi / 2), DOOR.center, P)  # too far
