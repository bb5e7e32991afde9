"""Tracked people and the elevator-car occupancy summary from people_tracker."""

from __future__ import annotations

from typing import ClassVar

import msgspec
import numpy as np

from shared.msgs.base import Message
from shared.msgs.rules import Problem, covariances, key_ids, where


def _track_covariances(m: PeopleTracks) -> Problem | None:
    why = covariances(4, *(np.asarray(t.covariance, float) for t in m.tracks))
    return ("tracks.covariance", why) if why else None


class Track(msgspec.Struct, frozen=True):
    """One tracked person in ``<floor>/map``: position [m], velocity [m/s], 4x4 covariance
    (x, y, vx, vy)."""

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

    RULES: ClassVar[tuple] = (*key_ids("elevator_id", optional=True),)


class PeopleTracks(Message, frozen=True, tag="PeopleTracks/1"):
    floor_id: str = ""
    tracks: list[Track] = []
    car: CarOccupancy | None = None

    RULES: ClassVar[tuple] = (
        _track_covariances,
        where(
            "car.people_in_car", "must be >= 0", lambda m: m.car is None or m.car.people_in_car >= 0
        ),
        *key_ids("floor_id", optional=True),
    )
