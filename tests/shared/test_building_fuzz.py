"""Building and map loaders never raise anything but BuildingError, and `liftnav building check`
never prints a traceback: the cases of issue 16 one by one, then hypothesis with random YAML
trees (shaped like a building file or not) and random map yaml + image headers."""

from __future__ import annotations

import contextlib
import io
import struct
import tempfile
import zlib
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shared.building import BuildingError, load_building
from shared.building_check import check_building
from shared.cli import main as liftnav
from tests.conftest import GDC

FLOOR = {"id": "2", "level": 2, "map": "maps/2/2.yaml", "locations": {"a": [4.05, -5.15, 3.0]}}


def _building(
    root: Path,
    floor_changes: dict | None = None,
    map_changes: dict | None = None,
    image: bytes | None = None,
) -> Path:
    """The GDC floor 2 as a one-floor building under root, with the floor entry or its map yaml
    changed."""
    (root / "maps/2").mkdir(parents=True)
    meta = yaml.safe_load((GDC / "maps/2/2.yaml").read_text())
    (root / "maps/2/2.png").write_bytes((GDC / "maps/2/2.png").read_bytes())
    if image is not None:
        (root / "maps/2/big.pgm").write_bytes(image)
        meta["image"] = "big.pgm"
    meta.update(map_changes or {})
    (root / "maps/2/2.yaml").write_text(yaml.safe_dump(meta))
    b = {"name": "t", "floors": [{**FLOOR, **(floor_changes or {})}]}
    (root / "building.yaml").write_text(yaml.safe_dump(b))
    return root / "building.yaml"


