"""The bench runs end to end on the simulator (legs only, a few seconds), reports every metric."""

from __future__ import annotations

import argparse

from services.people_tracker.bench import run as bench


def test_bench_short_run_reports_all_metrics(gdc_building):
    p = argparse.ArgumentParser()
    bench.add_arguments(p)
    args = p.parse_args(
        [
            "--building",
            str(gdc_building),
            "--runs",
            "1",
            "--duration-s",
            "4",
            "--no-camera",
            "--timing-reps",
            "5",
        ]
    )
    out = bench.run(args)
    for k in (
        "mota",
        "motp_m",
        "id_switches",
        "recall_5m",
        "precision",
        "legs_recall_8m",
        "tracker_ms",
    ):
        assert k in out
    assert out["gt_5m"] > 0 and "yolo_ms_416" not in out  # no camera: no YOLO timing
    assert 0.0 <= out["recall_5m"] <= 1.0 and out["motp_m"] < 0.5
    assert out["mota"] > 0.5  # a few seconds of standing and walking people near the robot


def test_bench_generated_building_reports_each_crowd_and_false_tracks():
    p = argparse.ArgumentParser()
    bench.add_arguments(p)
    args = p.parse_args(
        [
            "--building",
            "generated",
            "--office-people",
            "0,2",
            "--office-duration-s",
            "4",
            "--no-camera",
            "--timing-reps",
            "5",
        ]
    )
    out = bench.run(args)
    assert out["building"] == "generated" and out["runs"] == 1 and not out["camera"]
    for n in (0, 2):
        r = out[f"people_{n}"]
        for k in (
            "mota",
            "motp_m",
            "id_switches",
            "recall_5m",
            "precision",
            "false_tracks_per_min",
            "false_track_s_per_min",
            "max_track_id",
        ):
            assert k in r
        assert 0.06 <= r["minutes"] <= 0.08
    assert (
        out["people_0"]["gt_5m"] == 0 and out["people_0"]["max_track_id"] == 0
    )  # an empty floor: no people made
    assert "people_2.precision>=0.9" in out["targets"]
