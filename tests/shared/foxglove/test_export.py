"""`liftnav log export --format foxglove`: a synthetic mission log in, a Foxglove-ready MCAP out,
read back with the `mcap` reader: every channel decodes with its declared schema, the derived
schemas are exactly foxglove-sdk's, and the transform tree is connected on every floor."""

from __future__ import annotations

import json
import math

import foxglove.messages as fm
import numpy as np
import pytest
import yaml

from shared.cli import main as cli_main
from shared.foxglove.export import export_foxglove, find_building
from tests.conftest import GDC_BUILDING
from tests.shared.foxglove import synth
from tests.shared.foxglove.fgcheck import decode_mcap
from tests.shared.foxglove.tftree import TfTree, planar

DERIVED = {
    "/tf": "FrameTransforms",
    "/r1/scan": "LaserScan",
    "/maps/2": "Grid",
    "/maps/3": "Grid",
    "/r1/pose": "PoseInFrame",
    "/r1/path": "PosesInFrame",
    "/r1/people": "SceneUpdate",
    "/r1/elevators": "SceneUpdate",
    "/robots": "SceneUpdate",
    "/sim/people": "SceneUpdate",
    "/r1/camera/image": "CompressedImage",
    "/r1/camera/calibration": "CameraCalibration",
    "/r1/log": "Log",
}


def _ns(t_s: float) -> int:
    return synth.SIM_T0_NS + int(round(t_s * 1e9))


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    d = tmp_path_factory.mktemp("fgexport")
    log = synth.write_synth_log(d / "in.mcap")
    res = export_foxglove(log.path, d / "out.mcap", building=GDC_BUILDING)
    return log, res, decode_mcap(d / "out.mcap")


def test_every_derived_channel_has_foxglove_schema_exactly(exported):
    _, _, dec = exported
    assert "/r1/camera/depth" not in dec.schema  # only with depth=True
    for topic, name in DERIVED.items():
        assert dec.schema[topic] == f"foxglove.{name}", topic
        assert dec.schema_encoding[topic] == "protobuf" and dec.encoding[topic] == "protobuf"
        assert dec.schema_data[topic] == getattr(fm, name).get_schema().data, topic
        assert dec.messages[topic], f"{topic} is empty"


def test_every_key_is_a_json_channel_with_every_message(exported):
    log, res, dec = exported
    assert res["undecodable"] == 0
    for key, n in log.counts.items():
        assert dec.encoding[key] == "json" and dec.schema_encoding[key] == "jsonschema"
        assert dec.schema[key].startswith("liftnav.")
        assert len(dec.messages[key]) == n, key
    scan = dec.messages["liftnav/r1/sensor/scan"][0]
    assert scan["type"] == "LaserScan/1" and len(scan["ranges"]) == synth.SCAN_BEAMS
    assert scan["ranges"][0] == 0.0 and scan["ranges"][1] == 4.0  # inf (no return) is written as 0
    floor = dec.messages["liftnav/r1/elevator/floor"][0]
    assert "level" in floor and "reference_pa" not in floor  # None is left out


def test_times_are_the_sim_clock(exported):
    _, _, dec = exported
    first = min(min(v) for v in dec.log_times.values())
    assert abs(first - synth.SIM_T0_NS) < 5_000_000  # the receive time carried onto the sim clock
    scan = dec.messages["/r1/scan"][10]
    assert scan.timestamp.seconds * 10**9 + scan.timestamp.nanos == _ns(1.0)
    assert scan.frame_id == "r1/laser"
    assert math.isnan(scan.ranges[0]) and scan.ranges[1] == pytest.approx(4.0)
    assert scan.end_angle - scan.start_angle == pytest.approx(math.pi)


@pytest.mark.parametrize("t_s", [5.0, 10.0, 21.0, 29.0])
def test_transform_tree_is_connected_on_the_floor_the_robot_is_on(exported, t_s):
    _, _, dec = exported
    tree = TfTree(dec.messages["/tf"])
    floor = synth.floor_at(t_s)
    for frame in ("r1/odom", "r1/base_link", "r1/laser", "r1/camera", "r1/camera_optical"):
        root, _ = tree.root_and_pose(frame, _ns(t_s))
        assert root == f"{floor}/map", (frame, t_s, root)
    _, base = tree.root_and_pose("r1/base_link", _ns(t_s))
    x, y, yaw = planar(base)
    ex, ey, eyaw = synth.map_pose(t_s)
    assert (x, y) == pytest.approx((ex, ey), abs=1e-6)
    assert math.remainder(yaw - eyaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-6)
    _, laser = tree.root_and_pose("r1/laser", _ns(t_s))
    assert planar(laser)[:2] == pytest.approx(
        (ex + 0.2 * math.cos(eyaw), ey + 0.2 * math.sin(eyaw)), abs=1e-6
    )


def test_camera_optical_frame_looks_along_the_mount(exported):
    _, _, dec = exported
    _, cam = TfTree(dec.messages["/tf"]).root_and_pose("r1/camera_optical", _ns(5.0))
    _, base = TfTree(dec.messages["/tf"]).root_and_pose("r1/base_link", _ns(5.0))
    assert cam[:3, 2] == pytest.approx(base[:3, 0], abs=1e-9)  # optical z = robot forward
    assert cam[2, 3] == pytest.approx(1.2)  # mount height
    img = dec.messages["/r1/camera/image"][0]
    assert (
        img.format == "jpeg" and img.frame_id == "r1/camera_optical" and img.data[:2] == b"\xff\xd8"
    )


