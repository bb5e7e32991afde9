"""A mission goal sent from Foxglove (client publish on ``/<robot>/goal``), read into a task goal.

Accepted JSON messages, any schema name:

- ``{"target": "9:office_905"}`` or ``{"target": "3:1.5,2.0,0.0"}``: the ``liftnav mission --to``
  syntax, FLOOR:LOCATION or FLOOR:X,Y[,YAW];
- ``{"floor_id": "9", "location": "office_905"}`` or
  ``{"floor_id": "3", "x": 1.5, "y": 2.0, "yaw": 0.0}``;
- a pose in a floor's map frame, as Foxglove's 3D panel publishes a clicked pose:
  ``{"header": {"frame_id": "3/map"}, "pose": {"position": {...}, "orientation": {...}}}``
  (geometry_msgs/PoseStamped) or ``{"frame_id": "3/map", "pose": {...}}`` (foxglove.PoseInFrame).

``parse_goal`` returns (floor, location, pose) or raises GoalError with one line naming the field.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable

from shared.foxglove.channels import floor_of_frame
from shared.msgs import Pose2D


class GoalError(ValueError):
    """A goal message that cannot be a task goal."""


Target = tuple[str, str, Pose2D | None]


def parse_target(text: str) -> Target:
    """'9:office_905' -> ('9', 'office_905', None); '3:1.5,2.0' -> ('3', '', Pose2D(1.5, 2, 0))."""
    floor, sep, rest = text.partition(":")
    if not sep or not floor or not rest:
        raise GoalError(
            f"target {text!r}: write FLOOR:LOCATION or FLOOR:X,Y[,YAW], e.g. 9:office_905"
        )
    parts = rest.split(",")
    if len(parts) in (2, 3):
        try:
            v = [float(p) for p in parts]
        except ValueError:
            return floor, rest, None
        if not all(math.isfinite(x) for x in v):
            raise GoalError(f"target {text!r}: coordinates must be finite numbers")
        return floor, "", Pose2D(v[0], v[1], v[2] if len(v) == 3 else 0.0)
    return floor, rest, None


def _num(obj: dict, key: str, where: str, default: float | None = None) -> float:
    v = obj.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise GoalError(f"goal field {where}{key}: need a finite number, got {v!r}")
    return float(v)


def _yaw(q: object) -> float:
    if not isinstance(q, dict):
        return 0.0
    x, y, z, w = (_num(q, k, "pose.orientation.", 0.0 if k != "w" else 1.0) for k in "xyzw")
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _from_pose(frame: object, pose: object) -> Target:
    floor = floor_of_frame(frame) if isinstance(frame, str) else ""
    if not floor:
        raise GoalError(
            f"goal frame {frame!r}: publish the pose in a floor's map frame, e.g. '3/map'"
        )
    if not isinstance(pose, dict) or not isinstance(pose.get("position"), dict):
        raise GoalError("goal field pose.position: missing (need {x, y})")
    p = pose["position"]
    return (
        floor,
        "",
        Pose2D(
            _num(p, "x", "pose.position."),
            _num(p, "y", "pose.position."),
            _yaw(pose.get("orientation")),
        ),
    )


def parse_goal(data: bytes | str) -> Target:
    try:
        obj = json.loads(data)
    except (ValueError, UnicodeDecodeError) as exc:
        raise GoalError(f"goal message is not JSON ({exc})") from None
    if not isinstance(obj, dict):
        raise GoalError('goal message must be a JSON object, e.g. {"target": "9:office_905"}')
    if isinstance(obj.get("target"), str):
        return parse_target(obj["target"])
    if isinstance(obj.get("header"), dict) and "pose" in obj:
        return _from_pose(obj["header"].get("frame_id"), obj["pose"])
    if "frame_id" in obj and "pose" in obj:
        return _from_pose(obj["frame_id"], obj["pose"])
    floor = obj.get("floor_id")
    if isinstance(floor, str) and floor:
        if isinstance(obj.get("location"), str) and obj["location"]:
            return floor, obj["location"], None
        if "x" in obj or "y" in obj:
            return (
                floor,
                "",
                Pose2D(_num(obj, "x", ""), _num(obj, "y", ""), _num(obj, "yaw", "", 0.0)),
            )
        raise GoalError("goal: with floor_id, give location or x and y")
    raise GoalError(
        'goal: give target ("9:office_905"), floor_id with location or x/y,'
        " or a pose in '<floor>/map'"
    )


def check_floor(target: Target, floors: Iterable[str]) -> None:
    """Reject a floor the building does not have before asking the planner (as `liftnav demo`)."""
    known = list(floors)
    if known and target[0] not in known:
        raise GoalError(
            f"goal floor {target[0]!r} is not in the building; floors: {', '.join(known)}"
        )


# (robot, floor, location, pose) -> (accepted, reason): sends the task goal, returns the reply
GoalSender = Callable[[str, str, str, Pose2D | None], tuple[bool, str]]
