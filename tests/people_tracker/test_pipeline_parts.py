"""Static-map and door-zone filters, the pose buffer, CLEAR-MOT bookkeeping, config validation."""

from __future__ import annotations

import numpy as np
import pytest

from services.people_tracker.bench.metrics import ClearMot, Recall
from services.people_tracker.config import PeopleTrackerConfig
from services.people_tracker.core_pipeline import PoseBuffer, door_zone_test, grid_wall_test
from shared.config import ConfigError, load_config
from shared.geometry import SE2


def test_wall_filter_margin_and_unknown():
    g = np.zeros((20, 20), np.int8)
    g[:, 10] = 100  # wall column at x in [0.5, 0.55)
    g[:, 18:] = -1  # unknown at x >= 0.9
    pts = np.array([[0.52, 0.5], [0.62, 0.5], [0.75, 0.5], [0.95, 0.5], [2.0, 0.5]])
    assert grid_wall_test(g, 0.05, (0.0, 0.0), 65).__call__(pts).tolist() == [
        True,
        False,
        False,
        False,
        False,
    ]
    assert grid_wall_test(g, 0.05, (0.0, 0.0), 65, margin_m=0.15)(pts).tolist() == [
        True,
        True,
        False,
        False,
        False,
    ]
    assert grid_wall_test(g, 0.05, (0.0, 0.0), 65, 0.0, unknown_is_wall=True)(pts).tolist() == [
        True,
        False,
        False,
        True,
        False,
    ]


def test_door_zone():
    near = door_zone_test([((0.0, 0.0), (1.2, 0.0))], 0.15)
    pts = np.array([[0.6, 0.1], [0.6, 0.3], [1.3, 0.0], [1.5, 0.0], [-0.1, -0.1]])
    assert near(pts).tolist() == [True, False, True, False, True]


def test_pose_buffer_interpolates_and_limits_age():
    b = PoseBuffer()
    b.add(0, SE2(0.0, 0.0, 3.0))
    b.add(100, SE2(1.0, 2.0, -3.0))  # yaw wraps through pi
    p = b.at(50, 0.5)
    assert abs(p.x - 0.5) < 1e-9 and abs(p.y - 1.0) < 1e-9 and abs(abs(p.yaw) - np.pi) < 1e-6
    assert b.at(100 + int(0.4e9), 0.5) is not None and b.at(100 + int(0.6e9), 0.5) is None
    b.add(50, SE2())  # time went backwards: start over
    assert b.stamps == [50]


def test_clear_mot_counts_switch_miss_fp_and_dont_care():
    m = ClearMot(0.5)
    m.frame({1: (0.0, 0.0), 2: (3.0, 0.0)}, {10: (0.1, 0.0), 20: (3.0, 0.1)})
    m.frame(
        {1: (0.0, 0.0), 2: (3.0, 0.0)},
        {11: (0.1, 0.0), 20: (3.0, 0.1), 30: (6.0, 0.0), 40: (9.0, 0.0)},
        dont_care=[(9.0, 0.2)],
    )
    m.frame({1: (0.0, 0.0)}, {})
    s = m.summary()
    assert (s["gt"], s["id_switches"], s["false_positives"], s["misses"]) == (5, 1, 1, 1)
    assert s["mota"] == pytest.approx(1 - 3 / 5) and s["motp_m"] == pytest.approx(0.1)


def test_recall_by_distance():
    r = Recall(0.5)
    r.frame([(0.0, 1.0, 1.0), (0.0, 5.0, 5.0)], [(0.1, 1.0)])
    assert r.by_distance() == {"0-2m": 1.0, "4-6m": 0.0} and r.recall(6.0) == 0.5


def test_config_errors_name_the_field(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("tracker: {gate_chi2: -3}\n")
    with pytest.raises(ConfigError, match="c.yaml: .*gate_chi2: -3.0 is invalid"):
        load_config(PeopleTrackerConfig, p)
    p.write_text("tracker: {no_such: 1}\n")
    with pytest.raises(ConfigError, match=r"tracker.no_such: unknown field \(fix: use one of"):
        load_config(PeopleTrackerConfig, p)
    p.write_text("yolo_input_size: 300\n")
    with pytest.raises(ConfigError, match="multiple of 32"):
        load_config(PeopleTrackerConfig, p)
    with pytest.raises(ConfigError, match="not found"):
        load_config(PeopleTrackerConfig, tmp_path / "missing.yaml")
    assert (
        load_config(PeopleTrackerConfig, "deploy/params/people_tracker.yaml")
        == PeopleTrackerConfig()
    )


def test_pipeline_fuses_camera_and_legs_into_one_track():
    from services.people_tracker.core_pipeline import PeoplePipeline
    from services.people_tracker.core_yolo import Box, PersonPoint
    from tests.people_tracker.helpers import pose_msg, scan_msg

    pipe = PeoplePipeline(PeopleTrackerConfig(camera_enabled=False))
    box = Box(0, 0, 10, 30, 0.9, 0)
    for k in range(6):
        t = k * 100_000_000
        pipe.on_pose(pose_msg("r1", t, "2", (1.0, 2.0, np.pi / 2)))  # facing +y
        # The camera saw the person 3 m ahead (base frame x = 3), 5 cm off the legs.
        assert pipe.on_camera(
            t, [PersonPoint(3.05, 0.0, 2.9, 1.7, 0.9, box)], SE2(0.1, 0.0, 0.0), 0.5
        )
        tracks = pipe.on_scan(scan_msg("r1", t, (1.0, 2.0, np.pi / 2), [(1.0, 5.0)]))
    (tr,) = tracks
    assert tr.sensors == ["camera", "legs"]
    assert abs(tr.x - 1.0) < 0.06 and abs(tr.y - 5.0) < 0.06