def test_maps_are_grids_with_colours_and_occupancy(exported):
    _, _, dec = exported
    g = dec.messages["/maps/2"][-1]  # the log's own map (the first is the building file's)
    assert g.frame_id == "2/map" and g.column_count == 40 and g.cell_stride == 5
    assert [f.name for f in g.fields] == ["red", "green", "blue", "alpha", "occupancy"]
    cells = np.frombuffer(g.data, np.uint8).reshape(30, 40, 5)
    assert tuple(cells[0, 0, :4]) == (25, 25, 25, 255) and cells[0, 0, 4] == 100  # wall
    assert tuple(cells[5, 5, :4]) == (255, 255, 255, 255)  # free
    assert tuple(cells[10, 12, :4]) == (190, 190, 190, 255) and cells[10, 12, 4].view(np.int8) == -1
    assert (g.pose.position.x, g.pose.position.y) == (-10.0, -7.5)
    assert g.cell_size.x == 0.5


def _scene_at(dec, topic: str, t_s: float):
    times = dec.log_times[topic]
    i = max(k for k, t in enumerate(times) if t <= _ns(t_s))
    return dec.messages[topic][i]


def test_elevator_doors_are_coloured_by_the_monitors_state(exported):
    _, _, dec = exported
    for t_s, state in ((5.0, "closed"), (9.0, "open")):
        upd = _scene_at(dec, "/r1/elevators", t_s)
        ent = next(e for e in upd.entities if e.id == "elevator/east/2")
        assert ent.frame_id == "2/map"
        door = ent.lines[1]
        rgba = (door.color.r, door.color.g, door.color.b)
        assert rgba == pytest.approx({"open": (0.1, 0.75, 0.2), "closed": (0.85, 0.1, 0.1)}[state])
        assert ent.texts[0].text.startswith(f"east: {state}")
        assert upd.deletions[0].type == fm.SceneEntityDeletionType.All.value


def test_people_tracks_carry_their_ids(exported):
    _, _, dec = exported
    upd = _scene_at(dec, "/r1/people", 25.0)
    assert sorted(e.id for e in upd.entities) == ["track/12", "track/7"]
    assert sorted(e.texts[0].text for e in upd.entities) == ["12", "7"]
    assert {e.frame_id for e in upd.entities} == {"3/map"}
    moving = next(e for e in upd.entities if e.id == "track/7")
    assert moving.arrows and moving.arrows[0].shaft_length == pytest.approx(0.3)


def test_log_has_transitions_help_request_and_outcome(exported):
    _, _, dec = exported
    text = [m.message for m in dec.messages["/r1/log"]]
    assert any("ride/wait_target_floor" in t for t in text)
    assert any(t.startswith("help request h1") and "please press 3" in t for t in text)
    assert any("mission g1 succeeded" in t for t in text)
    assert any("goal n1 failed" in t for t in text)


def test_building_is_found_from_the_run_folders_deployment(tmp_path):
    run = tmp_path / "run"
    (run / "log").mkdir(parents=True)
    synth.write_synth_log(run / "log" / "a.mcap", duration_s=1.0)
    assert find_building([run / "log"]) is None
    (run / "deployment.yaml").write_text(yaml.safe_dump({"building": str(GDC_BUILDING)}))
    assert find_building([run / "log"]) == GDC_BUILDING.resolve()


def test_without_building_there_is_no_elevator_scene_and_the_cli_says_so(tmp_path, capsys):
    synth.write_synth_log(tmp_path / "in.mcap", duration_s=2.0)
    assert (
        cli_main(
            [
                "log",
                "export",
                str(tmp_path / "in.mcap"),
                "--format",
                "foxglove",
                "--out",
                str(tmp_path / "out.mcap"),
            ]
        )
        == 0
    )
    assert "pass --building" in capsys.readouterr().out
    dec = decode_mcap(tmp_path / "out.mcap")
    assert "/r1/elevators" not in dec.schema and "/r1/scan" in dec.schema


def test_bad_output_path_is_one_line_error(tmp_path, capsys):
    synth.write_synth_log(tmp_path / "in.mcap", duration_s=1.0)
    assert (
        cli_main(
            [
                "log",
                "export",
                str(tmp_path / "in.mcap"),
                "--format",
                "foxglove",
                "--out",
                str(tmp_path),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "name the .mcap file" in err and "Traceback" not in err


def test_depth_is_a_raw_image_when_asked_for(tmp_path):
    synth.write_synth_log(tmp_path / "in.mcap", duration_s=1.0)
    export_foxglove(tmp_path / "in.mcap", tmp_path / "out.mcap", depth=True)
    dec = decode_mcap(tmp_path / "out.mcap")
    assert dec.schema["/r1/camera/depth"] == "foxglove.RawImage"
    img = dec.messages["/r1/camera/depth"][0]
    assert (img.width, img.height, img.encoding, img.step) == (32, 24, "16UC1", 64)
    assert np.all(np.frombuffer(img.data, "<u2") == 1500)


def test_no_json_writes_only_derived_channels(tmp_path):
    synth.write_synth_log(tmp_path / "in.mcap", duration_s=2.0)
    res = export_foxglove(
        tmp_path / "in.mcap", tmp_path / "out.mcap", building=GDC_BUILDING, mirror=False
    )
    assert all(t.startswith("/") for t in res["topics"])
    meta = json.dumps(res)
    assert "liftnav/r1/sensor/scan" not in meta


def test_the_repository_layout_is_current_and_shows_exported_topics(exported):
    from shared.foxglove.layout import LAYOUT_FILE, layout_json, topics

    assert LAYOUT_FILE.read_text() == layout_json(), "run python -m shared.foxglove.layout"
    _, _, dec = exported
    shown = {t for t in topics() if not t.startswith("/maps/")} - {
        "/r1/goal"
    }  # goal: published by Foxglove
    assert shown <= set(dec.schema), shown - set(dec.schema)
    assert {"/maps/2", "/maps/3"} <= topics()
