"""The simulator's real-time factor in ``auto`` mode: the largest this machine sustains.

Once a second the simulator reports the share of a core its stepping took (``busy``) and the
factor it achieved; ``AutoRtf.update`` returns the next target. The sim's own share is held
at ``busy_share`` of a core (the rest of the machine runs the robots' services, whose work
grows with the factor too), and a target the machine did not reach (the sim starved of CPU)
drops to what was reached; services that report tick overruns (their ticks no longer fit their
period at this speed: ``lagging``) take it down by ``lag_step`` and keep it from rising.
Multiplicative steps, at most x1.25 up per update, so a fleet run settles within seconds and
never oscillates by more than a step.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class AutoRtf:
    target: float = 0.5
    lo: float = 0.02
    hi: float = 1.0
    busy_share: float = 0.35  # of one core: the simulator's share of the machine
    max_up: float = 1.25
    lag_step: float = 0.8

    def update(self, busy: float, achieved: float, lagging: int = 0, quantum: float = 0.0) -> float:
        """The next target from the sim's busy share of a core, the factor achieved, and how
        many services overran their ticks in the last window; ``quantum``: the resolution of
        ``achieved`` (one physics step over the window), within which it is no shortfall."""
        want = self.target * (self.busy_share / busy if busy > 1e-3 else self.max_up)
        want = min(want, self.target * (self.lag_step if lagging else self.max_up))
        if achieved + quantum < 0.9 * self.target:  # asked for more than the machine gave
            want = min(want, achieved)
        self.target = min(max(want, self.lo), self.hi)
        return self.target
