"""One conversion for both Foxglove views: liftnav bus samples in, Foxglove channels out.

``Pipeline.feed(key, tag, payload, t_ns)`` takes one sample (as recorded, or as received live)
with its time on the deployment's clock, writes its JSON mirror and hands the decoded message to
``Converter``, which keeps the little state the derived channels need (the odometry between two
nav poses, the floor each robot is on, door states, what was last drawn) and writes the derived
messages. Output goes to a ``Sink``: ``wanted(topic, schema)`` says whether anyone listens (so a
live view builds nothing nobody watches) and ``log(topic, msg, t_ns)`` writes.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import foxglove.messages as fm

from shared import keys
from shared.building import Building
from shared.codec import TYPES_BY_NAME, DecodeError, decode
from shared.foxglove import derive, scene
from shared.foxglove.channels import (
    ROBOTS,
    SIM_PEOPLE,
    TF,
    floor_frame,
    map_topic,
    robot_frame,
    robot_topic,
)
from shared.foxglove.jsonmirror import to_json
from shared.geometry import SE2
from shared.msgs import (
    DoorState,
    ElevatorTruth,
    HelpRequest,
    LaserScan,
    Message,
    NavStatus,
    OccupancyGrid,
    Odometry,
    Path,
    PeopleTracks,
    PeopleTruth,
    PoseEstimate,
    RGBDFrame,
    TaskStatus,
)

SCENE_PERIOD_NS = 200_000_000  # robots, sim people: at most 5 updates a second
ELEVATOR_REFRESH_NS = 2_000_000_000  # the elevator scene is redrawn at least this often
MOUNT_PERIOD_NS = 1_000_000_000  # sensor mounts are re-sent this often (late joiners, seeks)
ODOM_TF_PERIOD_NS = (
    40_000_000  # odom -> base_link at most 25 times a second (Foxglove interpolates)
)
ODOM_BUFFER = 256  # odometry poses kept (at least) to match nav's pose stamps: 5 s at 50 Hz


class Sink(Protocol):
    def wanted(self, topic: str, schema: str) -> bool: ...

    def log(self, topic: str, msg: Any, log_time_ns: int) -> None: ...

    def wanted_json(self, key: str, tag: str) -> bool: ...

    def log_json(self, key: str, tag: str, payload: bytes, log_time_ns: int) -> None: ...


@dataclass
class _Robot:
    odom_ns: list[int] = field(default_factory=list)  # stamps of ``odom``, ascending
    odom: list[SE2] = field(default_factory=list)
    floor: str = ""
    mount_ns: dict[str, int] = field(default_factory=dict)
    mission: scene.MissionLog = field(default_factory=scene.MissionLog)
    doors: dict[tuple[str, str], DoorState] = field(default_factory=dict)
    elev_ns: int = -ELEVATOR_REFRESH_NS
    elev_dirty: bool = True
    odom_tf_ns: int = -(1 << 62)


class Converter:
    """Derived Foxglove messages from decoded liftnav messages (see ``channels`` for the topics)."""

    def __init__(self, sink: Sink, building: Building | None = None, depth: bool = True) -> None:
        self.sink = sink
        self.building = building
        self.depth = depth  # build /<robot>/camera/depth (an export leaves it out unless asked)
        self.robots: dict[str, _Robot] = {}
        self.poses: dict[str, PoseEstimate] = {}
        self.truths: dict[str, ElevatorTruth] = {}
        self.latched: dict[str, Any] = {}  # topic -> last map, re-sent to late subscribers
        self._maps: set[tuple[str, int]] = set()
        self._scene_ns: dict[str, int] = {}
        self._handlers: dict[type, Callable[[str, Any, int], None]] = {
            LaserScan: self._scan,
            Odometry: self._odom,
            PoseEstimate: self._pose,
            Path: self._path,
            PeopleTracks: self._people,
            OccupancyGrid: self._grid,
            DoorState: self._door,
            ElevatorTruth: self._elevator_truth,
            PeopleTruth: self._truth_people,
            RGBDFrame: self._rgbd,
            TaskStatus: self._task,
            HelpRequest: self._help,
            NavStatus: self._nav,
        }

    def robot(self, name: str) -> _Robot:
        r = self.robots.get(name)
        if r is None:
            r = self.robots[name] = _Robot()
        return r

    def building_maps(self, t_ns: int) -> None:
        """Every floor's map from the building file, so floors the log never shows still draw."""
        if self.building is None:
            return
        for fid in self.building.floor_ids_by_level():
            m = self.building.load_map(fid)
            self._emit_map(
                fid,
                -1,
                lambda m=m, fid=fid: derive.grid(fid, m.grid, m.resolution_m, m.origin, t_ns),
                t_ns,
            )

    def uses(self, typ: type) -> bool:
        """Whether messages of ``typ`` feed a derived channel or the converter's state."""
        return typ in self._handlers

    def feed(self, key: str, msg: Message, t_ns: int) -> None:
        h = self._handlers.get(type(msg))
        if h is not None:
            h(msg.header.robot or keys.robot_from_key(key), msg, t_ns)

    def _out(self, topic: str, schema: str, build: Callable[[], Any], t_ns: int) -> None:
        if self.sink.wanted(topic, schema):
            self.sink.log(topic, build(), t_ns)

    def _tf(self, build: Callable[[], list[fm.FrameTransform]], t_ns: int) -> None:
        if self.sink.wanted(TF, "FrameTransforms"):
            transforms = build()
            if transforms:
                self.sink.log(TF, fm.FrameTransforms(transforms=transforms), t_ns)

    # -- sensors and localisation ---------------------------------------------------------------
    def _scan(self, robot: str, msg: LaserScan, t_ns: int) -> None:
        self._out(
            robot_topic(robot, "scan"), "LaserScan", lambda: derive.laser_scan(msg, robot), t_ns
        )
        if self._due(robot, "laser", msg.header.stamp_ns):
            self._tf(lambda: derive.mount_transforms(robot, msg.header.stamp_ns, scan=msg), t_ns)

    def _odom(self, robot: str, msg: Odometry, t_ns: int) -> None:
        r = self.robot(robot)
        p = SE2(msg.pose.x, msg.pose.y, msg.pose.yaw)
        stamp = msg.header.stamp_ns
        if r.odom_ns and stamp < r.odom_ns[-1]:
            r.odom_ns.clear()
            r.odom.clear()  # the clock went back (a replay restarted)
        r.odom_ns.append(stamp)
        r.odom.append(p)
        if len(r.odom_ns) > 2 * ODOM_BUFFER:
            del r.odom_ns[:ODOM_BUFFER], r.odom[:ODOM_BUFFER]
        if stamp - r.odom_tf_ns >= ODOM_TF_PERIOD_NS or stamp < r.odom_tf_ns:
            r.odom_tf_ns = stamp
            self._tf(
                lambda: [
                    derive.transform(
                        robot_frame(robot, "odom"), robot_frame(robot, "base_link"), p, stamp
                    )
                ],
                t_ns,
            )

    def _odom_at(self, r: _Robot, stamp_ns: int) -> SE2 | None:
        """The odometry pose at ``stamp_ns``: the latest not after it (else the first one)."""
        if not r.odom:
            return None
        i = bisect.bisect_right(r.odom_ns, stamp_ns)
        return r.odom[i - 1] if i > 0 else r.odom[0]

    def _pose(self, robot: str, msg: PoseEstimate, t_ns: int) -> None:
        if not msg.floor_id:
            return
        r = self.robot(robot)
        self.poses[robot] = msg
        odom = self._odom_at(r, msg.header.stamp_ns)
        if odom is not None:
            m = derive.map_to_odom(SE2(msg.pose.x, msg.pose.y, msg.pose.yaw), odom)
            self._tf(
                lambda: [
                    derive.transform(
                        floor_frame(msg.floor_id),
                        robot_frame(robot, "odom"),
                        m,
                        msg.header.stamp_ns,
                    )
                ],
                t_ns,
            )
        r.floor = msg.floor_id
        self._out(
            robot_topic(robot, "pose"), "PoseInFrame", lambda: derive.pose_in_frame(msg), t_ns
        )
        if self._scene_due(ROBOTS, t_ns):
            self._out(
                ROBOTS,
                "SceneUpdate",
                lambda: scene.robots_scene(self.poses, msg.header.stamp_ns),
                t_ns,
            )

    def _path(self, robot: str, msg: Path, t_ns: int) -> None:
        if msg.floor_id:
            self._out(
                robot_topic(robot, "path"), "PosesInFrame", lambda: derive.poses_in_frame(msg), t_ns
            )

    def _rgbd(self, robot: str, msg: RGBDFrame, t_ns: int) -> None:
        if msg.rgb_jpeg:
            self._out(
                robot_topic(robot, "camera/image"),
                "CompressedImage",
                lambda: derive.compressed_image(msg, robot),
                t_ns,
            )
        if self.depth and msg.depth_mm.size:
            self._out(
                robot_topic(robot, "camera/depth"),
                "RawImage",
                lambda: derive.depth_image(msg, robot),
                t_ns,
            )
        if self._due(robot, "camera", msg.header.stamp_ns):
            self._out(
                robot_topic(robot, "camera/calibration"),
                "CameraCalibration",
                lambda: derive.camera_calibration(msg, robot),
                t_ns,
            )
            self._tf(lambda: derive.mount_transforms(robot, msg.header.stamp_ns, frame=msg), t_ns)

    def _due(self, robot: str, what: str, stamp_ns: int) -> bool:
        r = self.robot(robot)
        last = r.mount_ns.get(what)
        if last is None or stamp_ns - last >= MOUNT_PERIOD_NS or stamp_ns < last:
            r.mount_ns[what] = stamp_ns
            return True
        return False

    def _scene_due(self, topic: str, t_ns: int) -> bool:
        last = self._scene_ns.get(topic)
        if last is None or t_ns - last >= SCENE_PERIOD_NS or t_ns < last:
            self._scene_ns[topic] = t_ns
            return True
        return False

    # -- maps, people, elevators ----------------------------------------------------------------
    def _grid(self, robot: str, msg: OccupancyGrid, t_ns: int) -> None:
        if msg.floor_id and msg.data.size:
            self._emit_map(msg.floor_id, msg.version, lambda: derive.grid_of(msg), t_ns)

    def _emit_map(self, floor: str, version: int, build: Callable[[], fm.Grid], t_ns: int) -> None:
        if (floor, version) in self._maps:
            return
        self._maps.add((floor, version))
        topic = map_topic(floor)
        g = self.latched[topic] = build()
        if self.sink.wanted(topic, "Grid"):
            self.sink.log(topic, g, t_ns)

    def resend_latched(self, topic: str, t_ns: int) -> None:
        """Send a map again (to a client that subscribed after it was sent)."""
        if topic in self.latched:
            self.sink.log(topic, self.latched[topic], t_ns)

    def _people(self, robot: str, msg: PeopleTracks, t_ns: int) -> None:
        if msg.floor_id:
            self._out(
                robot_topic(robot, "people"), "SceneUpdate", lambda: scene.people_scene(msg), t_ns
            )

    def _truth_people(self, robot: str, msg: PeopleTruth, t_ns: int) -> None:
        if self._scene_due(SIM_PEOPLE, t_ns):
            self._out(SIM_PEOPLE, "SceneUpdate", lambda: scene.truth_people_scene(msg), t_ns)

    def _door(self, robot: str, msg: DoorState, t_ns: int) -> None:
        if msg.elevator_id and msg.floor_id:
            r = self.robot(robot)
            prev = r.doors.get((msg.elevator_id, msg.floor_id))
            r.doors[(msg.elevator_id, msg.floor_id)] = msg
            r.elev_dirty |= prev is None or prev.state != msg.state
            self._elevators(robot, msg.header.stamp_ns, t_ns)

    def _elevator_truth(self, robot: str, msg: ElevatorTruth, t_ns: int) -> None:
        prev = self.truths.get(msg.elevator_id)
        self.truths[msg.elevator_id] = msg
        changed = prev is None or (prev.floor_id, prev.moving, round(prev.door_opening, 1)) != (
            msg.floor_id,
            msg.moving,
            round(msg.door_opening, 1),
        )
        for name in list(self.robots):
            self.robots[name].elev_dirty |= changed
            self._elevators(name, msg.header.stamp_ns, t_ns)

    def _elevators(self, robot: str, stamp_ns: int, t_ns: int) -> None:
        """Redraw a robot's elevator scene soon after a door state or a car changes (at most every
        ``SCENE_PERIOD_NS``), else every ``ELEVATOR_REFRESH_NS``."""
        topic = robot_topic(robot, "elevators")
        if self.building is None:
            return
        r = self.robot(robot)
        age = t_ns - r.elev_ns
        if 0 <= age < (SCENE_PERIOD_NS if r.elev_dirty else ELEVATOR_REFRESH_NS):
            return
        if not self.sink.wanted(topic, "SceneUpdate"):
            return
        r.elev_dirty, r.elev_ns = False, t_ns
        views = scene.door_views(r.doors, self.truths)
        self.sink.log(topic, scene.elevator_scene(self.building, views, stamp_ns), t_ns)

    # -- the mission ----------------------------------------------------------------------------
    def _lines(self, robot: str, lines: list[fm.Log], t_ns: int) -> None:
        for line in lines:
            self._out(robot_topic(robot, "log"), "Log", lambda line=line: line, t_ns)

    def _task(self, robot: str, msg: TaskStatus, t_ns: int) -> None:
        self._lines(robot, self.robot(robot).mission.task(msg), t_ns)

    def _help(self, robot: str, msg: HelpRequest, t_ns: int) -> None:
        self._lines(robot, self.robot(robot).mission.help_request(msg), t_ns)

    def _nav(self, robot: str, msg: NavStatus, t_ns: int) -> None:
        self._lines(robot, self.robot(robot).mission.nav(msg), t_ns)


@dataclass
class Pipeline:
    """JSON mirror + derived channels for one stream of samples."""

    sink: Sink
    converter: Converter
    mirror: bool = True
    undecodable: int = 0

    def feed(self, key: str, tag: str, payload: bytes, t_ns: int) -> Message | None:
        """A recorded sample: its type tag and payload bytes."""
        typ = TYPES_BY_NAME.get(tag.split("/")[0]) if tag else None
        if typ is None or typ.__struct_config__.tag != tag:
            self.undecodable += 1
            return None
        try:
            msg = decode(payload, typ, key)
        except DecodeError:
            self.undecodable += 1
            return None
        self.feed_msg(key, msg, t_ns)
        return msg

    def feed_msg(self, key: str, msg: Message, t_ns: int) -> None:
        """A decoded message."""
        tag = msg.__struct_config__.tag
        if self.mirror and self.sink.wanted_json(key, tag):
            self.sink.log_json(key, tag, to_json(msg), t_ns)
        self.converter.feed(key, msg, t_ns)
