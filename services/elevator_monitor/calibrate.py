"""Pressure per floor from recorded rides (the paper's Sec. IV and Fig. 8).

Method: the paper rode the elevator on six days of a month and found the base pressure moving
from day to day while the difference between consecutive floors stayed near 48 Pa. Here each log's
pressure series is cut into rides: stretches where the least-squares slope over a short window
exceeds ``moving_rate_pa_s``; a ride's dp is the mean pressure just after it minus just before
it (HVAC wobbles below half a floor are dropped). Its number of floors comes from the floors the
log itself confirms (``elevator/floor`` with ``confirmed``) or the simulator's truth, else from
a prior (``round(-dp / prior)``). Pa per floor is the least-squares fit through the origin of
-dp against floors; the spread is the standard deviation of -dp / floors over the rides.

``rides_from_series`` and ``fit`` are pure; ``calibrate_logs`` reads MCAP logs with
``shared.mcaplog``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from shared.codec import DecodeError, decode
from shared.mcaplog import read_log
from shared.msgs import FloorState, Pressure, RobotTruth

DAY_TO_DAY_DENSITY = 0.01  # air density between days at one pressure and sensor temperature (~3 K)


class CalibrationError(ValueError):
    """Logs that do not hold enough rides to calibrate."""


@dataclass(frozen=True)
class Ride:
    start_ns: int
    end_ns: int
    delta_pa: float  # pressure after minus before [Pa]
    floors: int  # signed: + up
    source: str  # "log" (confirmed floors), "truth", "prior"


def moving_segments(
    t_s: np.ndarray,
    p: np.ndarray,
    window_s: float = 2.5,
    moving_rate_pa_s: float = 5.0,
    merge_s: float = 2.0,
) -> list[tuple[int, int]]:
    """Index ranges [i, j) where the windowed pressure slope exceeds the moving rate."""
    n = len(t_s)
    if n < 5:
        return []
    dt = float(np.median(np.diff(t_s)))
    w = max(3, int(round(window_s / dt)))
    if n <= w:
        return []
    k = np.arange(w) - (w - 1) / 2
    slope = np.convolve(p, k[::-1] / (dt * float((k * k).sum())), mode="valid")  # LS slope
    moving = np.zeros(n, bool)
    moving[w // 2 : w // 2 + len(slope)] = np.abs(slope) > moving_rate_pa_s
    edges = np.flatnonzero(np.diff(np.concatenate(([0], moving.view(np.int8), [0]))))
    segs = list(zip(edges[0::2].tolist(), edges[1::2].tolist(), strict=True))
    merged: list[tuple[int, int]] = []
    for a, b in segs:
        if merged and t_s[a] - t_s[merged[-1][1] - 1] < merge_s:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    return merged


def rides_from_series(
    t_ns: np.ndarray,
    p: np.ndarray,
    label_level_at=None,
    prior_pa: float | None = None,
    min_floor_fraction: float = 0.5,
    settle_s: float = 1.0,
    mean_s: float = 2.0,
) -> list[Ride]:
    """Rides in one pressure series. ``label_level_at(t_ns, after: bool) -> int | None`` gives
    the known level before/after a ride; else ``prior_pa`` rounds dp to floors."""
    t_s = (np.asarray(t_ns, np.int64) - int(t_ns[0])) * 1e-9
    p = np.asarray(p, float)
    out: list[Ride] = []
    for a, b in moving_segments(t_s, p):
        before = (t_s >= t_s[a] - settle_s - mean_s) & (t_s < t_s[a] - settle_s)
        after = (t_s > t_s[b - 1] + settle_s) & (t_s <= t_s[b - 1] + settle_s + mean_s)
        if before.sum() < 3 or after.sum() < 3:
            continue
        dp = float(p[after].mean() - p[before].mean())
        floors, source = None, ""
        if label_level_at is not None:
            t_before = int(t_ns[0]) + int((t_s[a] - settle_s) * 1e9)
            t_after = int(t_ns[0]) + int((t_s[b - 1] + settle_s) * 1e9)
            lv0, lv1 = label_level_at(t_before, False), label_level_at(t_after, True)
            if lv0 is not None and lv1 is not None:
                floors, source = lv1 - lv0, "log"
        if floors is None and prior_pa:
            if abs(dp) < min_floor_fraction * prior_pa:
                continue  # an HVAC wobble, not a ride
            floors, source = round(-dp / prior_pa), "prior"
        if not floors:
            continue
        out.append(Ride(int(t_ns[a]), int(t_ns[b - 1]), dp, int(floors), source))
    return out


def fit(rides: list[Ride]) -> dict:
    """Pa per floor (least squares through the origin) and its spread over the rides."""
    if len(rides) < 2:
        raise CalibrationError(
            f"found {len(rides)} ride(s); need at least 2 rides between known floors"
        )
    n = np.array([r.floors for r in rides], float)
    dp = np.array([r.delta_pa for r in rides], float)
    ppf = float((-dp * n).sum() / (n * n).sum())
    per_floor = -dp / n
    resid = -dp - ppf * n
    se = math.sqrt(float((resid**2).sum()) / (len(rides) - 1) / float((n * n).sum()))
    return {
        "pressure_per_floor_pa": round(ppf, 3),
        "spread_pa": round(float(np.std(per_floor, ddof=1)), 3),
        # what the monitor needs: the fit's standard error and 1 % of day-to-day air density
        "pressure_per_floor_sd_pa": round(math.hypot(se, DAY_TO_DAY_DENSITY * ppf), 3),
        "rides": len(rides),
        "floors_ridden": int(np.abs(n).sum()),
        "per_floor_min_pa": round(float(per_floor.min()), 3),
        "per_floor_max_pa": round(float(per_floor.max()), 3),
        "rides_detail": [
            {
                "start_ns": r.start_ns,
                "floors": r.floors,
                "delta_pa": round(r.delta_pa, 2),
                "source": r.source,
            }
            for r in rides
        ],
    }


def calibrate_logs(
    paths: list[str],
    robot: str = "*",
    prior_pa: float | None = None,
    levels: dict[str, int] | None = None,
) -> dict:
    """Read pressure and floor labels from MCAP logs and fit; one series per robot per file."""
    from shared import keys

    pk = keys.pressure(robot) if robot != "*" else "liftnav/*/sensor/pressure"
    fk = keys.elevator_floor(robot) if robot != "*" else "liftnav/*/elevator/floor"
    series: dict[tuple[str, str], list[tuple[int, float]]] = {}
    labels: dict[tuple[str, str], list[tuple[int, int]]] = {}
    temps: list[float] = []
    for m in read_log(paths, keys=[pk, fk, "liftnav/sim/truth/*"]):
        rb = m.key.split("/")[1]
        try:
            if m.key.endswith("/sensor/pressure"):
                msg = decode(m.data, Pressure, m.key)
                series.setdefault((m.file, rb), []).append(
                    (msg.header.stamp_ns or m.log_time_ns, msg.pressure_pa)
                )
                temps.append(msg.temperature_c)
            elif m.key.endswith("/elevator/floor"):
                fs = decode(m.data, FloorState, m.key)
                if fs.confirmed and fs.level is not None:
                    labels.setdefault((m.file, rb), []).append(
                        (fs.header.stamp_ns or m.log_time_ns, fs.level)
                    )
            elif levels and m.tag.startswith("RobotTruth"):
                tr = decode(m.data, RobotTruth, m.key)
                rb = m.key.split("/")[-1]
                if tr.floor_id in levels:
                    labels.setdefault((m.file, rb), []).append(
                        (tr.header.stamp_ns or m.log_time_ns, levels[tr.floor_id])
                    )
        except DecodeError:
            continue
    if not series:
        raise CalibrationError(f"no Pressure messages on {pk} in {', '.join(map(str, paths))}")
    rides: list[Ride] = []
    medians = []
    for key, samples in series.items():
        samples.sort()
        t = np.array([s[0] for s in samples], np.int64)
        p = np.array([s[1] for s in samples], float)
        lab = sorted(labels.get(key, []))
        level_at = _label_lookup(lab) if lab else None
        rides += rides_from_series(t, p, level_at, prior_pa)
        medians.append(float(np.median(p)))
    result = fit(rides)
    # air density (so Pa per floor) is proportional to pressure: the monitor scales by p / this
    result["calibration_pressure_pa"] = round(float(np.median(medians)), 1)
    result["calibration_temperature_c"] = round(float(np.median(temps)), 2)
    result["logs"] = [str(Path(x)) for x in paths]
    result["method"] = "least squares of -dp over floors, rides cut where |dp/dt| > 5 Pa/s"
    return result


def _label_lookup(lab: list[tuple[int, int]], max_age_s: float = 60.0):
    ts = np.array([x[0] for x in lab], np.int64)
    lv = [x[1] for x in lab]

    def level_at(t_ns: int, after: bool) -> int | None:
        if after:
            i = int(np.searchsorted(ts, t_ns, "left"))
            ok = i < len(ts) and ts[i] - t_ns <= max_age_s * 1e9
        else:
            i = int(np.searchsorted(ts, t_ns, "right")) - 1
            ok = i >= 0
        return lv[i] if ok else None

    return level_at


def write_calibration(result: dict, path: str | Path) -> None:
    """The YAML the monitor reads (``calibration_file``)."""
    doc = {k: v for k, v in result.items() if k != "rides_detail"}
    doc["rides_detail"] = result.get("rides_detail", [])
    Path(path).write_text(
        "# written by `liftnav elevator calibrate`\n" + yaml.safe_dump(doc, sort_keys=False)
    )


def expected_pa_per_floor(
    storey_m: float, temperature_c: float = 20.0, pressure_pa: float = 101325.0
) -> float:
    """Hydrostatic prior: rho g h with rho = p / (R T) (dry air)."""
    rho = pressure_pa / (287.05 * (temperature_c + 273.15))
    return rho * 9.80665 * storey_m if math.isfinite(rho) else float("nan")
