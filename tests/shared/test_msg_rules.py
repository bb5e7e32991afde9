"""Value rules on decode (shared/msgs/rules.py): real traffic passes, each broken rule raises one
DecodeError naming key, type and field; payload size limits and bounded zlib inflation."""

from __future__ import annotations

import math
import tracemalloc
import zlib

import msgspec
import numpy as np
import pytest

from shared.codec import DecodeError, decode, decode_any, encode
from shared.fuzz_payloads import zlib_zeros
from shared.msgs import (
    ALL_MESSAGE_TYPES,
    Health,
    LaserScan,
    NavGoal,
    OccupancyGrid,
    Odometry,
    Path,
    PeopleTracks,
    PoseEstimate,
    Pressure,
    RGBDFrame,
    Track,
)
from shared.msgs.base import Pose2D, decode_array, encode_array
from shared.sample_traffic import sample_message

RNG = np.random.default_rng(0)
S = {t: sample_message(t, np.random.default_rng(1), 1) for t in ALL_MESSAGE_TYPES}
rep = msgspec.structs.replace


@pytest.mark.parametrize("typ", ALL_MESSAGE_TYPES, ids=lambda t: t.__name__)
def test_sample_traffic_of_every_type_passes_the_rules(typ):
    for i in range(5):
        msg = sample_message(typ, np.random.default_rng(i), i)
        assert decode(encode(msg), typ) == msg
        assert decode_any(encode(msg)) == msg


BAD = [
    (rep(S[LaserScan], angle_increment=math.nan), "angle_increment"),
    (rep(S[LaserScan], angle_increment=0.0), "angle_increment"),
    (rep(S[LaserScan], range_max=0.01), "range_max"),
    (rep(S[LaserScan], range_min=-1.0), "range_min"),
    (rep(S[LaserScan], ranges=np.ones((27, 40), np.float32)), "ranges"),
    (rep(S[LaserScan], ranges=np.ones(1081, np.int16)), "ranges"),
    (
        rep(S[LaserScan], angle_increment=0.01, ranges=np.ones(1000, np.float32)),
        "ranges",
    ),  # 10 rad of beams
    (rep(S[LaserScan], mount=Pose2D(math.inf, 0, 0)), "mount.x"),
    (rep(S[OccupancyGrid], resolution_m=0.0), "resolution_m"),
    (rep(S[OccupancyGrid], resolution_m=-0.05), "resolution_m"),
    (rep(S[OccupancyGrid], data=np.zeros((4, 4, 2), np.int8)), "data"),
    (rep(S[OccupancyGrid], data=np.zeros((4, 4), np.float32)), "data"),
    (rep(S[OccupancyGrid], data=np.full((4, 4), 101, np.int8)), "data"),
    (rep(S[OccupancyGrid], floor_id=""), "floor_id"),
    (rep(S[OccupancyGrid], floor_id="../.."), "floor_id"),
    (rep(S[OccupancyGrid], origin=Pose2D(2e5, 0.0, 0.0)), "origin.x"),
    (rep(S[Path], poses=np.zeros((5, 2))), "poses"),
    (rep(S[Path], poses=np.full((5, 3), np.nan)), "poses"),
    (rep(S[PoseEstimate], covariance=[0.1] * 8), "covariance"),
    (
        rep(S[PoseEstimate], covariance=[0.1, 1.0, 0, 0, 0.1, 0, 0, 0, 0.1]),
        "covariance",
    ),  # not symmetric
    (rep(S[PoseEstimate], covariance=[-1.0, 0, 0, 0, 0.1, 0, 0, 0, 0.1]), "covariance"),  # not PSD
    (rep(S[PoseEstimate], pose=Pose2D(0.0, math.nan, 0.0)), "pose.y"),
    (PeopleTracks(tracks=[Track(covariance=[0.0] * 15)]), "tracks.covariance"),
    (rep(S[RGBDFrame], depth_mm=np.zeros((5, 5), np.uint16)), "depth_mm"),
    (rep(S[RGBDFrame], fx=0.0), "fx"),
    (rep(S[Pressure], pressure_pa=0.0), "pressure_pa"),
    (rep(S[Odometry], linear_mps=1e300), "linear_mps"),
    (NavGoal(goal_id="", floor_id="3"), "goal_id"),
    (NavGoal(goal_id="g", floor_id=""), "floor_id"),
    (rep(S[Health], service=""), "service"),
]


@pytest.mark.parametrize("msg, field", BAD, ids=[f"{type(m).__name__}.{f}" for m, f in BAD])
def test_a_broken_rule_raises_decode_error_naming_key_type_and_field(msg, field):
    typ = type(msg)
    with pytest.raises(DecodeError) as e:
        decode(encode(msg), typ, key="liftnav/r1/some/key")
    assert e.value.field == field
    text = str(e.value)
    assert "liftnav/r1/some/key" in text and typ.__name__ in text and field in text
    assert decode(encode(msg), typ, check_values=False) == msg  # the wire itself keeps any value


def test_a_cancel_needs_no_goal_id_or_floor():
    assert decode(encode(NavGoal(cancel=True)), NavGoal).cancel


def test_payload_over_the_type_limit_is_refused_before_decoding():
    raw = msgspec.msgpack.decode(encode(S[Odometry]))
    raw["padding"] = b"\0" * Odometry.MAX_BYTES
    with pytest.raises(DecodeError, match="over the 1048576 byte limit"):
        decode(msgspec.msgpack.encode(raw), Odometry, "k")


def _peak_bytes(fn) -> int:
    tracemalloc.start()
    try:
        try:
            fn()
        except (ValueError, TypeError, DecodeError):
            pass
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_zlib_bomb_inflates_no_further_than_its_declared_shape():
    bomb = {"dtype": "|i1", "shape": [100, 100], "data": zlib_zeros(200_000_000), "codec": "zlib"}
    with pytest.raises(ValueError, match="inflates past its declared 10000 bytes"):
        decode_array(bomb)
    assert _peak_bytes(lambda: decode_array(bomb)) < 1e6


def test_declared_shape_over_the_limit_is_refused_before_inflating():
    big = {
        "dtype": "|i1",
        "shape": [20_000, 20_000],
        "data": zlib.compress(bytes(1), 9),
        "codec": "zlib",
    }
    with pytest.raises(ValueError, match="over the"):
        decode_array(big, max_bytes=OccupancyGrid.MAX_BYTES)
    raw = msgspec.msgpack.decode(encode(S[OccupancyGrid]))
    raw["data"] = big
    assert _peak_bytes(lambda: decode(msgspec.msgpack.encode(raw), OccupancyGrid)) < 1e6


def test_a_large_real_grid_still_travels_compressed():
    grid = np.where(RNG.random((2000, 2000)) < 0.1, 100, 0).astype(np.int8)
    wire = encode_array(grid)
    assert wire["codec"] == "zlib"
    msg = rep(S[OccupancyGrid], data=grid)
    assert np.array_equal(decode(encode(msg), OccupancyGrid).data, grid)
