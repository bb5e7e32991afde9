"""nav's node fed the messages that used to kill it (issue 16): a scan with a NaN angle increment
(ValueError in the costmap layers), a map of resolution 0 (ZeroDivisionError in the costmaps),
a 2-D ``ranges`` array and a zlib bomb. Each is counted as a decode error and the node goes on
localizing and accepting goals on the map it had."""

from __future__ import annotations

import tracemalloc

import msgspec
import numpy as np
import pytest

from shared import keys
from shared.building import load_building
from shared.codec import encode
from shared.fuzz_payloads import zlib_zeros
from shared.msgs import LaserScan, NavGoal, OccupancyGrid, Pose2D
from shared.sample_traffic import scan
from tests.conftest import GDC_BUILDING
from tests.nav.test_node import R, ask, make


@pytest.fixture(scope="module")
def gdc():
    b = load_building(GDC_BUILDING)
    m = b.load_map("3")
    return b, OccupancyGrid(
        building=b.name,
        floor_id="3",
        resolution_m=m.resolution_m,
        origin=Pose2D(*m.origin),
        data=m.grid,
        version=1,
    )


GOOD_GOAL = NavGoal(goal_id="g", floor_id="3", x=-1.05, y=-12.3)


def _scan(**changes) -> LaserScan:
    return msgspec.structs.replace(scan(np.random.default_rng(0), 2_000_000_000, R, 541), **changes)


def _bomb(grid) -> bytes:
    """The map's payload with its cells replaced by 389 kB of zlib that inflates to 400 MB."""
    raw = msgspec.msgpack.decode(encode(grid))
    h, w = grid.data.shape
    raw["data"] = {
        "dtype": "|i1",
        "shape": [h, w],
        "data": zlib_zeros(400_000_000),
        "codec": "zlib",
    }
    return msgspec.msgpack.encode(raw)


def _bad(gdc, name):
    _, grid = gdc
    return {
        "nan_angle_increment": (keys.scan(R), _scan(angle_increment=float("nan"))),
        "zero_resolution_map": (
            keys.robot_map(R),
            msgspec.structs.replace(grid, resolution_m=0.0, version=7),
        ),
        "two_d_ranges": (keys.scan(R), _scan(ranges=np.full((27, 20), 3.0, np.float32))),
        "zlib_bomb_map": (keys.robot_map(R), _bomb(grid)),
    }[name]


@pytest.mark.parametrize(
    "name", ["nan_angle_increment", "zero_resolution_map", "two_d_ranges", "zlib_bomb_map"]
)
def test_bad_message_is_counted_and_nav_keeps_working(gdc, name):
    node, peer, clock = make(gdc)
    key, bad = _bad(gdc, name)
    tracemalloc.start()
    try:
        peer.publish(key, bad)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 64e6  # the bomb is refused before it inflates past the grid's own 1.1 MB
    for _ in range(3):
        clock.advance(0.1)
        node.tick()
    assert node.node.stats.decode_errors[key] == 1
    assert node.ctrl.localized and node.ctrl.floor_id == "3"
    assert node.ctrl.maps.global_cm.master.resolution_m == pytest.approx(gdc[1].resolution_m)
    assert ask(peer, GOOD_GOAL).accepted


def test_decode_error_names_key_type_and_field(gdc, caplog):
    node, peer, _ = make(gdc)
    peer.publish(keys.scan(R), _scan(angle_increment=float("nan")))
    text = " ".join(r.getMessage() for r in caplog.records)
    assert "LaserScan" in text and keys.scan(R) in text and "angle_increment" in text
