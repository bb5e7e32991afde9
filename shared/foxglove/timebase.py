"""The deployment's clock for a log's receive times (ARCHITECTURE section 5).

The recorder stamps every record with the wall time it received it, while message headers carry
the deployment's clock: the simulator's (``liftnav/sim/clock``, starting at 08:00 of day 0) or
the robot's wall clock. Foxglove resolves transforms by the ``timestamp`` inside each message and
plays by log time, so the export writes both on one clock: ``ClockMap`` carries a receive time
onto the deployment's clock from the last Clock message received before it, advancing at that
message's real-time factor. With no Clock message the receive time is already that clock.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class ClockMap:
    """Receive (wall) ns -> deployment clock ns, from Clock messages fed in receive order."""

    wall_ns: int = 0
    clock_ns: int = 0
    rtf: float = 1.0
    seen: bool = False

    def on_clock(self, wall_ns: int, clock_ns: int, real_time_factor: float) -> None:
        self.wall_ns, self.clock_ns, self.seen = wall_ns, clock_ns, True
        self.rtf = real_time_factor if real_time_factor > 0 else 1.0

    def map(self, wall_ns: int) -> int:
        if not self.seen:
            return wall_ns
        return self.clock_ns + int((wall_ns - self.wall_ns) * self.rtf)
