"""Building frame, alignment sidecar, config and ``liftnav align``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from services.map_mux.alignment import (
    BuildingFrames,
    FloorLink,
    align_all,
    align_floors,
    load_alignment,
    save_alignment,
)
from services.map_mux.config import MapMuxConfig
from services.map_mux.core_align import AlignmentError
from shared.building import load_building
from shared.cli import main
from shared.config import ConfigError, load_config
from shared.geometry import SE2
from tests.map_mux.helpers import gdc_copy


def test_transforms_compose_through_the_reference():
    fr = BuildingFrames(
        "2",
        {
            "3": FloorLink("3", "2", SE2(1.0, 2.0, 0.3)),
            "4": FloorLink("4", "2", SE2(-5.0, 0.5, -1.2)),
        },
    )
    p = np.array([3.0, -4.0])
    direct = fr.get("3").inverse().apply(fr.get("4").apply(p))
    assert fr.between("4", "3").apply(p) == pytest.approx(direct)
    assert fr.between("3", "3").apply(p) == pytest.approx(p)
    assert fr.between("2", "3") == fr.get("3").inverse()
    with pytest.raises(AlignmentError, match="floor '9' has no transform"):
        fr.get("9")


def test_sidecar_round_trip_and_errors(tmp_path, gdc_building):
    b = load_building(gdc_building)
    fr = BuildingFrames("2", {"3": FloorLink("3", "2", SE2(0.04, -0.15, 0.0018), 0.29, "refine")})
    save_alignment(tmp_path / "a.yaml", "gdc", fr)
    back = load_alignment(tmp_path / "a.yaml", b)
    assert back.get("3") == fr.get("3") and back.to_reference["3"].method == "refine"
    (tmp_path / "bad.yaml").write_text(
        yaml.safe_dump({"transforms": {"7": {"x": 0, "y": 0, "yaw": 0}}})
    )
    with pytest.raises(AlignmentError, match=r"bad.yaml: transforms.7: unknown floor"):
        load_alignment(tmp_path / "bad.yaml", b)
    (tmp_path / "ref.yaml").write_text(yaml.safe_dump({"reference_floor": "3", "transforms": {}}))
    with pytest.raises(AlignmentError, match="reference_floor '3' differs"):
        load_alignment(tmp_path / "ref.yaml", b)


def test_fewer_than_two_common_features_names_both_floors(tmp_path):
    b = load_building(gdc_copy(tmp_path, drop_elevators_on=("3",)))
    with pytest.raises(AlignmentError, match=r"floors '3' and '2' share 0 feature"):
        align_floors(b, "3", "2", "closed", np.random.default_rng(0))
    frames, problems = align_all(b, "closed", np.random.default_rng(0))
    assert frames.to_reference == {} and "share 0 feature" in problems["3"]


def test_align_all_chains_through_an_aligned_floor(tmp_path):
    b = load_building(
        gdc_copy(
            tmp_path,
            [
                {
                    "id": "4",
                    "level": 4,
                    "map": str(tmp_path / "x.yaml"),
                    "features": {"p": [0, 0], "q": [10, 0]},
                }
            ],
        )
    )
    b.floors["3"].features.update(
        {"p": (1.0, 1.0), "q": (1.0, 11.0)}
    )  # floor 4 = floor 3 turned 90 deg and moved
    frames, problems = align_all(b, "closed", np.random.default_rng(0))
    assert problems == {} and frames.to_reference["4"].method == "closed via 3"
    t43 = frames.between("4", "3")
    assert t43.apply(np.array([10.0, 0.0])) == pytest.approx([1.0, 11.0], abs=1e-9)
    assert t43.yaw == pytest.approx(math.pi / 2)


def test_config_validation(tmp_path):
    assert load_config(MapMuxConfig, "deploy/params/map_mux.yaml") == MapMuxConfig()
    for text, match in [
        ("startup_align_method: magic\n", "startup_align_method"),
        ("align: {ransac: {inlier_m: -1}}\n", "inlier_m"),
        ("align: {pso: {n_particles: many}}\n", "align.pso.n_particles: must be a finite number"),
        ("colour: red\n", "colour: unknown field"),
        ("require_confirmed: 1\n", "true or false"),
    ]:
        (tmp_path / "c.yaml").write_text(text)
        with pytest.raises(ConfigError, match=match):
            load_config(MapMuxConfig, tmp_path / "c.yaml")


@pytest.mark.parametrize("method", ["closed", "pso", "ransac", "refine"])
def test_liftnav_align_prints_one_json_object(gdc_building, capsys, method):
    assert (
        main(
            ["align", str(gdc_building), "--floor", "3", "--to", "2", "--method", method, "--json"]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert (out["from"], out["to"], out["method"]) == ("3", "2", method)
    assert set(out["residuals_m"]) == {
        f"elevator:{e}:{s}" for e in ("east", "south", "west") for s in ("left", "right")
    }
    assert abs(out["x_m"]) < 0.2 and abs(out["y_m"]) < 0.2 and abs(out["yaw_rad"]) < 0.02
    assert 0.2 < out["rms_m"] < 0.35
    if method == "pso":
        assert (
            out["trace_j"][-1] == pytest.approx(out["cost_j"]) and out["cost_j"] <= 0.37911 * 1.01
        )
    if method == "refine":
        assert out["detail"]["accepted"] is True


def test_liftnav_align_all_writes_the_sidecar_and_plots(gdc_building, tmp_path, capsys):
    side = tmp_path / "alignment.yaml"
    assert main(["align", str(gdc_building), "--all", "--write", "--out", str(side), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["written"] == str(side) and set(out["transforms"]) == {"3"}
    frames = load_alignment(side, load_building(gdc_building))
    assert frames.get("3").x == pytest.approx(out["transforms"]["3"]["x_m"])
    png = tmp_path / "o.png"
    assert main(["align", str(gdc_building), "--floor", "3", "--plot", str(png)]) == 0
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"


def test_liftnav_align_bad_input_is_one_line(tmp_path, capsys):
    b = gdc_copy(tmp_path, drop_elevators_on=("3",))
    assert main(["align", str(b), "--floor", "3", "--to", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "floors '3' and '2' share 0 feature" in err
    assert main(["align", str(b), "--floor", "8"]) == 2
    assert "unknown floor '8'" in capsys.readouterr().err
    assert main(["align", str(tmp_path / "none.yaml"), "--floor", "3"]) == 2
