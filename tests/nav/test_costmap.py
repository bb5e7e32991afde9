"""Costmap layers against hand-made grids: static (with door zones), obstacle (marking and
clearing), inflation (Nav2's cost function), people (proxemic Gaussian), layering and rolling."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.nav.core_costmap import (
    FREE,
    INSCRIBED,
    LETHAL,
    NO_INFORMATION,
    Bounds,
    Costmap2D,
    LayeredCostmap,
    shift_grid,
)
from services.nav.core_costmap_inflation import InflationLayer, PeopleLayer, inflation_cost
from services.nav.core_costmap_layers import ObstacleLayer, StaticLayer, door_zone, speckles
from shared.building import Door

RES = 0.1


def room(h: int = 40, w: int = 60) -> np.ndarray:
    """A walled room of free cells, an unknown strip on the right, one pillar at cells (20, 30)."""
    g = np.zeros((h, w), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = 100
    g[:, -5:] = -1
    g[20, 30] = 100
    return g


def master_for(grid: np.ndarray) -> Costmap2D:
    return Costmap2D(grid.shape[0], grid.shape[1], RES, (0.0, 0.0))


def test_bounds_union_expand_clip():
    b = Bounds(2, 3, 5, 7).union(Bounds(4, 1, 9, 4))
    assert b == Bounds(2, 1, 9, 7)
    assert b.expand(2).clip(8, 100) == Bounds(0, 0, 8, 9)
    assert Bounds.empty().union(b) == b and Bounds(3, 3, 3, 9).is_empty()


def test_shift_grid_keeps_overlap():
    g = np.arange(12, dtype=np.uint8).reshape(3, 4)
    s = shift_grid(g, 1, 2, 99)
    assert s[0, 0] == g[1, 2] and s[1, 1] == g[2, 3]
    assert (s[2, :] == 99).all() and (s[:, 2:] == 99).all()


def test_static_layer_maps_occupied_unknown_free():
    g = room()
    cm = LayeredCostmap(master_for(g), [StaticLayer()])
    st = cm.layer("static")
    st.set_map(g, RES, (0.0, 0.0))
    cm.update((1.0, 1.0, 0.0))
    d = cm.master.data
    assert d[0, 10] == LETHAL and d[20, 30] == LETHAL
    assert d[10, 57] == NO_INFORMATION
    assert d[10, 10] == FREE


def door_room():
    """A room with a wall across it at y = 3.0 and the car of elevator "east" beyond its door."""
    g = room()
    g[30, :] = 100
    door = Door(left=(2.0, 3.0), right=(3.2, 3.0))  # inward normal +y: the car lies above the wall
    st = StaticLayer()
    st.set_map(g, RES, (0.0, 0.0))
    st.set_doors([door_zone("east", door, 1.6, 0.6)])
    cm = LayeredCostmap(master_for(g), [st])
    cm.update((1.0, 1.0, 0.0))
    return g, st, cm


def test_door_zone_lethal_while_closed_free_while_open():
    g, st, cm = door_room()
    d = cm.master.data
    door_cell = (30, 26)  # on the door line, mid door
    car_cell = (35, 26)  # inside the car
    assert d[door_cell] == LETHAL and d[car_cell] == LETHAL
    assert st.set_door_open("east", True)
    b = cm.update((1.0, 1.0, 0.0))
    assert (
        not b.is_empty() and b.r0 >= 25 and b.r1 <= g.shape[0]
    )  # only the door region was rewritten
    assert d[door_cell] == FREE and d[car_cell] == FREE
    assert d[30, 10] == LETHAL  # the wall beside the door stays
    assert not st.set_door_open("east", True)  # no change, nothing to redo
    st.set_door_open("east", False)
    cm.update((1.0, 1.0, 0.0))
    assert d[door_cell] == LETHAL


def test_the_car_the_robot_stands_in_stays_free_when_its_door_closes():
    g, st, cm = door_room()
    g[
        31:, :
    ] = -1  # the shaft behind the wall never seen: unknown in the map (a generated building)
    st.set_map(g, RES, (0.0, 0.0))
    cm.update((1.0, 1.0, 0.0))
    d = cm.master.data
    door_cell, car_cell = (30, 26), (35, 26)
    assert st.set_robot_car("east") and not st.set_robot_car("east")
    cm.update((2.6, 3.5, 0.0))
    assert d[car_cell] == FREE and d[door_cell] == LETHAL  # the closed door still walls it in
    assert st.set_robot_car("")
    cm.update((2.6, 2.0, 0.0))
    assert d[car_cell] == LETHAL


def test_the_open_car_reaches_its_front_wall_beside_the_doorway():
    """The car is free from behind its 0.1 m front wall across its whole width, as the simulator
    carves it: a robot standing off the door's axis can swing its corners there."""
    g, st, cm = door_room()
    g[31:, :] = -1  # the shaft unknown in the map
    st.set_map(g, RES, (0.0, 0.0))
    st.set_door_open("east", True)
    cm.update((1.0, 1.0, 0.0))
    d = cm.master.data
    beside_door = (32, 33)  # (3.35, 3.25): 0.15 m past the door's right end, 0.25 m into the car
    assert d[beside_door] == FREE
    assert d[30, 33] == LETHAL  # the wall line beside the doorway stays a wall
    st.set_door_open("east", False)
    cm.update((1.0, 1.0, 0.0))
    assert d[beside_door] == LETHAL


