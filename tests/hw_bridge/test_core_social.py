"""The crowd's social-force step beside robots, walls and closed doors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.hw_bridge.core_world import World


@pytest.mark.parametrize("squeezing", [False, True])
def test_nobody_walks_into_a_standing_robot_or_a_turning_ones_corners(tiny_building, squeezing):
    """Two people walk straight at a robot's side and at its rear corner, past it to a goal
    beyond: their centres stop outside the footprint by their radius (a squeezer by 0.2 m), and
    outside the circle its corners sweep while it turns (bench faults seed 300: a boarder walked
    in behind a robot turning in the car and its rear corner swung into them)."""
    from services.hw_bridge.core_people import Person, RobotBody
    from services.hw_bridge.core_social import social_step_building

    b, s = tiny_building
    w = World.from_files(b, s)
    grids = w.crowd.grids
    for turning, limit_m in ((0.0, 0.0), (0.6, math.hypot(0.3, 0.3) - 0.3)):
        robot = RobotBody(3.0, 3.0, 0.0, 0.3, 0.3, turning)
        people = [
            Person(1, "1", 3.0, 2.0, 1.2, 1.7, (0, 0, 0), (0, 0, 0), (0, 0, 0)),
            Person(2, "1", 2.2, 2.2, 1.2, 1.7, (0, 0, 0), (0, 0, 0), (0, 0, 0)),
        ]
        goals = np.array([[3.0, 4.0], [3.8, 3.8]])
        squeeze = np.full(2, squeezing)
        closest = np.inf
        for _ in range(100):
            social_step_building(grids, people, goals, {"1": [robot]}, 0.25, 0.04, squeeze)
            xy = np.array([[p.x, p.y] for p in people])
            closest = min(closest, float(robot.gap(xy[:, 0], xy[:, 1]).min()))
        keep = 0.2 if squeezing and not turning else 0.25
        assert closest >= keep - 1e-9, (turning, closest)
        if turning:  # the swept circle is the gap: the corners are limit_m beyond the sides
            xy = np.array([[p.x, p.y] for p in people])
            sides = RobotBody(3.0, 3.0, 0.0, 0.3, 0.3).gap(xy[:, 0], xy[:, 1])
            assert sides.min() >= 0.25 + limit_m - 1e-9


def test_a_step_into_a_closed_door_or_a_wall_keeps_its_part_along_it():
    from services.hw_bridge.core_social import _along_obstacles

    door = np.array([[[0.0, 0.0], [1.0, 0.0]], [[np.nan, np.nan], [np.nan, np.nan]]])
    pos = np.array([[0.5, -0.1], [5.0, 5.0]])  # at the door; far from it, beside a wall
    step = np.array([[0.03, 0.04], [0.03, 0.04]])
    wall_grad = np.array([[0.0, -1.0], [-1.0, 0.0]])  # clearance grows away from y=0 / x=5.x
    out = _along_obstacles(pos, step, np.array([0, 0]), wall_grad, (door, np.array([0, 0])))
    assert out[0] == pytest.approx([0.03, 0.0])  # along the door's panel line
    assert out[1] == pytest.approx([0.0, 0.04])  # along the wall
    out = _along_obstacles(pos, -step, np.array([0, 0]), wall_grad, None)
    assert out[1] == pytest.approx([-0.03, -0.04])  # a step away from the wall is kept whole
