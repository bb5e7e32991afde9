"""Calibration from MCAP logs: rides on different days, labelled by confirmed floors or a prior."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from services.elevator_monitor.calibrate import CalibrationError, Ride, fit, rides_from_series
from services.elevator_monitor.config import MonitorConfig
from shared import keys
from shared.cli import main as liftnav
from shared.codec import encode
from shared.config import load_config
from shared.mcaplog import McapLogWriter
from shared.msgs import FloorState, Header, Pressure

PPF = 47.3


def day_series(rng, base, rides, dt=0.1):
    """(t_ns, pressure, [(t_ns, level)]) of rides between levels on one day."""
    t, p, labels, level, now = [], [], [], rides[0], 0.0
    z = float(level)
    for nxt in rides[1:] + [rides[-1]]:
        for i in range(60):  # 6 s standing; the monitor confirms the floor once a second
            now += dt
            t.append(now), p.append(base - PPF * z + rng.normal(0, 2.0))
            if i % 10 == 9:
                labels.append((int(now * 1e9), int(round(z))))
        while abs(z - nxt) > 1e-9:
            z += float(np.clip(nxt - z, -0.04, 0.04))
            now += dt
            t.append(now), p.append(base - PPF * z + rng.normal(0, 2.0))
    return np.array(t) * 1e9, np.array(p), labels


def write_log(path, t_ns, p, labels):
    w = McapLogWriter(path)
    for ti, pi in zip(t_ns, p, strict=True):
        w.write(
            keys.pressure("r1"),
            encode(Pressure(header=Header(int(ti), "", "r1"), pressure_pa=float(pi))),
            int(ti),
            int(ti),
            "Pressure/1",
        )
    for ti, lv in labels:
        w.write(
            keys.elevator_floor("r1"),
            encode(
                FloorState(header=Header(ti, "", "r1"), floor_id=str(lv), level=lv, confirmed=True)
            ),
            ti,
            ti,
            "FloorState/1",
        )
    w.close()


def test_rides_and_fit_from_a_series_with_a_prior():
    rng = np.random.default_rng(0)
    t, p, _ = day_series(rng, 100900.0, [3, 9, 4, 5, 1])
    rides = rides_from_series(t.astype(np.int64), p, prior_pa=48.0)
    assert [r.floors for r in rides] == [6, -5, 1, -4]
    res = fit(rides)
    assert res["pressure_per_floor_pa"] == pytest.approx(PPF, abs=0.8)


def test_fit_needs_two_rides():
    with pytest.raises(CalibrationError):
        fit([Ride(0, 1, -48.0, 1, "prior")])


def test_cli_calibrates_rides_of_different_days_and_the_monitor_reads_it(tmp_path, capsys):
    rng = np.random.default_rng(1)
    logs = []
    for day, base in enumerate((100400.0, 101100.0, 100750.0)):  # the base moves by hundreds of Pa
        t, p, labels = day_series(rng, base, [3, 9, 3, 6][day:] + [2])
        path = tmp_path / f"day{day}.mcap"
        shift = int(day * 86400e9)
        write_log(path, t + shift, p, [(ti + shift, lv) for ti, lv in labels])
        logs.append(str(path))
    out = tmp_path / "cal.yaml"
    assert (
        liftnav(
            [
                "elevator",
                "calibrate",
                *logs,
                "--robot",
                "r1",
                "--prior-pa",
                "40",
                "--write",
                str(out),
            ]
        )
        == 0
    )
    doc = yaml.safe_load(out.read_text())
    assert doc["pressure_per_floor_pa"] == pytest.approx(PPF, abs=0.5)  # labels, not the bad prior
    assert 0 < doc["spread_pa"] < 2.0 and doc["rides"] >= 6
    assert {r["source"] for r in doc["rides_detail"]} == {"log"}
    cfg = tmp_path / "em.yaml"
    cfg.write_text(f"calibration_file: {out.name}\n")
    fp = load_config(MonitorConfig, cfg).floor_params()
    assert fp.pressure_per_floor_pa == pytest.approx(doc["pressure_per_floor_pa"])
    # the monitor takes the fit's uncertainty (not the per-ride scatter) and the log's pressure
    # and temperature
    assert 0.01 * PPF <= doc["pressure_per_floor_sd_pa"] < doc["spread_pa"] + 0.01 * PPF
    assert fp.spread_pa == pytest.approx(doc["pressure_per_floor_sd_pa"])
    assert (
        fp.calibration_pressure_pa == pytest.approx(doc["calibration_pressure_pa"])
        and 99_000 < fp.calibration_pressure_pa < 102_000
    )
    assert fp.calibration_temperature_c == pytest.approx(20.0)  # Pressure's default temperature


def test_cli_bad_input_is_one_line(tmp_path, capsys):
    assert liftnav(["elevator", "calibrate", str(tmp_path / "missing.mcap")]) == 2
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not mcap")
    assert liftnav(["elevator", "calibrate", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("liftnav: error:") for line in err)