def test_obstacle_layer_marks_and_clears_along_rays():
    g = np.zeros((40, 60), np.int8)
    ob = ObstacleLayer(obstacle_max_range_m=5.0, raytrace_max_range_m=5.0, speckle_gap_m=0.0)
    cm = LayeredCostmap(master_for(g), [ob])
    ang = np.array([0.0])
    ob.add_scan((1.0, 2.05, 0.0), np.array([2.0]), ang)  # a hit at x = 3.0
    cm.update((1.0, 2.05, 0.0))
    d = cm.master.data
    assert d[20, 30] == LETHAL
    assert (d[20, 11:29] == FREE).all()  # cleared on the way
    assert ob.grid[25, 30] == NO_INFORMATION
    ob.add_scan(
        (1.0, 2.05, 0.0), np.array([np.inf]), ang
    )  # the obstacle left: the ray passes through
    cm.update((1.0, 2.05, 0.0))
    assert d[20, 30] == FREE and ob.grid[20, 30] == FREE
    ob.reset()
    assert (ob.grid == NO_INFORMATION).all()


def test_obstacle_layer_clears_what_the_beams_saw_and_not_the_shadow_or_behind():
    # a 270 degree scan in an 8 m x 8 m grid, a round pillar 1.5 m ahead of the sensor
    g = np.zeros((80, 80), np.int8)
    ob = ObstacleLayer(obstacle_max_range_m=3.0, raytrace_max_range_m=3.0, speckle_gap_m=0.0)
    cm = LayeredCostmap(master_for(g), [ob])
    sensor = (4.05, 4.05, 0.0)
    ang = np.linspace(-0.75 * math.pi, 0.75 * math.pi, 1081)
    cx, cy, radius = 1.5, 0.0, 0.2  # pillar centre in the sensor frame
    b = cx * np.cos(ang) + cy * np.sin(ang)
    disc = b**2 - (cx**2 + cy**2 - radius**2)
    r = np.where(disc >= 0, b - np.sqrt(np.maximum(disc, 0)), np.inf)
    r = np.where((disc >= 0) & (b > 0), r, np.inf)
    ob.add_scan(sensor, r, ang)
    cm.update(sensor[:2] + (0.0,))
    grid = ob.grid
    assert grid[40, 40 + 13] == LETHAL  # the pillar's face, 1.3 m ahead
    assert (grid[40, 41:52] == FREE).all()  # the way to it
    assert (grid[40, 56:70] == NO_INFORMATION).all()  # its shadow
    assert (grid[60, 40] == FREE) and (grid[40, 20] == NO_INFORMATION)  # left in view; behind not
    assert grid[40 + 28, 40] == FREE and grid[40 + 30, 40] == NO_INFORMATION  # 3 m: out of range


def test_obstacle_layer_never_clears_static_walls():
    g = room()
    st, ob = StaticLayer(), ObstacleLayer(speckle_gap_m=0.0)
    st.set_map(g, RES, (0.0, 0.0))
    cm = LayeredCostmap(master_for(g), [st, ob])
    ob.add_scan((1.0, 2.05, 0.0), np.array([np.inf]), np.array([0.0]))  # a ray through the pillar
    cm.update((1.0, 2.05, 0.0))
    assert cm.master.data[20, 30] == LETHAL


def test_speckle_filter_drops_isolated_returns_keeps_walls():
    ang = np.linspace(-0.5, 0.5, 51)
    r = 2.0 / np.cos(ang)  # a wall at x = 2
    r[25] = 0.7  # one spurious short reading
    s = speckles(r, ang, 0.15)
    assert s[25] and s.sum() == 1


def test_inflation_cost_function_matches_nav2():
    d = np.array([0.0, 0.2, 0.3, 0.5, 0.9, 1.5])
    c = inflation_cost(d, inscribed_radius_m=0.3, inflation_radius_m=1.0, cost_scaling_factor=5.0)
    assert c[0] == LETHAL and c[1] == INSCRIBED and c[2] == INSCRIBED
    assert c[3] == int(252 * math.exp(-5.0 * 0.2))
    assert c[4] == int(252 * math.exp(-5.0 * 0.6))
    assert c[5] == 0


