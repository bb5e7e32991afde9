"""What a restarted floor monitor needs to go on (``FloorMonitor`` inherits it): the anchor,
the departure reference while travelling, the learnt Pa/m; saved by the node in its state folder
(``anchor_file``)."""

from __future__ import annotations

import math

from services.elevator_monitor.core_floor_evidence import Level
from services.elevator_monitor.core_floor_params import RideStage


class FloorSnapshot:
    def snapshot(self) -> dict:
        """What a restarted monitor needs to go on: the anchor, the departure reference, Pa/m."""
        ref = self._ref
        return {
            "stage": "travel"
            if self.state in (RideStage.RIDING, RideStage.STOPPED)
            else ("at_floor" if self.stage == "at_floor" and self.p0 is not None else "unknown"),
            "f0": self.f0,
            "p0": self.p0,
            "ref": None if ref is None else [ref.value_pa, ref.sd_pa, ref.n, ref.t_mid_s],
            "k_pa_m": self.k_pa_m,
            "k_sd": self.k_sd,
            "elevator_id": self.elevator_id,
        }

    def resume(self, snap: dict) -> bool:
        """Go on from a ``snapshot()`` (instead of ``start``): at the saved floor with its
        reference pressure (not provisional), or travelling from it. The first pressure sample
        checks an at-floor resume: the car may have moved while the monitor was down. Returns
        False (nothing changed) for a snapshot with no anchor; raises ValueError on a bad one."""
        stage, f0, p0 = snap["stage"], str(snap["f0"]), snap["p0"]
        if stage == "unknown":
            return False
        if stage not in ("at_floor", "travel") or f0 not in self.level_of:
            raise ValueError(f"no such anchor: stage {stage!r}, floor {f0!r}")
        p0 = float(p0)
        ref = snap["ref"]
        if stage == "travel" and ref is None:
            raise ValueError("a travelling snapshot needs its departure reference")
        if not math.isfinite(p0):
            raise ValueError(f"reference pressure {p0!r} is not a number")
        self.k_pa_m, self.k_sd = float(snap["k_pa_m"]), float(snap["k_sd"])
        self.elevator_id = str(snap.get("elevator_id", ""))
        self._fire("anchor", f"resumed at floor {f0} from the saved state")
        self._anchor(f0, p0)
        if stage == "travel":
            v, sd, n, t_mid = ref
            self._ref, self._base = Level(float(v), float(sd), int(n), float(t_mid)), None
            self._fire("depart", f"resumed travelling from floor {f0}")
        else:
            self._check_resume = True
        return True
