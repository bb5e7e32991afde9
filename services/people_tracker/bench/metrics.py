"""CLEAR-MOT tracking metrics (Bernardin & Stiefelhagen 2008, "Evaluating multiple object
tracking performance: the CLEAR MOT metrics") and detection recall, for the bench.

Per frame: correspondences of the previous frame are kept while still within ``match_m``;
the rest are assigned by the Hungarian method on distance. A truth object that is matched to a
different hypothesis than last time counts an identity switch. MOTA = 1 - (misses + false
positives + switches) / truth objects; MOTP = mean distance of matches [m].

Don't-care truth: people outside the evaluated region (too far, hidden by walls) are not
required, but a hypothesis on one of them is not a false positive either.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment


@dataclass
class ClearMot:
    match_m: float = 0.5
    gt: int = 0
    misses: int = 0
    false_positives: int = 0
    switches: int = 0
    matches: int = 0
    dist_sum_m: float = 0.0
    last_match: dict[int, int] = field(default_factory=dict)  # truth id -> hypothesis id

    def frame(
        self,
        truth: dict[int, tuple[float, float]],
        hyps: dict[int, tuple[float, float]],
        dont_care: list[tuple[float, float]] | None = None,
    ) -> None:
        """One evaluated frame: required truth positions, hypothesis positions, don't-care
        points."""
        self.gt += len(truth)
        pairs: dict[int, int] = {}
        used_h: set[int] = set()
        for t, h in self.last_match.items():  # keep last frame's correspondences still valid
            if t in truth and h in hyps and _d(truth[t], hyps[h]) <= self.match_m:
                pairs[t] = h
                used_h.add(h)
        tl = [t for t in truth if t not in pairs]
        hl = [h for h in hyps if h not in used_h]
        if tl and hl:
            cost = np.array([[_d(truth[t], hyps[h]) for h in hl] for t in tl])
            rows, cols = linear_sum_assignment(np.where(cost <= self.match_m, cost, 1e6))
            for r, c in zip(rows, cols, strict=True):
                if cost[r, c] <= self.match_m:
                    pairs[tl[r]] = hl[c]
                    used_h.add(hl[c])
        for t, h in pairs.items():
            prev = self.last_match.get(t)
            if prev is not None and prev != h:
                self.switches += 1
            self.last_match[t] = h
            self.matches += 1
            self.dist_sum_m += _d(truth[t], hyps[h])
        self.misses += len(truth) - len(pairs)
        care = dont_care or []
        for h, xy in hyps.items():
            if h not in used_h and not any(_d(xy, p) <= self.match_m for p in care):
                self.false_positives += 1

    def summary(self) -> dict[str, float]:
        gt = max(self.gt, 1)
        return {
            "mota": round(1.0 - (self.misses + self.false_positives + self.switches) / gt, 4),
            "motp_m": round(self.dist_sum_m / max(self.matches, 1), 4),
            "id_switches": self.switches,
            "recall": round(self.matches / gt, 4),
            "precision": round(self.matches / max(self.matches + self.false_positives, 1), 4),
            "gt": self.gt,
            "misses": self.misses,
            "false_positives": self.false_positives,
        }


@dataclass
class Recall:
    """Share of truth points with a detection within ``match_m`` (one detection per truth), by
    distance bin."""

    match_m: float = 0.5
    bins_m: tuple[float, ...] = (0.0, 2.0, 4.0, 6.0, 8.0)
    hits: dict[str, int] = field(default_factory=dict)
    total: dict[str, int] = field(default_factory=dict)

    def frame(
        self, truth: list[tuple[float, float, float]], dets: list[tuple[float, float]]
    ) -> None:
        """``truth``: (x, y, distance from the sensor); ``dets``: (x, y)."""
        if not truth:
            return
        found = np.zeros(len(truth), bool)
        if dets:
            cost = np.array([[_d(t[:2], d) for d in dets] for t in truth])
            rows, cols = linear_sum_assignment(cost)
            found[rows[cost[rows, cols] <= self.match_m]] = True
        for (_, _, dist), f in zip(truth, found, strict=True):
            k = self._bin(dist)
            self.total[k] = self.total.get(k, 0) + 1
            self.hits[k] = self.hits.get(k, 0) + int(f)

    def _bin(self, d: float) -> str:
        for lo, hi in zip(self.bins_m[:-1], self.bins_m[1:], strict=True):
            if lo <= d < hi:
                return f"{lo:g}-{hi:g}m"
        return f">{self.bins_m[-1]:g}m"

    def recall(self, max_m: float) -> float | None:
        """Recall over the bins up to ``max_m``; None with no truth there (JSON null, not NaN)."""
        keys = [
            k for k in self.total if not k.startswith(">") and float(k.split("-")[1][:-1]) <= max_m
        ]
        n = sum(self.total[k] for k in keys)
        return round(sum(self.hits[k] for k in keys) / n, 4) if n else None

    def by_distance(self) -> dict[str, float]:
        return {
            k: round(self.hits[k] / self.total[k], 3)
            for k in sorted(self.total, key=lambda s: (s.startswith(">"), s))
        }


def _d(a: tuple[float, float], b: tuple[float, float]) -> float:
    return float(np.hypot(a[0] - b[0], a[1] - b[1]))