CASES = {
    "features_list": ({"features": [1, 2]}, None, None, "floors[2].features"),
    "locations_list": ({"locations": ["a", "b"]}, None, None, "floors[2].locations"),
    "map_is_a_folder": ({"map": "maps/2"}, None, None, "is a folder"),
    "negate_yes_please": (None, {"negate": "yes_please"}, None, "negate"),
    "free_thresh_low": (None, {"free_thresh": "low"}, None, "free_thresh"),
    "pgm_claims_20000x20000": (
        None,
        None,
        b"P5\n20000 20000\n255\n" + bytes(4096),
        "cells a map may have",
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_building_check_names_the_problem_in_one_line(name, tmp_path, capsys):
    floor, meta, image, needle = CASES[name]
    path = _building(tmp_path, floor, meta, image)
    assert liftnav(["building", "check", str(path)]) == 1
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err and err == ""
    errors = [line for line in out.splitlines() if needle in line]
    assert errors and all(line.startswith(str(path)) for line in errors)
    with pytest.raises(BuildingError):
        load_building(path).load_map("2")


# -- hypothesis -----------------------------------------------------------------------------------
scalars = (
    st.none() | st.booleans() | st.integers(-(2**70), 2**70) | st.floats() | st.text(max_size=8)
)
trees = st.recursive(
    scalars,
    lambda c: (
        st.lists(c, max_size=3)
        | st.dictionaries(st.text(max_size=6) | st.integers(), c, max_size=3)
    ),
    max_leaves=12,
)
maybe = lambda s: s | trees  # noqa: E731 - a plausible value or any tree
point = st.lists(st.floats(-30, 30), min_size=2, max_size=3)
floors = st.fixed_dictionaries(
    {},
    optional={
        "id": maybe(st.sampled_from(["2", "3", 2])),
        "level": maybe(st.integers(0, 3)),
        "map": maybe(st.sampled_from(["m.yaml", "maps/2/2.yaml", "nope.yaml", ".", "maps"])),
        "features": maybe(st.dictionaries(st.text(max_size=4), maybe(point), max_size=3)),
        "locations": maybe(st.dictionaries(st.text(max_size=4), maybe(point), max_size=3)),
        "to_reference": trees,
        "height_m": trees,
    },
)
elevators = st.fixed_dictionaries(
    {},
    optional={
        "id": maybe(st.sampled_from(["east", ""])),
        "car_width_m": trees,
        "car_depth_m": trees,
        "stops": maybe(
            st.dictionaries(
                st.sampled_from(["2", "3", "9"]),
                maybe(st.fixed_dictionaries({"door": maybe(st.lists(point, max_size=3))})),
                max_size=2,
            )
        ),
    },
)
buildings = trees | st.fixed_dictionaries(
    {},
    optional={
        "name": maybe(st.just("b")),
        "floor_height_m": trees,
        "pressure_per_floor_pa": trees,
        "reference_floor": maybe(st.sampled_from(["2", "3"])),
        "floors": maybe(st.lists(maybe(floors), max_size=3)),
        "elevators": maybe(st.lists(maybe(elevators), max_size=2)),
    },
)
map_metas = trees | st.fixed_dictionaries(
    {"image": maybe(st.sampled_from(["img", "nope.pgm"]))},
    optional={
        "resolution": maybe(st.floats(-1, 1)),
        "origin": maybe(st.lists(st.floats(-50, 50), min_size=3, max_size=3)),
        "negate": trees,
        "occupied_thresh": maybe(st.floats(0, 1)),
        "free_thresh": maybe(st.floats(0, 1)),
        "mode": maybe(st.sampled_from(["trinary", "scale", "raw"])),
    },
)


def _png_header(w: int, h: int, depth: int, color: int) -> bytes:
    ihdr = struct.pack(">IIBBBBB", w, h, depth, color, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + struct.pack(">I", 13)
        + b"IHDR"
        + ihdr
        + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
    )


dims = st.integers(0, 30_000)
images = st.one_of(
    st.builds(
        lambda w, h, mx, body: b"P5\n%d %d\n%d\n" % (w, h, mx) + body,
        dims,
        dims,
        st.integers(0, 70_000),
        st.binary(max_size=64),
    ),
    st.builds(
        lambda w, h, body: b"P5\n%d %d\n255\n" % (w, h) + body,
        st.integers(1, 40),
        st.integers(1, 40),
        st.binary(max_size=2000),
    ),
    st.builds(
        lambda w, h, d, c, body: _png_header(w, h, d, c) + body,
        dims,
        dims,
        st.sampled_from([1, 8, 16]),
        st.sampled_from([0, 2, 3, 6]),
        st.binary(max_size=64),
    ),
    st.binary(max_size=200),
)


def _dump(path: Path, tree: object) -> None:
    try:
        path.write_text(yaml.safe_dump(tree, allow_unicode=True))
    except (yaml.YAMLError, UnicodeEncodeError):  # a tree YAML cannot even write (a lone surrogate)
        path.write_text(repr(tree))


FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(building=buildings, meta=map_metas, image=images)
def test_random_buildings_and_maps_give_building_error_or_a_clean_check(building, meta, image):
    with tempfile.TemporaryDirectory() as d:
        root = Path(d)
        (root / "maps/2").mkdir(parents=True)
        (root / "maps/2/2.yaml").write_text((GDC / "maps/2/2.yaml").read_text())
        (root / "maps/2/2.png").write_bytes((GDC / "maps/2/2.png").read_bytes())
        _dump(root / "m.yaml", meta)
        (root / "img").write_bytes(image)
        _dump(root / "building.yaml", building)
        problems = check_building(root / "building.yaml")
        assert all("\n" not in str(p) for p in problems)
        try:
            b = load_building(root / "building.yaml")
        except BuildingError:
            return
        for fid in b.floors:
            try:
                b.load_map(fid)
            except BuildingError:
                pass
        with contextlib.redirect_stdout(io.StringIO()):
            assert liftnav(["building", "check", str(root / "building.yaml")]) in (0, 1)


@FUZZ
@given(meta=map_metas, image=images)
def test_random_map_yaml_and_image_headers_give_building_error_or_a_map(meta, image):
    from shared.rosmap import FloorMap, load_ros_map

    with tempfile.TemporaryDirectory() as d:
        root = Path(d)
        _dump(root / "m.yaml", meta)
        (root / "img").write_bytes(image)
        try:
            m = load_ros_map(root / "m.yaml")
        except BuildingError as exc:
            assert exc.problems and all("\n" not in str(p) for p in exc.problems)
            return
        assert isinstance(m, FloorMap) and m.grid.dtype.name == "int8"
