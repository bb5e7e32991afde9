"""``liftnav mission``: send a task goal, follow it with a progress line, report as JSON."""

from __future__ import annotations

import json
import math
import sys
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field

from services.task_planner.core_chart import PHASES
from shared import keys
from shared.bus import Bus
from shared.codec import DecodeError, decode
from shared.msgs import Pose2D, TaskCancel, TaskGoal, TaskGoalReply, TaskStatus


class MissionError(ValueError):
    """A mission that could not be sent (bad target, rejected goal, no planner)."""


def parse_target(text: str) -> tuple[str, str, Pose2D | None]:
    """'9:office_905' -> ('9', 'office_905', None); '3:1.5,2.0,0.0' -> ('3', '', Pose2D)."""
    if ":" not in text:
        raise MissionError(
            f"target {text!r} must be FLOOR:LOCATION or FLOOR:X,Y[,YAW], e.g. 9:office_905"
        )
    floor, rest = text.split(":", 1)
    if not floor or not rest:
        raise MissionError(f"target {text!r} must be FLOOR:LOCATION or FLOOR:X,Y[,YAW]")
    parts = rest.split(",")
    if len(parts) in (2, 3):
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            return floor, rest, None
        if not all(math.isfinite(v) for v in vals):
            raise MissionError(f"target {text!r}: X, Y and YAW must be finite numbers")
        return floor, "", Pose2D(vals[0], vals[1], vals[2] if len(vals) == 3 else 0.0)
    return floor, rest, None


@dataclass
class MissionTrace:
    """Statuses seen while following a mission; turns them into the report."""

    goal_id: str
    statuses: list[TaskStatus] = field(default_factory=list)
    done: threading.Event = field(default_factory=threading.Event)

    def add(self, st: TaskStatus) -> None:
        if st.goal_id != self.goal_id:
            return
        self.statuses.append(st)
        if st.outcome in ("succeeded", "failed", "canceled"):
            self.done.set()

    def report(self) -> dict:
        last = self.statuses[-1] if self.statuses else None
        phases = {p: 0.0 for p in PHASES}
        for a, b in zip(self.statuses, self.statuses[1:], strict=False):
            if a.phase in phases:
                phases[a.phase] += max(0.0, b.elapsed_s - a.elapsed_s)
        transitions, prev = [], None
        for st in self.statuses:
            path = "/".join(st.state_path)
            if path != prev:
                transitions.append({"t_s": round(st.elapsed_s, 2), "state": path})
                prev = path
        stuck = (
            {
                "state": transitions[-1]["state"],
                "for_s": round(last.elapsed_s - transitions[-1]["t_s"], 1),
            }
            if transitions
            else None
        )
        return {
            "goal_id": self.goal_id,
            "stuck_in": stuck,  # the last state and how long the mission was in it
            "success": bool(last and last.outcome == "succeeded"),
            "outcome": last.outcome if last else "no status",
            "duration_s": round(last.elapsed_s, 2) if last else 0.0,
            "phase_durations_s": {k: round(v, 2) for k, v in phases.items()},
            "rides": last.rides if last else 0,
            "recalls": last.recalls if last else 0,
            "elevator": last.elevator_id if last else "",
            "final_floor": last.floor_id if last else "",
            "last_error": last.last_error if last else "",
            "transitions": transitions,
        }


def send_goal(
    bus: Bus,
    robot: str,
    floor: str,
    location: str,
    pose: Pose2D | None,
    goal_id: str,
    timeout_s: float = 5.0,
) -> TaskGoalReply:
    goal = TaskGoal(goal_id=goal_id, floor_id=floor, location=location, pose=pose)
    deadline = time.monotonic() + timeout_s
    while True:
        for key, data in bus.query(keys.task_goal(robot), goal, timeout_s=2.0):
            try:
                return decode(data, TaskGoalReply, key)
            except DecodeError as exc:
                raise MissionError(
                    f"task planner answered with an undecodable reply: {exc}"
                ) from None
        if time.monotonic() > deadline:
            raise MissionError(
                f"no task planner answered on {keys.task_goal(robot)} within {timeout_s:.0f} s "
                "(is `liftnav up` running?)"
            )
        time.sleep(0.5)


