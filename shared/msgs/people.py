"""Tracked people and the elevator-car occupancy summary from people_tracker."""

from __future__ import annotations

import msgspec

from shared.msgs.base import Message


class Track(msgspec.Struct, frozen=True):
    """One tracked person in ``<floor>/map``: position [m], velocity [m/s], 4x4 covariance (x, y, vx, vy)."""

    id: int = 0
    x: float = 0.0
    y: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    covariance: list[float] = msgspec.field(default_factory=lambda: [0.0] * 16)
    confidence: float = 0.0
    sensors: list[str] = []  # "camera", "legs"


class CarOccupancy(msgspec.Struct, frozen=True):
    """What the robot sees in an open car: for the boarding decision."""

    elevator_id: str = ""
    people_in_car: int = 0
    free_area_m2: float = 0.0
    doorway_blocked: bool = False
    someone_exiting: bool = False
    observed: bool = False  # False when the car is not in view (fields are then meaningless)


class PeopleTracks(Message, frozen=True, tag="PeopleTracks/1"):
    floor_id: str = ""
    tracks: list[Track] = []
    car: CarOccupancy | None = None