def test_inflation_layer_around_a_pillar():
    g = np.zeros((40, 60), np.int8)
    g[20, 30] = 100
    st = StaticLayer()
    st.set_map(g, RES, (0.0, 0.0))
    inf = InflationLayer(
        inscribed_radius_m=0.3,
        circumscribed_radius_m=0.4,
        inflation_radius_m=1.0,
        cost_scaling_factor=5.0,
    )
    cm = LayeredCostmap(master_for(g), [st, inf])
    cm.update((0.5, 0.5, 0.0))
    d = cm.master.data
    assert d[20, 30] == LETHAL
    assert d[20, 33] == INSCRIBED  # 0.3 m away
    assert d[20, 35] == int(252 * math.exp(-5.0 * 0.2))  # 0.5 m away
    assert d[20, 41] == 0  # beyond the inflation radius
    assert d[20, 34] > d[20, 36] > d[20, 38]  # decays with distance
    assert inf.circumscribed_cost == int(252 * math.exp(-5.0 * 0.1))


def test_inflation_does_not_overwrite_unknown_below_inscribed():
    g = np.zeros((20, 20), np.int8)
    g[10, 10] = 100
    g[10, 16:] = -1
    st = StaticLayer()
    st.set_map(g, RES, (0.0, 0.0))
    cm = LayeredCostmap(
        master_for(g),
        [
            st,
            InflationLayer(
                inscribed_radius_m=0.2, circumscribed_radius_m=0.2, inflation_radius_m=1.0
            ),
        ],
    )
    cm.update((0.5, 0.5, 0.0))
    assert cm.master.data[10, 16] == NO_INFORMATION
    g[10, 12] = -1
    st.set_map(g, RES, (0.0, 0.0))
    cm.update((0.5, 0.5, 0.0))
    assert (
        cm.master.data[10, 12] == INSCRIBED
    )  # inside the inscribed radius the robot cannot be, known or not


def test_people_layer_gaussian_stretched_ahead_of_a_walker():
    g = np.zeros((60, 60), np.int8)
    pl = PeopleLayer(
        amplitude=200.0, sigma_m=0.4, sigma_side_m=0.4, velocity_factor=1.0, person_radius_m=0.2
    )
    cm = LayeredCostmap(master_for(g), [pl])
    pl.set_people(np.array([[3.05, 3.05, 1.0, 0.0]]))  # walking +x at 1 m/s
    cm.update((0.5, 0.5, 0.0))
    d = cm.master.data
    assert d[30, 30] == LETHAL  # the body
    ahead, behind, side = d[30, 36], d[30, 24], d[36, 30]  # 0.6 m ahead, behind, beside
    assert ahead == int(200 * math.exp(-0.36 / (2 * 0.8**2)))
    assert behind == int(200 * math.exp(-0.36 / (2 * 0.4**2)))
    assert ahead > behind and ahead > side
    pl.set_people(np.array([[1.05, 1.05, 0.0, 0.0]]))  # moved away: the old costs go
    cm.update((0.5, 0.5, 0.0))
    assert d[30, 36] == 0 and d[10, 10] == LETHAL


def test_rolling_window_follows_robot_and_keeps_obstacles_in_place():
    ob = ObstacleLayer(speckle_gap_m=0.0)
    cm = LayeredCostmap(Costmap2D(40, 40, RES, (0.0, 0.0)), [ob], rolling=True)
    cm.update((2.0, 2.0, 0.0))
    assert cm.master.origin_xy == pytest.approx((0.0, 0.0))
    ob.add_scan((2.0, 2.05, 0.0), np.array([1.0]), np.array([0.0]))  # obstacle at (3.0, 2.05)
    cm.update((2.0, 2.0, 0.0))
    cm.update((2.5, 2.0, 0.0))  # robot moved 0.5 m in x
    assert cm.master.origin_xy == pytest.approx((0.5, 0.0))
    rc = cm.master.world_to_cell(np.array([3.05, 2.05]))
    assert cm.master.data[rc[0], rc[1]] == LETHAL


def test_layer_order_from_list():
    g = np.zeros((20, 20), np.int8)
    g[10, 10] = 100
    st = StaticLayer()
    st.set_map(g, RES, (0.0, 0.0))
    infl = InflationLayer(
        inscribed_radius_m=0.2, circumscribed_radius_m=0.2, inflation_radius_m=0.6
    )
    before = LayeredCostmap(
        master_for(g), [infl, st]
    )  # inflation first: the static layer overwrites it
    before.update((0.5, 0.5, 0.0))
    assert before.master.data[10, 12] == FREE
    st2 = StaticLayer()
    st2.set_map(g, RES, (0.0, 0.0))
    after = LayeredCostmap(
        master_for(g),
        [
            st2,
            InflationLayer(
                inscribed_radius_m=0.2, circumscribed_radius_m=0.2, inflation_radius_m=0.6
            ),
        ],
    )
    after.update((0.5, 0.5, 0.0))
    assert after.master.data[10, 12] == INSCRIBED
