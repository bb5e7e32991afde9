"""The synthetic building generator: valid files, truth transforms consistent with the maps."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from services.hw_bridge.generator import generate_building, load_truth
from shared.building import load_building
from shared.building_check import check_building
from tests.conftest import REPO


@pytest.fixture(scope="module")
def building(tmp_path_factory):
    out = tmp_path_factory.mktemp("office")
    return generate_building(out, floors=4, seed=5)


def test_generated_building_passes_check(building) -> None:
    assert [p for p in check_building(building) if p.severity == "error"] == []
    b = load_building(building)
    assert list(b.floors) == ["1", "2", "3", "4"] and [f.level for f in b.floors.values()] == [
        1,
        2,
        3,
        4,
    ]
    assert set(b.elevators) == {"A", "B"} and all(
        set(e.stops) == set(b.floors) for e in b.elevators.values()
    )
    assert b.floor_height_m == 4.0
    raw = yaml.safe_load(building.read_text())
    assert all("to_reference" not in f for f in raw["floors"])  # the robot is not told the truth
    for fid, f in b.floors.items():
        assert "elevator_A_front" in f.locations and f"office_{fid}01" in f.locations
        assert sum(k.startswith(f"office_{fid}") for k in f.locations) >= 10
        assert len(f.features) >= 4


def test_truth_maps_door_corners_and_features_of_every_floor_onto_each_other(building) -> None:
    b = load_building(building)
    truth = load_truth(building.parent / "sim_truth.yaml")
    assert truth["1"].x == 0 and truth["1"].y == 0 and truth["1"].yaw == 0
    yaws = [t.yaw for t in truth.values()]
    assert max(abs(y) for y in yaws) > math.radians(2)  # the frames really differ
    ref = b.features("1")
    for fid in b.floors:
        feats = b.features(fid)
        for name, p in feats.items():
            q = truth[fid].apply(np.array(p))
            assert np.linalg.norm(q - np.array(ref[name])) < 1e-3, (fid, name)


def test_locations_are_free_and_the_shaft_is_walled_and_unknown_behind_the_door(building) -> None:
    b = load_building(building)
    for fid, f in b.floors.items():
        m = b.load_map(fid)
        for name, (x, y, _) in f.locations.items():
            assert m.value_at(x, y) == 0, (fid, name)
        for e in b.elevators.values():
            d = e.stops[fid]
            nx, ny = d.inward_normal
            cx, cy = d.center
            assert (
                m.value_at(cx + 0.05 * nx, cy + 0.05 * ny) == 100
            )  # the door line is a wall (mapped closed)
            assert (
                m.value_at(cx + 0.5 * nx, cy + 0.5 * ny) == -1
            )  # the shaft behind it was never seen
            assert m.value_at(cx - 0.6 * nx, cy - 0.6 * ny) == 0  # hallway side


def test_same_seed_same_building(tmp_path) -> None:
    a = generate_building(tmp_path / "a", floors=2, seed=9)
    c = generate_building(tmp_path / "c", floors=2, seed=9)
    assert a.read_text() == c.read_text()
    assert (a.parent / "maps/2/2.pgm").read_bytes() == (c.parent / "maps/2/2.pgm").read_bytes()
    with pytest.raises(ValueError, match="floors"):
        generate_building(tmp_path / "x", floors=0)


def test_offices_the_robot_cannot_reach_are_not_named(tmp_path) -> None:
    """A desk across the room of seed 106's floor 5 cuts office_505 off from the lobby: it is not
    named, the other offices keep their numbers, and nav finds a path to every office still
    named."""
    from services.nav.config import NavConfig
    from services.nav.navigator import Navigator
    from shared.config import load_config
    from shared.msgs import NavGoal, OccupancyGrid, Odometry, PoseEstimate
    from shared.msgs.base import Pose2D

    b = load_building(generate_building(tmp_path / "b", floors=5, seed=106))
    f = b.floors["5"]
    assert "office_505" not in f.locations and {"office_504", "office_506"} <= set(f.locations)
    m = b.load_map("5")
    ctrl = Navigator(
        load_config(NavConfig, REPO / "deploy" / "params" / "nav.yaml"), b, np.random.default_rng(0)
    )
    ctrl.on_odom(Odometry(pose=Pose2D(0.0, 0.0, 0.0)))
    ctrl.on_initial_pose(
        PoseEstimate(
            floor_id="5",
            pose=Pose2D(*f.locations["lobby"]),
            covariance=list(np.diag([1e-4, 1e-4, 1e-5]).ravel()),
        )
    )
    ctrl.on_map(
        OccupancyGrid(
            building=b.name,
            floor_id="5",
            resolution_m=m.resolution_m,
            origin=Pose2D(*m.origin),
            data=m.grid,
            version=1,
        )
    )
    for name, (x, y, yaw) in f.locations.items():
        reply = ctrl.handle_goal(NavGoal(goal_id=name, floor_id="5", x=x, y=y, yaw=yaw), 0)
        assert reply.accepted, f"{name}: {reply.reason}"
