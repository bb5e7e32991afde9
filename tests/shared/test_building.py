"""Building files: the real GDC building loads and checks clean; every deliberately broken copy
gives a problem naming the file, the field and a fix."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from shared.building import BuildingError, load_building
from shared.building_check import check_building
from shared.cli import main as liftnav


def test_gdc_loads_with_floors_elevators_and_doors(gdc_building):
    b = load_building(gdc_building)
    assert b.name == "gdc" and b.reference_floor == "2"
    assert b.floor_ids_by_level() == ["2", "3"]
    assert set(b.elevators) == {"east", "south", "west"}
    east = b.elevators["east"].stops["2"]
    assert east.width_m == pytest.approx(1.30)
    assert east.inward_normal == pytest.approx(
        (0.0, 1.0)
    )  # (right-left) turned CCW: car lies at +y
    assert b.features("3")["elevator:east:left"] == (-5.35, -3.15)
    m = b.load_map("2")
    assert m.grid.shape == (1400, 1800) and m.resolution_m == pytest.approx(0.05)
    assert set(np.unique(m.grid)) <= {-1, 0, 100}
    x, y, _ = b.floors["2"].locations["elevator_east_front"]
    assert m.value_at(x, y) == 0  # a named location lies in free space
    t = b.transform_to_reference("3")  # fitted from the six door corners
    assert abs(t.yaw) < 0.1


def test_gdc_checks_clean(gdc_building):
    errors = [p for p in check_building(gdc_building) if p.severity == "error"]
    assert errors == []


@pytest.fixture
def copy(gdc_building, tmp_path) -> Path:
    dst = tmp_path / "gdc"
    shutil.copytree(gdc_building.parent, dst)
    return dst / "building.yaml"


def _edit(path: Path, fn) -> None:
    raw = yaml.safe_load(path.read_text())
    fn(raw)
    path.write_text(yaml.safe_dump(raw, sort_keys=False))


def _one(problems, field_part: str):
    hits = [p for p in problems if field_part in p.field and p.severity == "error"]
    assert hits, f"no problem on {field_part}: {[str(p) for p in problems]}"
    p = hits[0]
    assert p.file.endswith("building.yaml") and p.fix
    return p


def test_missing_map(copy):
    (copy.parent / "maps" / "3" / "3.yaml").unlink()
    p = _one(check_building(copy), "floors[3].map")
    assert "not found" in p.message


def test_unknown_floor_in_a_stop(copy):
    _edit(copy, lambda r: r["elevators"][0]["stops"].update({"9": {"door": [[0, 0], [1, 0]]}}))
    p = _one(check_building(copy), "elevators[east].stops.9")
    assert "unknown floor '9'" in p.message and "2, 3" in p.fix
    with pytest.raises(BuildingError):
        load_building(copy)


@pytest.mark.parametrize("door", [[[0, 0]], [[0, 0], [1]], "left-right", [[0, 0], [0, 0.1]]])
def test_malformed_door(copy, door):
    _edit(copy, lambda r: r["elevators"][1]["stops"]["2"].update({"door": door}))
    p = _one(check_building(copy), "elevators[south].stops.2.door")
    assert "door" in p.message + p.fix and "corner" in p.fix + p.message


def test_bad_yaml(copy):
    copy.write_text("name: gdc\nfloors: [\n  - id: '2'\n")
    problems = check_building(copy)
    assert (
        len(problems) == 1 and "not valid YAML" in problems[0].message and problems[0].field == "-"
    )


def test_hallway_side_of_a_door_not_free(copy, gdc_building):
    # Door moved into the unmapped corner of floor 2: its hallway side is not free space.
    def move(r):
        r["elevators"][0]["stops"]["2"]["door"] = [[-50.0, -27.0], [-48.7, -27.0]]

    _edit(copy, move)
    m = load_building(gdc_building).load_map("2")
    assert m.value_at(-49.35, -27.6) != 0  # the premise: that spot is not free
    p = _one(check_building(copy), "elevators[east].stops.2.door")
    assert "hallway side" in p.message and "order" in p.fix


def test_mislabelled_feature_is_named(copy):
    def feats(r):
        r["floors"][0]["features"] = {"pillar_a": [0.0, 0.0], "pillar_b": [10.0, 0.0]}
        r["floors"][1]["features"] = {
            "pillar_a": [10.0, 0.0],
            "pillar_b": [0.0, 0.0],
        }  # labels swapped on floor 3

    _edit(copy, feats)
    problems = check_building(copy)
    hit = [p for p in problems if "features.pillar_" in p.field]
    assert hit and "disagrees" in hit[0].message and "mislabelled" in hit[0].fix


def test_cli_building_check_prints_problems_and_fails(copy, capsys):
    _edit(copy, lambda r: r["elevators"][0]["stops"].update({"7": {"door": [[0, 0], [1, 0]]}}))
    assert liftnav(["building", "check", str(copy)]) == 1
    out = capsys.readouterr().out
    assert "elevators[east].stops.7" in out and "fix:" in out and str(copy) in out


def test_cli_building_check_ok(gdc_building, capsys):
    assert liftnav(["building", "check", str(gdc_building)]) == 0
    assert "ok:" in capsys.readouterr().out


def test_a_stop_without_a_lantern_has_one_centred_above_its_door(gdc_building):
    door = load_building(gdc_building).elevators["east"].stops["2"]
    assert door.lantern is None
    x, y, z = door.lantern_xyz
    (cx, cy), (nx, ny) = door.center, door.inward_normal
    assert z == pytest.approx(2.25)  # above the 2.1 m door
    assert (x - cx, y - cy) == pytest.approx((-0.03 * nx, -0.03 * ny))  # on the wall's hallway face


def test_a_given_lantern_is_kept_and_a_bad_one_named(copy):
    _edit(copy, lambda r: r["elevators"][0]["stops"]["2"].update({"lantern": [-4.0, -3.2, 1.9]}))
    assert load_building(copy).elevators["east"].stops["2"].lantern_xyz == (-4.0, -3.2, 1.9)
    for bad, words in (
        ([1.0, 2.0], "[x, y, z]"),
        ([-4.0, -3.2, 7.0], "height"),
        ([20.0, 20.0, 2.2], "from its door"),
    ):
        _edit(copy, lambda r, v=bad: r["elevators"][0]["stops"]["2"].update({"lantern": v}))
        p = _one(check_building(copy), "elevators[east].stops.2.lantern")
        assert words in p.message and "[x, y, z]" in p.fix
