"""The floor monitor's anchor on disk: a restarted elevator_monitor (supervisord brings it back
within a second or two) goes on from the floor and reference pressure it had, instead of the
deployment's initial floor, which a planner already riding would revoke. Written atomically when
the anchor changes and about once a second while it drifts; read at start when younger than
``MAX_ANCHOR_FILE_AGE_S`` (wall clock: a file from an earlier run is not where the robot is)."""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path

log = logging.getLogger("liftnav.elevator_monitor")
MAX_ANCHOR_FILE_AGE_S = 120.0


def save_anchor(path: Path, snapshot: dict) -> bool:
    """Write the snapshot (False, said in the log, when it cannot be written)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps({**snapshot, "wall_time_s": time.time()}))
        os.replace(tmp, path)
        return True
    except OSError as exc:
        log.warning("cannot save the floor anchor to %s: %s", path, exc)
        return False


def load_anchor(path: Path, max_age_s: float = MAX_ANCHOR_FILE_AGE_S) -> dict | None:
    """The saved snapshot, or None (no file, too old, unreadable: said once in the log)."""
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict):
            raise ValueError("not a JSON object")
        if time.time() - float(data["wall_time_s"]) > max_age_s:
            return None
        return data
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        log.warning("saved floor anchor %s not used: %s", path, exc)
        return None
