"""``liftnav sim snapshot`` and the reusable ``draw_floor``."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from services.hw_bridge.generator import generate_building
from services.hw_bridge.snapshot import ElevatorView, draw_floor
from shared.building import load_building
from shared.cli import main


@pytest.fixture(scope="module")
def small_building(tmp_path_factory):
    return generate_building(tmp_path_factory.mktemp("snap"), floors=2, seed=1)


def test_snapshot_command_writes_a_picture_of_the_floor(small_building, tmp_path) -> None:
    out = tmp_path / "f2.png"
    rc = main(
        [
            "sim",
            "snapshot",
            "--building",
            str(small_building),
            "--floor",
            "2",
            "--out",
            str(out),
            "--seconds",
            "2",
        ]
    )
    assert rc == 0
    im = np.asarray(Image.open(out).convert("RGB"))
    assert 600 <= im.shape[1] <= 1300 and im.shape[0] > 300
    colours = {tuple(c) for c in im.reshape(-1, 3)[::7]}
    assert len(colours) > 20
    blue = (im[..., 2] > 150) & (im[..., 0] < 80)  # the robot
    red = (im[..., 0] > 180) & (im[..., 1] < 80) & (im[..., 2] < 80)  # people
    assert blue.sum() > 30 and red.sum() > 10
    assert (im == 255).all(axis=-1).mean() > 0.2  # free space


def test_snapshot_rejects_an_unknown_floor(small_building, tmp_path, capsys) -> None:
    rc = main(
        [
            "sim",
            "snapshot",
            "--building",
            str(small_building),
            "--floor",
            "9",
            "--out",
            str(tmp_path / "x.png"),
        ]
    )
    assert rc == 2 and "unknown floor" in capsys.readouterr().err


def test_draw_floor_marks_robot_people_rays_tracks_and_elevator(small_building) -> None:
    b = load_building(small_building)
    fmap = b.load_map("1")
    e = b.elevators["A"]
    door = e.stops["1"]
    x, y, yaw = b.floors["1"].locations["elevator_A_front"]
    view = ElevatorView(
        "A",
        door.left,
        door.right,
        door.car_polygon(e.car_width_m, e.car_depth_m),
        0.5,
        True,
        "A f1",
    )
    rays = ((x, y), np.array([[x + 2.0, y], [x, y + 2.0]]))
    plain = np.asarray(draw_floor(fmap, scale=1.0))
    im = np.asarray(
        draw_floor(
            fmap,
            [(x - 1, y, yaw), (x, y, yaw)],
            [(x + 1.0, y + 0.5, 0.0)],
            rays,
            [view],
            tracks={3: np.array([[x, y - 1], [x + 1, y - 1]])},
            scale=1.0,
        )
    )
    assert im.shape == plain.shape
    changed = np.any(im != plain, axis=-1)
    assert 200 < changed.sum() < 0.2 * changed.size
