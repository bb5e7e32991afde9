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

    RULES: ClassVar[tuple] = (
        *within(0.0, 1.0, "gamma"),
        *key_ids("elevator_id", "floor_id", optional=True),
    )


class HallLantern(Message, frozen=True, tag="HallLantern/1"):
    """The direction the hall lantern above a car's door shows, read from the camera: where the
    car goes next (a car stopped on its way down shows "down"); "none" when no arrow is lit,
    "unknown" when the lantern is not in view."""

    elevator_id: str = ""
    floor_id: str = ""
    direction: Literal["up", "down", "none", "unknown"] = "unknown"
    confidence: float = 0.0  # [0, 1]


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

    RULES: ClassVar[tuple] = (
        *within(0.0, 1.0, "confidence"),
        *key_ids("floor_id", "elevator_id", optional=True),
    )


ClaimStage = Literal["approaching", "waiting", "boarding", "riding", "exiting"]


class ElevatorClaim(Message, frozen=True, tag="ElevatorClaim/1"):
    """A robot claims (or releases) a car for a ride, so a fleet does not crowd one car: a lease
    renewed while the robot needs the car, dead at ``expires_ns`` (task_planner
    core_arbitration)."""

    elevator_id: str = ""
    claimant: str = ""
    from_floor: str = ""
    to_floor: str = ""
    action: Literal["claim", "release"] = "claim"
    expires_ns: int = 0
    stage: ClaimStage = "waiting"  # where the claimant is in its ride
    since_ns: int = 0  # when it began waiting for this car: the queue order (fairness)
    footprints: int = 1  # room it takes in the car, in robot footprints

    RULES: ClassVar[tuple] = (
        *key_ids("elevator_id", "claimant"),
        *key_ids("from_floor", "to_floor", optional=True),
    )


class ElevatorCall(Message, frozen=True, tag="ElevatorCall/1"):
    """A hall or car call (direct lift API, off by default; also what the sim logs)."""

    elevator_id: str = ""
    floor_id: str = ""
    kind: Literal["hall_up", "hall_down", "car"] = "car"
    source: str = ""

    RULES: ClassVar[tuple] = (*key_ids("elevator_id", "floor_id"),)
