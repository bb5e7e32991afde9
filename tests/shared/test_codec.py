"""Codec: encode -> decode is the identity for every message type (hypothesis), and any damaged or
foreign payload raises DecodeError and nothing else."""

from __future__ import annotations

import msgspec
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shared.codec import (
    DecodeError,
    decode,
    decode_any,
    encode,
    json_schema,
    peek_type,
    to_builtins,
)
from shared.msgs import ALL_MESSAGE_TYPES, LaserScan, Odometry
from shared.sample_traffic import sample_message
from tests.shared.strategies import struct

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize("typ", ALL_MESSAGE_TYPES, ids=lambda t: t.__name__)
@SETTINGS
@given(data=st.data())
def test_encode_decode_identity(typ, data):
    msg = data.draw(struct(typ))
    payload = encode(msg)
    assert decode(payload, typ, check_values=False) == msg  # the wire keeps any value, NaN included
    assert decode_any(payload, check_values=False) == msg
    assert peek_type(payload) == typ.__struct_config__.tag


def test_arrays_keep_dtype_shape_and_values():
    for dt in (np.float32, np.float64, np.int8, np.uint16, np.int64, np.bool_):
        arr = (np.arange(24) % 7).astype(dt).reshape(2, 3, 4)
        msg = LaserScan(ranges=arr)
        back = decode(encode(msg), LaserScan, check_values=False).ranges
        assert back.dtype == arr.dtype and back.shape == (2, 3, 4) and np.array_equal(back, arr)


def test_big_endian_and_non_contiguous_arrays_travel_as_little_endian():
    arr = np.arange(10, dtype=">f8")[::2]
    back = decode(encode(LaserScan(ranges=arr)), LaserScan, check_values=False).ranges
    assert back.dtype == np.dtype("float64") and np.array_equal(back, [0, 2, 4, 6, 8])


def test_wrong_type_is_rejected_naming_key_and_type():
    payload = encode(Odometry())
    with pytest.raises(DecodeError) as e:
        decode(payload, LaserScan, key="liftnav/r1/sensor/scan")
    assert "liftnav/r1/sensor/scan" in str(e.value) and "LaserScan" in str(e.value)


def test_old_schema_version_is_rejected():
    raw = msgspec.msgpack.decode(encode(Odometry()))
    raw["type"] = "Odometry/0"
    with pytest.raises(DecodeError):
        decode(msgspec.msgpack.encode(raw), Odometry)


@pytest.mark.parametrize(
    "bad",
    [
        {"dtype": "<f4", "shape": [3], "data": b"\0" * 8},  # size mismatch
        {"dtype": "|O", "shape": [1], "data": b"\0" * 8},  # object dtype
        {"dtype": "<f4", "shape": [-1], "data": b""},
        {"dtype": "<f4", "shape": "x", "data": b""},
        {"dtype": "<f4", "data": b""},
        {"dtype": "<f4", "shape": [1], "data": "text"},
        {"dtype": "|u1", "shape": [4], "data": b"abcd", "codec": "zlib"},
        {"dtype": "|u1", "shape": [4], "data": b"abcd", "codec": "lzma"},
        [1, 2, 3],
    ],
)
def test_malformed_arrays_raise_decode_error(bad):
    raw = msgspec.msgpack.decode(encode(LaserScan()))
    raw["ranges"] = bad
    with pytest.raises(DecodeError):
        decode(msgspec.msgpack.encode(raw), LaserScan)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_random_bytes_only_raise_decode_error(payload):
    for typ in (LaserScan, Odometry):
        try:
            decode(payload, typ)
        except DecodeError:
            pass
    try:
        decode_any(payload)
    except DecodeError:
        pass
    assert isinstance(peek_type(payload), str)


_VALID = [
    encode(sample_message(t, np.random.default_rng(i), i)) for i, t in enumerate(ALL_MESSAGE_TYPES)
]


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(range(len(_VALID))), st.data())
def test_truncated_and_mutated_payloads_only_raise_decode_error(idx, data):
    typ, payload = ALL_MESSAGE_TYPES[idx], _VALID[idx]
    cut = data.draw(st.integers(0, len(payload) - 1))
    with pytest.raises(DecodeError):
        decode(payload[:cut], typ)
    buf = bytearray(payload)
    for _ in range(data.draw(st.integers(1, 8))):
        pos = data.draw(st.integers(0, len(buf) - 1))
        buf[pos] = data.draw(st.integers(0, 255))
    try:
        out = decode(bytes(buf), typ)
    except DecodeError:
        return
    assert isinstance(out, typ)  # a mutation that still decodes must give a valid message


@pytest.mark.parametrize("typ", ALL_MESSAGE_TYPES, ids=lambda t: t.__name__)
def test_json_schema_and_builtins_exist_for_every_type(typ):
    schema = json_schema(typ)
    assert "$defs" in schema or "properties" in schema
    view = to_builtins(sample_message(typ, np.random.default_rng(0)))
    assert view["type"] == typ.__struct_config__.tag
