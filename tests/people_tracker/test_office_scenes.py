"""The pipeline on the generated office building, fed by the hw_bridge World in-process (legs
only): a corridor drive past furniture, doorways and the elevators with a localizer's pose error
makes no people; real walkers there are still tracked; a person in an open car is not a wall."""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
import pytest

from services.people_tracker.bench import office as bench_office
from services.people_tracker.config import PeopleTrackerConfig
from services.people_tracker.core_pipeline import PeoplePipeline
from shared.building import load_building
from tests.people_tracker.helpers import pose_msg


@pytest.fixture(scope="module")
def office(tmp_path_factory):
    from services.hw_bridge.generator import generate_building

    return generate_building(tmp_path_factory.mktemp("office") / "building", floors=2, seed=1)


def _args(**kw) -> argparse.Namespace:
    a = dict(
        floor="2",
        seed=3,
        spawn_radius_m=6.0,
        camera_hz=5.0,
        pose_noise_m=0.05,
        pose_noise_rad=0.015,
        stop_s=4.0,
        office_duration_s=24.0,
    )
    a.update(kw)
    return argparse.Namespace(**a)


def _cfg() -> PeopleTrackerConfig:
    return replace(PeopleTrackerConfig(), camera_enabled=False)


@pytest.mark.slow  # 20-50 s of simulated office with the camera detector
def test_corridor_with_furniture_and_no_people_makes_no_track(office):
    cfg = _cfg()
    rec = bench_office.record(
        _args(seed=1, office_duration_s=30.0), office, 0, 0, None, cfg, lambda m: None
    )
    assert rec.duration_s >= 29.0 and not rec.frames[0].truth
    out = bench_office.evaluate([rec], cfg)
    assert (
        out["max_track_id"] == 0 and out["false_tracks_per_min"] == 0.0
    )  # not one confirmed track in 30 s
    # The same drive without the alignment and the structure test: walls, corners and jambs
    # become people.
    naive = bench_office.evaluate([rec], replace(cfg, wall_align=False, structure_point_m=0.0))
    assert naive["false_tracks_per_min"] >= 4.0


@pytest.mark.slow  # 20-50 s of simulated office with the camera detector
def test_walkers_among_furniture_are_still_tracked(office):
    cfg = _cfg()
    rec = bench_office.record(_args(seed=5), office, 3, 0, None, cfg, lambda m: None)
    out = bench_office.evaluate([rec], cfg)
    assert out["gt_5m"] > 150  # people were near the robot and in view a good part of the run
    assert out["recall_5m"] >= 0.85 and out["precision"] >= 0.9
    assert out["false_tracks_per_min"] == 0.0


def test_person_in_open_car_is_not_in_a_wall(office):
    b = load_building(office)
    pipe = PeoplePipeline(_cfg(), b)
    pipe.on_pose(pose_msg("r1", 1, "2", (0.0, 0.0, 0.0)))
    door = b.elevators["A"].stops["2"]
    n, c = np.array(door.inward_normal), np.array(door.center)
    inside = c + 0.7 * n  # the middle of the car (the map shows the shaft there: never-seen space)
    shaft = c + 0.7 * n + 1.6 * np.array(door.along)  # beside the car: still a wall
    m = b.load_map("2")
    assert m.value_at(*inside) == -1  # unknown counts as wall (wall_unknown_is_wall)
    assert pipe.tracker.in_wall(np.array([inside, shaft])).tolist() == [False, True]
    naive = PeoplePipeline(replace(_cfg(), carve_cars=False), b)
    naive.on_pose(pose_msg("r1", 1, "2", (0.0, 0.0, 0.0)))
    assert naive.tracker.in_wall(np.array([inside])).tolist() == [True]
