"""Task planner goals, status, and help requests to nearby people."""

from __future__ import annotations

from typing import ClassVar, Literal

from shared.msgs.base import Message, Pose2D
from shared.msgs.rules import at_least, key_ids


class TaskGoal(Message, frozen=True, tag="TaskGoal/1"):
    """Go to a named location or a pose on a floor."""

    goal_id: str = ""
    floor_id: str = ""
    location: str = ""
    pose: Pose2D | None = None


class TaskGoalReply(Message, frozen=True, tag="TaskGoalReply/1"):
    goal_id: str = ""
    accepted: bool = False
    reason: str = ""


class TaskCancel(Message, frozen=True, tag="TaskCancel/1"):
    goal_id: str = ""  # empty: the active goal


class TaskStatus(Message, frozen=True, tag="TaskStatus/1"):
    goal_id: str = ""
    state_path: list[str] = []  # e.g. ["ride", "wait_target_floor"]
    phase: str = "idle"  # idle, go_to_elevator, wait_car, enter, ride, go_to_destination, done
    elapsed_s: float = 0.0
    last_error: str = ""
    outcome: Literal["running", "succeeded", "failed", "canceled", "idle"] = "idle"
    floor_id: str = ""
    elevator_id: str = ""
    recalls: int = 0
    rides: int = 0
    nav_goal_id: str = ""  # the nav goal the planner has out: renews its lease in nav

    RULES: ClassVar[tuple] = (
        *at_least(0, "recalls", "rides"),
        *key_ids("floor_id", "elevator_id", optional=True),
    )


class HelpRequest(Message, frozen=True, tag="HelpRequest/1"):
    """Ask a person nearby to press a button: ``call`` a car at ``floor_id``, or ``press``
    ``target_floor`` inside."""

    request_id: str = ""
    elevator_id: str = ""
    floor_id: str = ""
    action: Literal["call", "press"] = "call"
    direction: Literal["up", "down", ""] = ""
    target_floor: str = ""
    text: str = ""

    RULES: ClassVar[tuple] = (
        *key_ids("elevator_id", "floor_id"),
        *key_ids("target_floor", optional=True),
    )
