"""SimClock follows the simulator's Clock messages and extrapolates between them; a read never
goes back (a sim slower than the factor it last said stamps its next message behind what was
extrapolated, and a periodic loop that saw the clock go back ticked at once: 12.5 ticks per
sim second instead of 10 in the fleet node's RTF test), except when a replay restarts."""

from __future__ import annotations

import shared.clock as clock_mod
from shared import keys
from shared.bus import InMemoryBus
from shared.clock import SimClock
from shared.codec import encode
from shared.msgs import Clock, Header

S = 1_000_000_000


class FakeWall:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _setup(monkeypatch):
    wall = FakeWall()
    monkeypatch.setattr(clock_mod.time, "monotonic", wall)
    net = InMemoryBus.Network()
    clock, pub = SimClock(InMemoryBus(net)), InMemoryBus(net)

    def tick(stamp_s: float, rtf: float = 1.0) -> None:
        msg = Clock(header=Header(int(stamp_s * S), "", ""), real_time_factor=rtf)
        pub.publish(keys.sim_clock(), encode(msg))

    return clock, tick, wall


def test_reads_extrapolate_and_never_go_back(monkeypatch):
    clock, tick, wall = _setup(monkeypatch)
    assert clock.now_ns() == 0  # nothing heard yet
    tick(10.0)
    wall.t += 0.05
    read = clock.now_ns()
    assert abs(read - 10.05 * S) < 1e3  # extrapolated at the factor the message said
    tick(10.02)  # the sim ran slower than it said: its stamp is behind the last read
    assert clock.now_ns() == read  # held, not back
    wall.t += 0.05
    assert abs(clock.now_ns() - 10.07 * S) < 1e3
    wall.t += 1.0
    assert abs(clock.now_ns() - 10.12 * S) < 1e3  # extrapolation capped at 0.1 s


def test_a_replay_restarting_takes_the_clock_back(monkeypatch):
    clock, tick, wall = _setup(monkeypatch)
    tick(50.0)
    assert clock.now_ns() == 50 * S
    tick(3.0)  # more than 1 s back: a replay started again
    assert clock.now_ns() == 3 * S
