"""Helpers for the driver tests: wait for a condition while feeding an emulator."""

from __future__ import annotations

import time


def until(cond, feed=None, timeout_s: float = 30.0, period_s: float = 0.01) -> bool:
    """Call ``feed(t)`` every ``period_s`` until ``cond()``; False after ``timeout_s``
    (generous: on a loaded machine an emulator thread can wait a second for the CPU)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if feed is not None:
            feed(time.monotonic())
        if cond():
            return True
        time.sleep(period_s)
    return False
