"""A small hand-made two-floor building with one elevator, each floor in its own frame."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from shared.building import FloorMap, save_ros_map


def _room_map(origin_x: float) -> FloorMap:
    """20 x 13 m grid; a free room x in [0.5, 19.5], y in [0.5, 9.9] (in the frame where
    origin_x = 0)."""
    res = 0.05
    g = np.full((260, 400), 100, np.int8)
    g[10:198, 10:390] = 0  # rows 10..197: y 0.5 .. 9.9
    return FloorMap(g, res, (origin_x, 0.0, 0.0))


@pytest.fixture
def tiny_building(tmp_path):
    for fid, ox in (("1", 0.0), ("2", -1.0)):
        save_ros_map(_room_map(ox), tmp_path / f"maps/{fid}.yaml")
    b = {
        "name": "tiny",
        "floor_height_m": 4.0,
        "reference_floor": "1",
        "floors": [
            {
                "id": "1",
                "level": 1,
                "map": "maps/1.yaml",
                "locations": {"hall": [9.1, 8.0, 1.5708], "far": [3.0, 3.0, 0.0]},
            },
            {
                "id": "2",
                "level": 2,
                "map": "maps/2.yaml",
                "locations": {"hall": [8.1, 8.0, 1.5708]},
            },
        ],
        "elevators": [
            {
                "id": "lift",
                "car_width_m": 2.0,
                "car_depth_m": 1.8,
                "stops": {
                    "1": {"door": [[8.5, 9.9], [9.7, 9.9]]},
                    "2": {"door": [[7.5, 9.9], [8.7, 9.9]]},
                },
            }
        ],
    }
    path = tmp_path / "building.yaml"
    path.write_text(yaml.safe_dump(b))
    sim = tmp_path / "sim.yaml"
    sim.write_text(
        yaml.safe_dump(
            {
                "seed": 5,
                "people": {"per_floor": 0},
                "robot": {"start": "1:hall"},
                "lidar": {"noise_m": 0.0, "dropout": 0.0},
                "camera": {"enabled": False},
            }
        )
    )
    return path, sim
