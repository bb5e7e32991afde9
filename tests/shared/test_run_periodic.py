"""run_periodic paces in the clock's time, read while it waits."""

from __future__ import annotations

import threading
import time

import pytest

import shared.node as node_mod
from shared.health import HealthStats
from shared.node import run_periodic


class ScriptedClock:
    """Runs at ``speed`` sim seconds per wall second but reports ``rtf`` (a stale figure)."""

    def __init__(self, speed: float, rtf: float) -> None:
        self.speed, self.rtf, self.t0 = speed, rtf, time.monotonic()

    def now_ns(self) -> int:
        return int(1e12 + (time.monotonic() - self.t0) * self.speed * 1e9)

    def real_time_factor(self) -> float:
        return self.rtf


def ticks_in(wall_s: float, period_s: float, clock, step_s: float = 0.0) -> tuple[int, HealthStats]:
    stop, stats, count = threading.Event(), HealthStats("test", "t"), [0]

    def step() -> None:
        count[0] += 1
        if step_s:
            time.sleep(step_s)

    t = threading.Thread(target=run_periodic, args=(period_s, step, stop, stats, clock))
    t.start()
    time.sleep(wall_s)
    stop.set()
    t.join(2.0)
    assert not t.is_alive()
    return count[0], stats


def test_a_stale_low_rtf_does_not_stretch_the_wait() -> None:
    """The sim said RTF 0.01 once and runs at 1.0 again: a sleep worked out at 0.01 would be
    10 s long; the loop reads the clock and ticks every 0.1 s."""
    n, stats = ticks_in(1.0, 0.1, ScriptedClock(speed=1.0, rtf=0.01))
    assert 8 <= n <= 12
    assert stats.loop_overruns == 0


def test_ticks_follow_a_slow_clock_in_its_own_seconds() -> None:
    """At RTF 0.5 a 0.1 s period is 0.2 s of wall time: 5 ticks a wall second."""
    n, _ = ticks_in(1.0, 0.1, ScriptedClock(speed=0.5, rtf=0.5))
    assert 4 <= n <= 7


def test_a_clock_standing_still_still_gets_keepalive_ticks(monkeypatch) -> None:
    monkeypatch.setattr(node_mod, "KEEPALIVE_S", 0.2)
    n, _ = ticks_in(1.0, 0.1, ScriptedClock(speed=0.0, rtf=1.0))
    assert 4 <= n <= 6  # one at the start, then one each 0.2 s of wall time


def test_a_step_longer_than_the_period_is_an_overrun_not_a_backlog() -> None:
    n, stats = ticks_in(1.0, 0.1, ScriptedClock(speed=1.0, rtf=1.0), step_s=0.25)
    assert 3 <= n <= 5  # no burst of catch-up ticks
    assert stats.loop_overruns >= n - 2


def test_without_a_clock_rate_wall_time_paces() -> None:
    n, _ = ticks_in(0.5, 0.1, None)
    assert n == pytest.approx(5, abs=1)
