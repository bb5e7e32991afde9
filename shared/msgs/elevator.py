"""Elevator state as the monitor sees it, and fleet arbitration of cars."""

from __future__ import annotations

from typing import ClassVar, Literal

from shared.msgs.base import Message
from shared.msgs.rules import key_ids, within

DoorLabel = Literal["open", "closed", "unknown"]


class DoorState(Message, frozen=True, tag="DoorState/1"):
    """Door state of one elevator from the lidar (paper eq. 1-5): gamma vs sigma."""

    elevator_id: str = ""
    floor_id: str = ""
    state: DoorLabel = "unknown"
    gamma: float = 0.0  # share of door rays passing beyond the door line, [0, 1]
    sigma: float = 0.0  # threshold 1.2 * w_robot / w_door
    reason: str = ""  # why "unknown" (not in view, occluded, no pose)

    RULES: ClassVar[tuple] = (*within(0.0, 1.0, "gamma"), *key_ids("elevator_id", "floor_id", optional=True))


class FloorState(Message, frozen=True, tag="FloorState/1"):
    """Barometric floor estimate. ``floor_id`` is empty while unknown."""

    floor_id: str = ""
    level: int | None = None
    moving: bool = False
    confirmed: bool = False
    confidence: float = 0.0
    reference_pa: float | None = None
    delta_pa: float = 0.0
    elevator_id: str = ""

    RULES: ClassVar[tuple] = (*within(0.0, 1.0, "confidence"), *key_ids("floor_id", "elevator_id", optional=True))


class ElevatorClaim(Message, frozen=True, tag="ElevatorClaim/1"):
    """A robot claims (or releases) a car for a ride, so a fleet does not crowd one car."""

    elevator_id: str = ""
    claimant: str = ""
    from_floor: str = ""
    to_floor: str = ""
    action: Literal["claim", "release"] = "claim"
    expires_ns: int = 0

    RULES: ClassVar[tuple] = (*key_ids("elevator_id", "claimant"), *key_ids("from_floor", "to_floor", optional=True))


class ElevatorCall(Message, frozen=True, tag="ElevatorCall/1"):
    """A hall or car call (direct lift API, off by default; also what the sim logs)."""

    elevator_id: str = ""
    floor_id: str = ""
    kind: Literal["hall_up", "hall_down", "car"] = "car"
    source: str = ""

    RULES: ClassVar[tuple] = (*key_ids("elevator_id", "floor_id"),)
