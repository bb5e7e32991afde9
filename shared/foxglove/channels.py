"""Topic and frame names of the Foxglove views, and the foxglove-sdk channels they are written to.

Every liftnav key keeps its own name as a ``json`` channel (``liftnav/r1/sensor/scan``). The
derived channels, in Foxglove's well-known schemas, start with ``/``:

| topic | schema | from |
|---|---|---|
| ``/tf`` | foxglove.FrameTransforms | odom, nav pose, scan and camera mounts |
| ``/maps/<floor>`` | foxglove.Grid | OccupancyGrid (and the building file's maps) |
| ``/<robot>/scan`` | foxglove.LaserScan | sensor/scan, in ``<robot>/laser`` |
| ``/<robot>/pose`` | foxglove.PoseInFrame | nav/pose |
| ``/<robot>/path`` | foxglove.PosesInFrame | nav/path |
| ``/<robot>/people`` | foxglove.SceneUpdate | people tracks with their ids |
| ``/<robot>/elevators`` | foxglove.SceneUpdate | cars; doors coloured by the monitor's state |
| ``/robots`` | foxglove.SceneUpdate | every robot's body and name |
| ``/sim/people`` | foxglove.SceneUpdate | the simulator's people (truth), faint |
| ``/<robot>/camera/image`` | foxglove.CompressedImage | sensor/rgbd |
| ``/<robot>/camera/calibration`` | foxglove.CameraCalibration | sensor/rgbd |
| ``/<robot>/camera/depth`` | foxglove.RawImage (16UC1, mm) | sensor/rgbd (export: ``--depth``) |
| ``/<robot>/log`` | foxglove.Log | mission transitions, errors, help requests, nav failures |

Frames: each floor's map is ``<floor>/map`` (as in the message headers); under it, per robot,
``<robot>/odom`` -> ``<robot>/base_link`` -> ``<robot>/laser`` and ``<robot>/camera`` ->
``<robot>/camera_optical``. Each floor is its own tree (the maps are separate SLAM frames); the
robot's odom hangs under the floor it is localised on, and moves to the next floor's tree when nav
switches floors. A client publishing on ``/<robot>/goal`` sends a mission goal (``liftnav view``).
"""

from __future__ import annotations

from typing import Any

TF = "/tf"
ROBOTS = "/robots"
SIM_PEOPLE = "/sim/people"


def floor_frame(floor: str) -> str:
    return f"{floor}/map"


def floor_of_frame(frame: str) -> str:
    """'3/map' -> '3'; '' for any other frame."""
    floor, sep, rest = frame.rpartition("/")
    return floor if sep and rest == "map" and floor else ""


def robot_frame(robot: str, part: str) -> str:
    """``r1/odom``, ``r1/base_link``, ``r1/laser``, ``r1/camera``, ``r1/camera_optical``."""
    return f"{robot}/{part}"


def map_topic(floor: str) -> str:
    return f"/maps/{floor}"


def robot_topic(robot: str, what: str) -> str:
    """``/r1/scan``, ``/r1/pose``, ``/r1/path``, ``/r1/people``, ``/r1/elevators``, ``/r1/log``,
    ``/r1/camera/image``, ``/r1/camera/calibration``, ``/r1/camera/depth``, ``/r1/goal``."""
    return f"/{robot}/{what}"


class Channels:
    """The channels of one foxglove-sdk context, made on first use: typed channels for the
    well-known schemas, one ``json`` channel per liftnav key."""

    def __init__(self, context: Any) -> None:
        import foxglove
        import foxglove.channels

        self._fg = foxglove
        self._typed_cls = foxglove.channels
        self.context = context
        self._typed: dict[str, Any] = {}
        self._json: dict[tuple[str, str], Any] = {}
        self.counts: dict[str, int] = {}

    def typed(self, topic: str, schema: str) -> Any:
        """The channel of ``topic`` for the well-known schema ``schema`` ("LaserScan")."""
        ch = self._typed.get(topic)
        if ch is None:
            cls = getattr(self._typed_cls, f"{schema}Channel")
            ch = self._typed[topic] = cls(topic, context=self.context)
        return ch

    def wanted(self, topic: str, schema: str) -> bool:
        """Whether a sink listens to ``topic`` (so the message is worth building)."""
        return self.typed(topic, schema).has_sinks()

    def log(self, topic: str, msg: Any, log_time_ns: int) -> None:
        self.typed(topic, type(msg).__name__).log(msg, log_time=log_time_ns)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def json_channel(self, key: str, tag: str) -> Any:
        ch = self._json.get((key, tag))
        if ch is None:
            import json

            from shared.codec import TYPES_BY_NAME
            from shared.foxglove.jsonmirror import json_schema, schema_name

            typ = TYPES_BY_NAME[tag.split("/")[0]]
            topic = key if not any(k == key for k, _ in self._json) else f"{key}:{tag}"
            schema = self._fg.Schema(
                name=schema_name(typ),
                encoding="jsonschema",
                data=json.dumps(json_schema(typ)).encode(),
            )
            ch = self._json[(key, tag)] = self._fg.Channel(
                topic,
                schema=schema,
                message_encoding="json",
                context=self.context,
                metadata={"liftnav.type": tag},
            )
        return ch

    def wanted_json(self, key: str, tag: str) -> bool:
        return self.json_channel(key, tag).has_sinks()

    def log_json(self, key: str, tag: str, payload: bytes, log_time_ns: int) -> None:
        self.json_channel(key, tag).log(payload, log_time=log_time_ns)
        self.counts[key] = self.counts.get(key, 0) + 1
