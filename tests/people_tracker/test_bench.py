"""The bench runs end to end on the simulator (legs only, a few seconds) and reports every metric."""

from __future__ import annotations

import argparse

import pytest

from services.people_tracker import bench


def test_bench_short_run_reports_all_metrics(gdc_building):
    pytest.importorskip("services.hw_bridge.core_world")
    p = argparse.ArgumentParser()
    bench.add_arguments(p)
    args = p.parse_args(["--building", str(gdc_building), "--runs", "1", "--duration-s", "4", "--no-camera", "--timing-reps", "5"])
    out = bench.run(args)
    for k in ("mota", "motp_m", "id_switches", "recall_5m", "precision", "legs_recall_8m", "tracker_ms"):
        assert k in out
    assert out["gt_5m"] > 0 and "yolo_ms_416" not in out  # no camera: no YOLO timing
    assert 0.0 <= out["recall_5m"] <= 1.0 and out["motp_m"] < 0.5
    assert out["mota"] > 0.5  # a few seconds of standing and walking people near the robot
