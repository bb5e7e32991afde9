"""Localization, paths, goals and status of the navigation service."""

from __future__ import annotations

from typing import ClassVar, Literal

import msgspec
import numpy as np

from shared.msgs.base import Message, Pose2D
from shared.msgs.rules import array, at_least, cov_matrix, finite_array, key_ids, nonempty, within

NavMode = Literal["normal", "enter_elevator", "exit_elevator", "precise"]


class PoseEstimate(Message, frozen=True, tag="PoseEstimate/1"):
    """Robot pose in ``<floor>/map`` with a 3x3 covariance (x, y, yaw), row-major."""

    floor_id: str = ""
    pose: Pose2D = Pose2D()
    covariance: list[float] = msgspec.field(default_factory=lambda: [0.0] * 9)
    particles: int = 0
    converged: bool = False

    RULES: ClassVar[tuple] = (
        cov_matrix("covariance", 3),
        *key_ids("floor_id", optional=True),
        *at_least(0, "particles"),
    )


class Path(Message, frozen=True, tag="Path/1"):
    """A planned path: (N, 3) float64 poses [x, y, yaw] in ``<floor>/map``."""

    floor_id: str = ""
    goal_id: str = ""
    poses: np.ndarray = msgspec.field(default_factory=lambda: np.zeros((0, 3), np.float64))

    MAX_BYTES: ClassVar[int] = 8 << 20  # 300 000 poses: a 15 km path at 5 cm
    RULES: ClassVar[tuple] = (
        array("poses", 2, "f", lambda m: (None, 3)),
        finite_array("poses"),
        *key_ids("floor_id", optional=True),
    )


LEASE_EXPIRED = "goal lease expired"  # how a NavStatus reason starts when nav dropped a lapsed goal


class NavGoal(Message, frozen=True, tag="NavGoal/1"):
    """A navigation goal on one floor. ``cancel=True`` cancels goal ``goal_id`` (or any active)."""

    goal_id: str = ""
    floor_id: str = ""
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    tolerance_m: float = 0.2
    yaw_tolerance_rad: float = 0.3
    mode: NavMode = "normal"
    elevator_id: str = ""
    cancel: bool = False
    lease_s: float = (
        0.0  # > 0: nav stops the goal when no TaskStatus names it for this long (0: no lease)
    )

    RULES: ClassVar[tuple] = (
        *nonempty("goal_id", unless=lambda m: m.cancel),
        *key_ids("floor_id", optional=True),
        *nonempty("floor_id", unless=lambda m: m.cancel),
        *key_ids("elevator_id", optional=True),
    )


class NavGoalReply(Message, frozen=True, tag="NavGoalReply/1"):
    goal_id: str = ""
    accepted: bool = False
    reason: str = ""


class NavStatus(Message, frozen=True, tag="NavStatus/1"):
    """State of the current goal: idle, waiting (no map yet), active, succeeded, failed,
    canceled."""

    goal_id: str = ""
    state: Literal["idle", "waiting", "active", "succeeded", "failed", "canceled"] = "idle"
    reason: str = ""
    progress: float = 0.0  # 0..1 of the path length
    distance_remaining_m: float = 0.0
    recovery: str = ""

    RULES: ClassVar[tuple] = (*within(0.0, 1.0, "progress"), *at_least(0.0, "distance_remaining_m"))
