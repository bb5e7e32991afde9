"""How fast the robot may drive given how old its inputs are: on a busy machine scans, odometry
and people tracks arrive late, and a robot driving at full speed on a pose or a crowd from a
second ago is driving blind. Each input's age maps to a speed factor: 1 while fresh, falling
linearly to ``min_factor`` at its stop age, 0 beyond it (the robot stops, the goal stays). The
slowest input decides. An input is watched from its first message on (a lidar that stops, a
people tracker that hangs); one never heard does not limit the speed (nav cannot localise
without scans anyway, and a deployment may run without a people tracker). Pure: ages in,
factor and the reason out.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FreshnessParams:
    scan_fresh_s: float = 0.4  # scans are 50 ms apart at 20 Hz
    scan_stop_s: float = 1.5
    odom_fresh_s: float = 0.3
    odom_stop_s: float = 1.0
    people_fresh_s: float = 1.0  # the tracker's output lags its scan by its processing time
    people_stop_s: float = 4.0
    min_factor: float = 0.3  # the speed factor at the stop age, before stopping


@dataclass(frozen=True)
class SpeedLimit:
    factor: float  # 0 .. 1, multiplies the goal's speed factor
    reason: str  # "" when every input is fresh


def _factor(age_s: float, fresh_s: float, stop_s: float, min_factor: float) -> float:
    if age_s <= fresh_s:
        return 1.0
    if age_s > stop_s:
        return 0.0
    return 1.0 - (1.0 - min_factor) * (age_s - fresh_s) / max(stop_s - fresh_s, 1e-9)


def speed_limit(
    scan_age_s: float | None,
    odom_age_s: float | None,
    people_age_s: float | None,
    p: FreshnessParams,
) -> SpeedLimit:
    """The speed factor for inputs this old (None: never received)."""
    worst, reason = 1.0, ""
    for name, age, fresh, stop in (
        ("scan", scan_age_s, p.scan_fresh_s, p.scan_stop_s),
        ("odometry", odom_age_s, p.odom_fresh_s, p.odom_stop_s),
        ("people tracks", people_age_s, p.people_fresh_s, p.people_stop_s),
    ):
        if age is None:
            continue
        f = _factor(age, fresh, stop, p.min_factor)
        why = f"{name} {age:.2f} s old" + (": stopped" if f == 0.0 else ": slowed")
        if f < worst:
            worst, reason = f, why
    return SpeedLimit(worst, reason)