class PlannerWatch:
    """The planner's liveliness token, looked at every ``period_s``: a token that goes away and
    comes back is a restarted planner, which resumes the mission (its status goes on)."""

    def __init__(self, bus: Bus, robot: str, progress, period_s: float = 2.0) -> None:
        self.bus, self.key, self.progress, self.period_s = (
            bus,
            keys.alive("task_planner", robot),
            progress,
            period_s,
        )
        self.restarts, self._up, self._next = 0, True, 0.0

    def check(self) -> None:
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.period_s
        up = bool(self.bus.alive(self.key, timeout_s=1.0))
        if up == self._up:
            return
        self._up = up
        if not up:
            self.restarts += 1
            print(
                "task_planner went away: waiting for it to come back and resume the mission",
                file=self.progress or sys.stderr,
                flush=True,
            )
        else:
            print(
                "task_planner is back: following the resumed mission",
                file=self.progress or sys.stderr,
                flush=True,
            )


WALL_TIMEOUT_FACTOR = 3.0


def run_mission(
    bus: Bus,
    robot: str,
    target: str,
    timeout_s: float,
    progress=sys.stderr,
    goal_id: str = "",
    on_status: Callable[[TaskStatus], None] | None = None,
) -> dict:
    """Send the goal, follow it to its end (or the timeout: then cancel), return the report;
    ``on_status`` sees the latest status twice a second (the faults bench kills from there).

    ``timeout_s`` is mission time (the planner's clock: sim time in a simulation), so a mission
    on a loaded machine, whose simulator runs slower than real time, gets the same time to
    finish; the wall clock gives up at ``WALL_TIMEOUT_FACTOR`` times it (a stalled clock)."""
    floor, location, pose = parse_target(target)
    goal_id = goal_id or f"mission-{uuid.uuid4().hex[:8]}"
    trace = MissionTrace(goal_id)

    def on_status_payload(key: str, payload: bytes) -> None:
        try:
            trace.add(decode(payload, TaskStatus, key))
        except DecodeError:
            pass  # the planner's health counts its own; a bad status must not stop the follower

    sub = bus.subscribe(keys.task_status(robot), on_status_payload)
    try:
        reply = send_goal(bus, robot, floor, location, pose, goal_id)
        if not reply.accepted:
            raise MissionError(f"goal rejected: {reply.reason}")
        start = time.monotonic()
        last_line = ""
        watch = PlannerWatch(bus, robot, progress)
        while not trace.done.wait(0.5):
            watch.check()
            if trace.statuses and on_status is not None:
                on_status(trace.statuses[-1])
            if trace.statuses:
                st = trace.statuses[-1]
                line = f"{st.phase:<18} {'/'.join(st.state_path):<36} floor {st.floor_id or '?'}"
                if line != last_line and progress is not None:  # a line per change of state
                    print(
                        f"[{st.elapsed_s:6.1f} s] {line}"
                        + (f"  ({st.last_error})" if st.last_error else ""),
                        file=progress,
                        flush=True,
                    )
                    last_line = line
            elapsed = trace.statuses[-1].elapsed_s if trace.statuses else 0.0
            wall = time.monotonic() - start
            if elapsed > timeout_s or wall > WALL_TIMEOUT_FACTOR * timeout_s:
                bus.query(keys.task_cancel(robot), TaskCancel(goal_id=goal_id), timeout_s=2.0)
                trace.done.wait(10.0)
                rep = trace.report()
                rep["success"] = False
                rep["last_error"] = (
                    f"mission timed out after {timeout_s:.0f} s (canceled); {rep['last_error']}"
                )
                rep["planner_restarts"] = watch.restarts
                return rep
        rep = trace.report()
        rep["planner_restarts"] = watch.restarts
        return rep
    finally:
        sub.close()


def print_report(report: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(report))
    else:
        print(json.dumps(report, indent=2))
