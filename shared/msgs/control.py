"""Velocity command for the base."""

from __future__ import annotations

from shared.msgs.base import Message


class Twist(Message, frozen=True, tag="Twist/1"):
    linear_mps: float = 0.0
    angular_rps: float = 0.0
