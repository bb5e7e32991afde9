"""`liftnav log plot`: the timeline's numbers from a synthetic mission log, and the PNG's panels."""

from __future__ import annotations

import math

import pytest
from PIL import Image

from shared.cli import main as cli_main
from shared.logplot import PANELS, collect, draw
from tests.shared.foxglove import synth


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    return synth.write_synth_log(tmp_path_factory.mktemp("plot") / "in.mcap")


def test_timeline_numbers(log):
    tl = collect(log.path)
    assert [p for _, p in tl.phases] == [
        "go_to_elevator",
        "enter",
        "ride",
        "go_to_destination",
        "done",
    ]
    assert [round(t, 2) for t, _ in tl.phases] == [0.0, 8.0, 12.0, 18.0, 28.0]  # on the sim clock
    assert tl.outcome == "succeeded" and tl.goal_id == "g1"
    t, lv = tl.floor_est
    at = lambda s, x: s[1][max(i for i, ti in enumerate(s[0]) if ti <= x)]  # noqa: E731
    assert (
        at(tl.floor_est, 5.0) == 2
        and math.isnan(at(tl.floor_est, 15.0))
        and at(tl.floor_est, 25.0) == 3
    )
    assert at(tl.doors["east"], 9.0) == 1.0 and at(tl.doors["east"], 5.0) == 0.0
    assert at(tl.speed, 5.0) == pytest.approx(0.5)
    assert at(tl.nearest_track, 5.0) == pytest.approx(math.hypot(2.0, 1.0))
    assert at(tl.cpu["nav"], 20.0) == pytest.approx(0.2 + 0.01 * 20.0)
    assert tl.end_s == pytest.approx(30.0, abs=0.05)


def test_plot_writes_the_six_panels(log, tmp_path):
    out = tmp_path / "timeline.png"
    titles = draw(collect(log.path), out, "synthetic")
    assert titles == list(PANELS)
    img = Image.open(out)
    assert img.size[0] > 1000 and img.size[1] > 1200


def test_cli_plot_and_its_errors(log, tmp_path, capsys):
    assert cli_main(["log", "plot", str(log.path), "--out", str(tmp_path / "t.png")]) == 0
    assert (tmp_path / "t.png").stat().st_size > 10_000
    assert cli_main(["log", "plot", str(log.path), "--out", str(tmp_path / "t.jpg")]) == 2
    assert (
        cli_main(["log", "plot", str(log.path), "--out", str(tmp_path / "u.png"), "--robot", "r9"])
        == 2
    )
    err = capsys.readouterr().err
    assert "name the .png file" in err and "no data of robot r9" in err and "Traceback" not in err
