"""Simulation clock and ground truth (hw_bridge sim only)."""

from __future__ import annotations

from typing import ClassVar

import msgspec

from shared.msgs.base import Message, Pose2D
from shared.msgs.rules import at_least, key_ids, within


class Clock(Message, frozen=True, tag="Clock/1"):
    """Simulation (or replay) time: ``header.stamp_ns`` is the current time."""

    real_time_factor: float = 1.0

    RULES: ClassVar[tuple] = (*at_least(0.0, "real_time_factor"),)


class Collision(msgspec.Struct, frozen=True):
    stamp_ns: int = 0
    floor_id: str = ""
    x: float = 0.0
    y: float = 0.0
    what: str = ""  # wall, door, car_wall, person:<id>


class RobotTruth(Message, frozen=True, tag="RobotTruth/1"):
    floor_id: str = ""  # "" while inside a moving car
    pose: Pose2D = Pose2D()  # in the floor's own map frame (the car's floor frame while riding)
    linear_mps: float = 0.0
    angular_rps: float = 0.0
    in_elevator: str = ""
    collisions: list[Collision] = []
    collision_count: int = 0


class PersonTruth(msgspec.Struct, frozen=True):
    id: int = 0
    floor_id: str = ""
    x: float = 0.0
    y: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    in_elevator: str = ""


class PeopleTruth(Message, frozen=True, tag="PeopleTruth/1"):
    people: list[PersonTruth] = []


class ElevatorTruth(Message, frozen=True, tag="ElevatorTruth/1"):
    elevator_id: str = ""
    car_height_m: float = 0.0
    floor_id: str = ""  # nearest floor
    moving: bool = False
    direction: int = 0  # -1, 0, +1
    door_opening: float = 0.0  # 0 closed .. 1 open
    pending_calls: list[str] = []
    passengers: list[int] = []
    nudging: bool = False  # the door closes slowly with the buzzer on (held open too long)
    door_held_s: float = 0.0  # how long the door has been away from closed at this stop
    lantern: int = 0  # the hall lantern at lantern_floor_id: +1 up, -1 down, 0 unlit
    lantern_floor_id: str = ""  # the floor whose lantern is lit ("" when none is)

    RULES: ClassVar[tuple] = (
        *key_ids("elevator_id"),
        *key_ids("floor_id", optional=True),
        *within(0.0, 1.0, "door_opening"),
    )


class DevicePlug(Message, frozen=True, tag="DevicePlug/1"):
    """Unplug or plug back an emulated device of the simulated robot (``liftnav sim unplug``)."""

    device: str = ""  # lidar, camera, barometer, base
    plugged: bool = False
