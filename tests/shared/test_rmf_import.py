"""Open-RMF import: the conversions checked against points of the clinic computed by hand from
its numbers, a synthetic two-level building with known answers (shared.rmf.synth), the
warnings for what a file leaves open, and one-line errors for bad files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from shared.building import load_building
from shared.building_check import check_building
from shared.cli import main as liftnav
from shared.geometry import SE2
from shared.rmf import frames, synth
from shared.rmf.importer import convert, write
from shared.rmf.model import RmfError, load_rmf, read_yaml
from tests.conftest import REPO

CLINIC = REPO / "data" / "rmf" / "clinic" / "clinic.building.yaml"
S = 0.7 / 26.001  # both clinic levels: measurement vertices 0-1, 26.001 px apart, 0.7 m


@pytest.fixture(scope="module")
def clinic():
    rmf = load_rmf(CLINIC)
    return rmf, convert(rmf, 0.05)


def _floor(result, fid: str) -> dict:
    return next(f for f in result.building["floors"] if f["id"] == fid)


def test_clinic_scale_points_and_levels(clinic):
    rmf, res = clinic
    assert frames.level_scales(rmf, frames.Warnings("x")) == pytest.approx({"L1": S, "L2": S})
    l1, l2 = _floor(res, "L1"), _floor(res, "L2")
    # fiducial 1 at pixel (422.069, 221.683): x scaled, y flipped (the drawing's y runs down)
    assert l1["features"]["1"] == pytest.approx([422.069 * S, -221.683 * S], abs=1e-4)
    # vertex L1_left_treatment_1 at pixel (375.127, 505.417)
    assert l1["locations"]["L1_left_treatment_1"][:2] == pytest.approx(
        [375.127 * S, -505.417 * S], abs=1e-4
    )
    # L2_north_counter at pixel (1117.452, 302.496) of L2
    assert l2["locations"]["L2_north_counter"][:2] == pytest.approx(
        [1117.452 * S, -302.496 * S], abs=1e-4
    )
    assert (l1["level"], l2["level"], l1["height_m"]) == (0, 1, 10.0)  # elevations 0 and 10
    assert res.building["reference_floor"] == "L1" and res.building["floor_height_m"] == 10.0
    assert l2["to_reference"] == pytest.approx({"x": 0.0, "y": 0.0, "yaw": 0.0})  # same fiducials
    assert res.fits["L2"].method == "fiducials" and res.fits["L2"].n_fiducials == 5


def test_clinic_lift_doors_within_5cm_of_the_rmf_numbers(clinic):
    rmf, res = clinic
    raw = read_yaml(CLINIC.read_text())["lifts"]
    for name, lift in raw.items():
        cx, cy, yaw = lift["x"] * S, -lift["y"] * S, lift["yaw"]
        (door,) = lift["doors"].values()
        assert (
            door["y"] > lift["depth"] / 2
        )  # a front door: the landing door is 5 cm past the cabin
        c, s_ = math.cos(yaw), math.sin(yaw)

        def world(u: float, v: float, c=c, s_=s_, cx=cx, cy=cy) -> tuple[float, float]:
            return (cx + c * u - s_ * v, cy + s_ * u + c * v)

        v = lift["depth"] / 2 + 0.05
        left = world(
            door["x"] + door["width"] / 2, v
        )  # seen from the hallway (facing -y): +x is left
        right = world(door["x"] - door["width"] / 2, v)
        elev = next(e for e in res.building["elevators"] if e["id"] == name)
        assert (elev["car_width_m"], elev["car_depth_m"]) == (lift["width"], lift["depth"])
        for level in ("L1", "L2"):
            got = elev["stops"][level]["door"]
            assert math.dist(got[0], left) < 0.05 and math.dist(got[1], right) < 0.05
            # ... and where the level's walls leave the opening: a wall ends at each corner
            lv = rmf.levels[level]
            ends = np.array(
                [
                    (lv.vertices[i].x * S, -lv.vertices[i].y * S)
                    for w in lv.walls
                    for i in (w.a, w.b)
                ]
            )
            for corner in got:
                assert np.hypot(*(ends - np.array(corner)).T).min() < 0.05


def test_clinic_output_checks_clean(clinic, tmp_path):
    _, res = clinic
    path = write(res, tmp_path)
    problems = check_building(path)
    assert [p for p in problems if p.severity == "error"] == []
    b = load_building(path)
    for e in b.elevators.values():
        for fid, door in e.stops.items():
            cx, cy = door.center
            nx, ny = door.inward_normal
            m = b.load_map(fid)
            assert (
                m.value_at(cx - nx * 0.6, cy - ny * 0.6) == 0
            )  # hallway in front of the door free
            assert m.value_at(cx + nx * 1.0, cy + ny * 1.0) == -1  # the shaft behind it unknown
    assert "L1_sub_waiting_area_4" in b.floors["L1"].locations  # the first of two with that name


def test_clinic_warnings_name_the_elements(clinic):
    _, res = clinic
    fields = {w.field for w in res.warnings}
    assert {
        "lifts.lift_2.plugins",
        "lifts.lift_24.plugins",
        "levels.L1.models",
        "levels.L1.doors",
        "levels.L1.vertices[445]",
    } <= fields
    assert all(w.severity == "warning" and "clinic.building.yaml" in w.file for w in res.warnings)


# -- the synthetic building ------------------------------------------------------------------------
def _synth(tmp_path, **variant):
    return convert(load_rmf(synth.write_synthetic(tmp_path / "synth.building.yaml", **variant)))


def test_synthetic_known_answers(tmp_path):
    res = _synth(tmp_path)
    assert list(res.warnings) == []
    l1, l2 = _floor(res, "L1"), _floor(res, "L2")
    t = l2["to_reference"]
    assert (t["x"], t["y"], t["yaw"]) == pytest.approx(synth.L2_TO_L1.as_tuple(), abs=1e-6)
    for name, p in synth.FIDUCIALS_L1.items():
        assert l1["features"][name] == pytest.approx(p, abs=1e-4)
        assert l2["features"][name] == pytest.approx(
            synth.to_level("L2", p), abs=1e-4
        )  # its 0.025 m/px
    (elev,) = res.building["elevators"]
    assert (elev["car_width_m"], elev["car_depth_m"]) == (synth.LIFT_W_M, synth.LIFT_D_M)
    np.testing.assert_allclose(
        elev["stops"]["L1"]["door"], [synth.DOOR_LEFT_L1, synth.DOOR_RIGHT_L1], atol=1e-4
    )
    want_l2 = [synth.to_level("L2", synth.DOOR_LEFT_L1), synth.to_level("L2", synth.DOOR_RIGHT_L1)]
    np.testing.assert_allclose(elev["stops"]["L2"]["door"], want_l2, atol=1e-4)
    assert l1["locations"]["desk"] == pytest.approx(
        [5.0, -15.0, math.pi / 2], abs=1e-4
    )  # along its lane
    assert l1["locations"]["spot"] == pytest.approx(
        [11.0, -7.0, synth.SPOT_YAW], abs=1e-4
    )  # its yaw
    gx, gy = synth.to_level("L2", synth.LOCATIONS_L1["L2"]["goal"])
    assert l2["locations"]["goal"] == pytest.approx([gx, gy, math.pi / 2 - 0.3], abs=1e-4)
    assert (l1["level"], l2["level"], l1["height_m"]) == (0, 1, 4.0)


def test_synthetic_map_walls_floor_and_shaft(tmp_path):
    res = _synth(tmp_path)
    m = res.maps["L1"]
    assert m.origin[0] == 0.0 and m.origin[1] + m.height * m.resolution_m == pytest.approx(
        0.0
    )  # drawing's corner
    assert m.value_at(5.0, -10.0) == 0  # inside the room
    assert m.value_at(0.5, -10.0) == -1  # outside every floor polygon: unknown, not free
    assert m.value_at(1.0, -10.0) == 100 and m.value_at(11.0, -1.0) == 100  # walls
    assert m.value_at(11.0, -4.0) == -1  # the shaft, as a map made with the door closed
    assert m.value_at(11.0, -4.8) == 100  # ... and its closed landing door
    assert m.value_at(11.0, -5.3) == 0  # the hallway in front of it


def test_synthetic_checks_and_map_mux_agrees(tmp_path):
    from services.map_mux.alignment import align_all

    path = write(_synth(tmp_path), tmp_path / "out")
    assert check_building(path) == []
    b = load_building(path)
    for method in ("closed", "refine"):
        aligned, problems = align_all(b, method, np.random.default_rng(0))
        assert problems == {}
        t = aligned.to_reference["L2"].transform
        assert math.hypot(t.x - synth.L2_TO_L1.x, t.y - synth.L2_TO_L1.y) < 0.05
        assert abs(math.degrees(t.yaw - synth.L2_TO_L1.yaw)) < 0.2


def test_level_without_fiducials_warns_for_it_and_its_lift_door(tmp_path):
    res = _synth(tmp_path, l2_fiducials=False)
    by_field = {w.field: w.message for w in res.warnings}
    assert "no to_reference" in by_field["levels.L2.fiducials"]
    assert "no transform" in by_field["lifts.lift1.level_doors.L2"]
    l2 = _floor(res, "L2")
    assert "to_reference" not in l2
    # the door is taken as drawn in L1's frame (pixels scaled by L1's, as the lift is given there)
    (elev,) = res.building["elevators"]
    np.testing.assert_allclose(
        elev["stops"]["L2"]["door"], [synth.DOOR_LEFT_L1, synth.DOOR_RIGHT_L1], atol=1e-4
    )


def test_level_without_walls_warns(tmp_path):
    res = _synth(tmp_path, l2_walls=False)
    w = next(w for w in res.warnings if w.field == "levels.L2.walls")
    assert "no walls" in w.message
    m = res.maps["L2"]
    assert m.value_at(*synth.to_level("L2", (5.0, -10.0))) == 0  # the floor polygon is still free
    assert not (m.grid == 100).any() or m.value_at(*synth.to_level("L2", (1.0, -10.0))) != 100


def test_two_lifts_in_one_shaft_warn(tmp_path):
    res = _synth(tmp_path, second_lift_in_shaft=True)
    w = next(w for w in res.warnings if w.field == "lifts.lift1")
    assert "lift2" in w.message and "shaft" in w.message


def test_more_choices_left_open_warn(tmp_path):
    path = synth.write_synthetic(tmp_path / "s.building.yaml")
    doc = yaml.safe_load(path.read_text())
    l1 = doc["levels"]["L1"]
    l1["vertices"].append([*l1["vertices"][6][:2], 0.0, "desk"])  # a second "desk"
    l1["vertices"].append([50.0, 500.0, 0.0, "on_wall"])  # on the west wall (x = 1 m)
    l1["vertices"].append([500.0, 500.0, 0.0, "lonely"])  # no lane, no yaw
    doc["levels"]["L2"]["elevation"] = 0.0  # same as L1
    lift = doc["lifts"]["lift1"]
    lift["plugins"] = False
    lift["level_doors"]["L2"] = ["door", "nope"]
    lift["doors"]["door"]["door_type"] = 1
    path.write_text(yaml.safe_dump(doc))
    res = convert(load_rmf(path))
    msgs = {w.field: w.message for w in res.warnings}
    assert "second vertex named 'desk'" in msgs["levels.L1.vertices[9]"]
    assert "moved" in msgs["levels.L1.vertices[10]"]
    on_wall = _floor(res, "L1")["locations"]["on_wall"]
    assert (
        res.maps["L1"].value_at(on_wall[0], on_wall[1]) == 0
        and math.dist(on_wall[:2], (1.0, -10.0)) < 0.5
    )
    assert "faces +x" in msgs["levels.L1.vertices[11]"]
    assert "same elevation" in msgs["levels.L2.elevation"]
    assert "plugins" in next(f for f in msgs if f.endswith("plugins"))
    assert "'nope'" in msgs["lifts.lift1.level_doors.L2"]
    assert "centre-opening" in msgs["lifts.lift1.doors.door.door_type"]


# -- bad files and the command ---------------------------------------------------------------------
@pytest.mark.parametrize(
    "text, field",
    [
        ("levels: [", "-"),
        ("name: x\n", "levels"),
        ("coordinate_system: wgs84\nlevels: {L1: {}}\n", "coordinate_system"),
        ("levels: {L1: {vertices: [[0, 0, 0, a]], walls: [[0, 3, {}]]}}\n", "levels.L1.walls[0]"),
        ("levels: {L1: {}}\nlifts: {a: {x: 1, y: 2, width: 2}}\n", "lifts.a.depth"),
    ],
)
def test_bad_files_raise_naming_the_field(tmp_path, text, field):
    p = tmp_path / "bad.building.yaml"
    p.write_text(text)
    with pytest.raises(RmfError) as exc:
        load_rmf(p)
    assert exc.value.problems[0].field == field and str(p) in str(exc.value)


def test_cli_import_and_one_line_errors(tmp_path, capsys):
    src = synth.write_synthetic(tmp_path / "synth.building.yaml")
    assert (
        liftnav(["building", "import-rmf", str(src), "--out", str(tmp_path / "out"), "--json"]) == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert (summary["floors"], summary["elevators"], summary["check_errors"]) == (2, 1, 0)
    assert load_building(tmp_path / "out" / "building.yaml").floors["L2"].to_reference == SE2(
        -8.0, 3.0, 0.3
    )
    assert (
        liftnav(
            ["building", "import-rmf", str(tmp_path / "none.yaml"), "--out", str(tmp_path / "o")]
        )
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("liftnav: error:") and "file not found" in err[0]
    assert (
        liftnav(
            ["building", "import-rmf", str(src), "--out", str(tmp_path / "o"), "--resolution", "0"]
        )
        == 2
    )
