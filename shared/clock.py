"""Clocks for node adapters (ARCHITECTURE section 5). Algorithm cores never read a clock.

- ``WallClock``: the robot's wall clock.
- ``SimClock``: follows ``liftnav/sim/clock`` (the simulator, or a log being replayed), and
  between two clock messages advances at the last real-time factor, never more than
  ``max_extrapolation_s`` beyond the last message.
- ``ManualClock``: set by hand, for tests.

``real_time_factor()`` says how fast the clock runs against the wall: the runner's tick loop
paces a service's period in the clock's seconds with it (``shared.node.run_periodic``), so on
sim time a 10 Hz tick is 10 ticks per *simulated* second, whatever speed the simulator runs at.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol

from shared import keys
from shared.codec import DecodeError, decode
from shared.msgs import Clock as ClockMsg


class Clock(Protocol):
    def now_ns(self) -> int: ...


class WallClock:
    def now_ns(self) -> int:
        return time.time_ns()

    def real_time_factor(self) -> float:
        return 1.0


class ManualClock:
    def __init__(self, start_ns: int = 0) -> None:
        self.t = start_ns

    def now_ns(self) -> int:
        return self.t

    def set(self, t_ns: int) -> None:
        self.t = t_ns

    def advance(self, dt_s: float) -> None:
        self.t += int(dt_s * 1e9)


class SimClock:
    """Follows Clock messages on the bus; ``now_ns()`` is 0 until the first one arrives."""

    def __init__(self, bus, max_extrapolation_s: float = 0.1) -> None:
        self._lock = threading.Lock()
        self._last_ns = 0
        self._last_wall = 0.0
        self._rtf = 1.0
        self._max_ns = int(max_extrapolation_s * 1e9)
        self._read_ns = 0  # the latest now_ns() returned: the clock never reads earlier
        self.received = threading.Event()
        self._sub = bus.subscribe(keys.sim_clock(), self._on_clock)

    def _on_clock(self, key: str, payload: bytes) -> None:
        try:
            msg = decode(payload, ClockMsg, key)
        except DecodeError:
            return
        with self._lock:
            if msg.header.stamp_ns < self._last_ns - 1_000_000_000:
                # a replay restarted: follow it back
                self._last_ns = self._read_ns = msg.header.stamp_ns
            self._last_ns = max(self._last_ns, msg.header.stamp_ns)
            self._last_wall = time.monotonic()
            self._rtf = msg.real_time_factor
        self.received.set()

    def now_ns(self) -> int:
        with self._lock:
            if not self._last_ns:
                return 0
            ahead = int((time.monotonic() - self._last_wall) * 1e9 * self._rtf)
            # a sim slower than the factor it last said: the next message's stamp is behind
            # what was extrapolated, and a clock read going back would tick periodic loops early
            self._read_ns = max(self._read_ns, self._last_ns + min(ahead, self._max_ns))
            return self._read_ns

    def real_time_factor(self) -> float:
        """Sim seconds per wall second, as the last Clock message said (1.0 before any)."""
        with self._lock:
            return self._rtf if self._rtf > 0 else 1.0

    def wait(self, timeout_s: float) -> bool:
        return self.received.wait(timeout_s)

    def close(self) -> None:
        self._sub.close()


def make_clock(use_sim_time: bool, bus) -> Clock:
    return SimClock(bus) if use_sim_time else WallClock()
