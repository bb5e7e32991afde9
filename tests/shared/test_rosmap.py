"""ROS map_server modes against hand-made tiny images (values as map_server computes them)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from PIL import Image

from shared.rosmap import BuildingError, FloorMap, load_ros_map, save_ros_map

# Top row first, as in the image file: 0 black, 254 white, 205 grey, 100 darkish, 180 lightish.
PIX = np.array([[0, 254, 205], [100, 180, 254]], np.uint8)


def _map(tmp_path, pix=PIX, ext="pgm", mode_img="L", alpha=None, **meta):
    img = tmp_path / f"m.{ext}"
    if alpha is not None:
        Image.fromarray(np.dstack([pix, pix, pix, alpha]).astype(np.uint8), "RGBA").save(img)
    else:
        Image.fromarray(pix, mode_img).save(img)
    y = {
        "image": img.name,
        "resolution": 0.1,
        "origin": [-1.0, 2.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        **meta,
    }
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(y))
    return load_ros_map(tmp_path / "m.yaml")


def test_trinary_pgm_rows_flipped_bottom_first(tmp_path):
    m = _map(tmp_path)
    # p = (255 - v) / 255: 0 -> 1.0 occ, 254 -> 0.004 free, 205 -> 0.196 (not < free) unknown,
    # 100 -> 0.61 unknown, 180 -> 0.29 unknown.
    assert m.grid.tolist() == [[-1, -1, 0], [100, 0, -1]]
    assert m.resolution_m == 0.1 and m.origin == (-1.0, 2.0, 0.0)
    assert m.value_at(-0.95, 2.05) == -1  # bottom-left cell is the image's bottom-left pixel (100)
    assert m.value_at(-0.95, 2.15) == 100  # top-left pixel
    assert m.value_at(5.0, 5.0) == -1


def test_negate_inverts_occupancy(tmp_path):
    m = _map(tmp_path, negate=1)
    # p = v / 255: 0 -> free, 254 -> occupied, 205 -> 0.80 occupied.
    assert m.grid.tolist() == [[-1, 100, 100], [0, 100, 100]]


def test_scale_mode_maps_between_thresholds_linearly(tmp_path):
    m = _map(tmp_path, mode="scale")
    p = (255 - 100) / 255
    mid = int(np.rint(99 * (p - 0.196) / (0.65 - 0.196)))
    p2 = (255 - 180) / 255
    mid2 = int(np.rint(99 * (p2 - 0.196) / (0.65 - 0.196)))
    assert m.grid.tolist() == [
        [mid, mid2, 0],
        [100, 0, 1],
    ]  # 205 -> p == free_thresh -> clipped to 1


def test_raw_mode_is_the_pixel_value(tmp_path):
    pix = np.array([[0, 50, 100, 101, 255]], np.uint8)
    m = _map(tmp_path, pix=pix, mode="raw")
    assert m.grid.tolist() == [[0, 50, 100, -1, -1]]


def test_png_alpha_transparent_is_unknown(tmp_path):
    alpha = np.array([[255, 0, 255], [255, 255, 255]], np.uint8)
    m = _map(tmp_path, ext="png", alpha=alpha)
    assert m.grid.tolist() == [[-1, -1, 0], [100, -1, -1]]  # the transparent white pixel is unknown


def test_png_gray_matches_pgm(tmp_path):
    assert _map(tmp_path, ext="png").grid.tolist() == [[-1, -1, 0], [100, 0, -1]]


def test_save_then_load_round_trips_trinary(tmp_path):
    grid = np.array([[0, 100, -1], [-1, 0, 0]], np.int8)
    save_ros_map(FloorMap(grid, 0.05, (1.0, 2.0, 0.0)), tmp_path / "out.yaml")
    back = load_ros_map(tmp_path / "out.yaml")
    assert back.grid.tolist() == grid.tolist() and back.origin == (1.0, 2.0, 0.0)


@pytest.mark.parametrize(
    ("meta", "field"),
    [
        ({"resolution": -1}, "resolution"),
        ({"mode": "fancy"}, "mode"),
        ({"image": "nothere.pgm"}, "image"),
        ({"occupied_thresh": 0.1}, "occupied_thresh/free_thresh"),
    ],
)
def test_bad_map_yaml_names_the_field(tmp_path, meta, field):
    with pytest.raises(BuildingError) as e:
        _map(tmp_path, **meta)
    p = e.value.problems[0]
    assert p.field == field and p.file.endswith("m.yaml") and p.fix


def test_missing_key_is_named(tmp_path):
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.05\n")
    with pytest.raises(BuildingError) as e:
        load_ros_map(tmp_path / "m.yaml")
    assert e.value.problems[0].field == "origin"
