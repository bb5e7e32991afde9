"""A busy machine on purpose: ``Stress(n)`` runs n busy-loop processes (each takes one core if
it can) beside the system for a whole mission, so the mission bench shows how the robot does
when its computer is overloaded."""

from __future__ import annotations

import subprocess
import sys


class Stress:
    def __init__(self, n: int) -> None:
        self.n = max(0, int(n))
        self._procs: list[subprocess.Popen] = []

    def start(self) -> None:
        for _ in range(self.n):
            self._procs.append(
                subprocess.Popen(
                    [sys.executable, "-c", "while True: pass"],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )

    def stop(self) -> None:
        for p in self._procs:
            p.kill()
        for p in self._procs:
            p.wait(10)
        self._procs.clear()
