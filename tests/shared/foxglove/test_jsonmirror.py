"""The JSON mirror of every message type: a schema Foxglove's parser accepts, and JSON that the
schema validates, for any message (hypothesis): unset optionals, NaN and arrays as documented."""

from __future__ import annotations

import base64
import json

import jsonschema
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shared.foxglove.jsonmirror import _json, json_schema, schema_name, to_json, to_jsonable
from shared.msgs import (
    ALL_MESSAGE_TYPES,
    FloorState,
    Header,
    LaserScan,
    OccupancyGrid,
    Path,
    RGBDFrame,
)
from tests.shared.foxglove.fgcheck import foxglove_json_schema_problems
from tests.shared.strategies import struct


@pytest.mark.parametrize("typ", ALL_MESSAGE_TYPES, ids=lambda t: t.type_name())
def test_schema_is_an_object_root_foxglove_parses(typ):
    schema = json_schema(typ)
    assert schema["type"] == "object" and "$ref" not in json.dumps(schema) and "$defs" not in schema
    assert foxglove_json_schema_problems(schema) == []
    assert schema["properties"]["type"]["const"] == typ.__struct_config__.tag
    assert schema_name(typ) == f"liftnav.{typ.type_name()}"
    jsonschema.Draft202012Validator.check_schema(schema)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_any_message_validates_against_its_schema(data):
    typ = data.draw(st.sampled_from(ALL_MESSAGE_TYPES))
    msg = data.draw(struct(typ))
    out = to_json(msg)
    obj = json.loads(out)  # strict JSON: no NaN / Infinity tokens
    jsonschema.validate(obj, json_schema(typ))
    assert obj == json.loads(_json.encode(to_jsonable(msg)))  # msgspec's fast path == the exact one


def test_unset_optionals_and_non_finite_floats_are_left_out():
    obj = json.loads(
        to_json(
            FloorState(level=None, reference_pa=float("nan"), confidence=float("inf"), delta_pa=1.5)
        )
    )
    assert "level" not in obj and "reference_pa" not in obj and "confidence" not in obj
    assert obj["delta_pa"] == 1.5
    obj = json.loads(to_json(FloorState(level=4, reference_pa=101325.0)))
    assert obj["level"] == 4 and obj["reference_pa"] == 101325.0


def test_scan_ranges_are_numbers_with_no_return_as_zero():
    r = np.array([1.5, np.inf, np.nan, 0.25, 3.14159274], np.float32)
    obj = json.loads(to_json(LaserScan(header=Header(7, "laser", "r1"), ranges=r)))
    assert obj["ranges"] == [1.5, 0.0, 0.0, 0.25, 3.1416]  # rounded to 0.1 mm
    assert obj["header"] == {"stamp_ns": 7, "frame": "laser", "robot": "r1"}


def test_path_poses_are_objects_and_big_arrays_are_packed_bytes():
    obj = json.loads(
        to_json(Path(floor_id="3", poses=np.array([[1.0, 2.0, 0.5], [3.0, 4.0, -0.5]])))
    )
    assert obj["poses"] == [{"x": 1.0, "y": 2.0, "yaw": 0.5}, {"x": 3.0, "y": 4.0, "yaw": -0.5}]
    depth = (np.arange(12, dtype=np.uint16) * 1000).reshape(3, 4)
    obj = json.loads(
        to_json(RGBDFrame(width=4, height=3, rgb_jpeg=b"\xff\xd8jpeg", depth_mm=depth, fx=2.0))
    )
    assert (
        "rgb_jpeg" not in obj and "depth_mm" not in obj and obj["width"] == 4 and obj["fx"] == 2.0
    )
    props = json_schema(RGBDFrame)["properties"]
    assert (
        "camera/image" in props["rgb_jpeg"]["description"]
        and "rgb_jpeg" not in json_schema(RGBDFrame)["required"]
    )
    d = json.loads(to_json(OccupancyGrid(data=depth.astype(np.int8))))["data"]
    back = np.frombuffer(base64.b64decode(d["data"]), np.dtype(d["dtype"])).reshape(d["shape"])
    assert np.array_equal(back, depth.astype(np.int8)) and d["dtype"] == "|i1"
    grid = np.full((300, 400), 100, np.int8)  # big enough to be zlib-compressed on the wire
    d = json.loads(to_json(OccupancyGrid(data=grid)))["data"]
    assert d["dtype"] == "|i1" and np.array_equal(
        np.frombuffer(base64.b64decode(d["data"]), np.int8).reshape(300, 400), grid
    )


def test_schema_documents_the_layouts():
    s = json_schema(LaserScan)["properties"]
    assert s["ranges"]["type"] == "array" and s["ranges"]["items"] == {"type": "number"}
    assert "written as 0" in s["ranges"]["description"]
    p = json_schema(Path)["properties"]["poses"]
    assert p["items"]["required"] == ["x", "y", "yaw"]
    g = json_schema(OccupancyGrid)["properties"]["data"]
    assert g["properties"]["data"] == {"type": "string", "contentEncoding": "base64"}
