"""Scene entities and log lines for Foxglove: people, elevator cars and doors, robots, the mission.

Every SceneUpdate starts by deleting what its topic showed before (a deletion of type ALL at the
update's own time deletes only older entities), then adds the entities of now, each with a
lifetime, so a track that ends or a robot that stops publishing disappears by itself too. Pure
functions: decoded liftnav messages in, ``foxglove.messages`` out.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import foxglove.messages as fm
import numpy as np

from shared.building import Building
from shared.foxglove.channels import floor_frame
from shared.foxglove.derive import pose, timestamp
from shared.msgs import (
    DoorState,
    ElevatorTruth,
    HelpRequest,
    NavStatus,
    PeopleTracks,
    PeopleTruth,
    PoseEstimate,
    TaskStatus,
)

PERSON_RADIUS_M = 0.25
PERSON_HEIGHT_M = 1.7
ROBOT_RADIUS_M = 0.35
ROBOT_HEIGHT_M = 0.5

DOOR_RGBA = {
    "open": (0.1, 0.75, 0.2, 1.0),
    "closed": (0.85, 0.1, 0.1, 1.0),
    "unknown": (0.55, 0.55, 0.55, 1.0),
}
_TRACK_RGB = (
    (0.9, 0.47, 0.0),
    (0.0, 0.59, 0.24),
    (0.63, 0.0, 0.78),
    (0.0, 0.47, 0.86),
    (0.78, 0.0, 0.35),
    (0.47, 0.35, 0.0),
)


def colour(r: float, g: float, b: float, a: float = 1.0) -> fm.Color:
    return fm.Color(r=r, g=g, b=b, a=a)


def _duration(s: float) -> fm.Duration:
    return fm.Duration(int(s), int((s - int(s)) * 1e9))


def _text(
    x: float, y: float, z: float, text: str, rgba=(0.0, 0.0, 0.0, 1.0), size: float = 14.0
) -> fm.TextPrimitive:
    return fm.TextPrimitive(
        pose=pose(x, y, 0.0, z),
        billboard=True,
        font_size=size,
        scale_invariant=True,
        color=colour(*rgba),
        text=text,
    )


def update(stamp_ns: int, entities: list[fm.SceneEntity]) -> fm.SceneUpdate:
    """Replace everything the topic showed with ``entities``."""
    return fm.SceneUpdate(
        deletions=[
            fm.SceneEntityDeletion(
                timestamp=timestamp(stamp_ns), type=fm.SceneEntityDeletionType.All
            )
        ],
        entities=entities,
    )


def _entity(stamp_ns: int, frame: str, eid: str, lifetime_s: float, **prims) -> fm.SceneEntity:
    return fm.SceneEntity(
        timestamp=timestamp(stamp_ns),
        frame_id=frame,
        id=eid,
        lifetime=_duration(lifetime_s),
        frame_locked=False,
        **prims,
    )


# -- people -------------------------------------------------------------------------------------
def people_scene(msg: PeopleTracks, lifetime_s: float = 1.0) -> fm.SceneUpdate:
    """Each track a cylinder coloured by its id, with its id above and its velocity as an arrow."""
    stamp, frame = msg.header.stamp_ns, floor_frame(msg.floor_id)
    ents = []
    for tr in msg.tracks:
        r, g, b = _TRACK_RGB[tr.id % len(_TRACK_RGB)]
        body = fm.CylinderPrimitive(
            pose=pose(tr.x, tr.y, 0.0, PERSON_HEIGHT_M / 2),
            size=fm.Vector3(x=2 * PERSON_RADIUS_M, y=2 * PERSON_RADIUS_M, z=PERSON_HEIGHT_M),
            bottom_scale=1.0,
            top_scale=1.0,
            color=colour(r, g, b, 0.6),
        )
        arrows = []
        speed = math.hypot(tr.vx, tr.vy)
        if speed > 0.05:
            arrows.append(
                fm.ArrowPrimitive(
                    pose=pose(tr.x, tr.y, math.atan2(tr.vy, tr.vx), 0.05),
                    shaft_length=speed,
                    shaft_diameter=0.05,
                    head_length=0.15,
                    head_diameter=0.15,
                    color=colour(r, g, b),
                )
            )
        label = _text(tr.x, tr.y, PERSON_HEIGHT_M + 0.3, f"{tr.id}", (r, g, b, 1.0))
        ents.append(
            _entity(
                stamp,
                frame,
                f"track/{tr.id}",
                lifetime_s,
                cylinders=[body],
                arrows=arrows,
                texts=[label],
            )
        )
    return update(stamp, ents)


def truth_people_scene(msg: PeopleTruth, lifetime_s: float = 1.0) -> fm.SceneUpdate:
    """The simulator's people as faint grey discs on their floors (truth, to judge the tracker)."""
    stamp = msg.header.stamp_ns
    ents = []
    for p in msg.people:
        if not p.floor_id:
            continue
        disc = fm.CylinderPrimitive(
            pose=pose(p.x, p.y, 0.0, 0.01),
            size=fm.Vector3(x=0.45, y=0.45, z=0.02),
            bottom_scale=1.0,
            top_scale=1.0,
            color=colour(0.3, 0.3, 0.3, 0.35),
        )
        ents.append(
            _entity(stamp, floor_frame(p.floor_id), f"person/{p.id}", lifetime_s, cylinders=[disc])
        )
    return update(stamp, ents)


# -- robots -------------------------------------------------------------------------------------
def robots_scene(
    poses: Mapping[str, PoseEstimate], stamp_ns: int, lifetime_s: float = 2.0
) -> fm.SceneUpdate:
    """Every robot where nav puts it: a disc with a heading bar and its name."""
    ents = []
    for robot, est in sorted(poses.items()):
        if not est.floor_id:
            continue
        p = est.pose
        body = fm.CylinderPrimitive(
            pose=pose(p.x, p.y, p.yaw, ROBOT_HEIGHT_M / 2),
            size=fm.Vector3(x=2 * ROBOT_RADIUS_M, y=2 * ROBOT_RADIUS_M, z=ROBOT_HEIGHT_M),
            bottom_scale=1.0,
            top_scale=1.0,
            color=colour(0.0, 0.35, 1.0, 0.5),
        )
        nose = fm.ArrowPrimitive(
            pose=pose(p.x, p.y, p.yaw, ROBOT_HEIGHT_M + 0.02),
            shaft_length=ROBOT_RADIUS_M,
            shaft_diameter=0.06,
            head_length=0.15,
            head_diameter=0.15,
            color=colour(0.0, 0.1, 0.5),
        )
        label = _text(p.x, p.y, ROBOT_HEIGHT_M + 0.4, robot, (0.0, 0.1, 0.5, 1.0))
        ents.append(
            _entity(
                stamp_ns,
                floor_frame(est.floor_id),
                f"robot/{robot}",
                lifetime_s,
                cylinders=[body],
                arrows=[nose],
                texts=[label],
            )
        )
    return update(stamp_ns, ents)


# -- elevators ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class ElevatorView:
    """What the scene knows of one elevator: the monitor's door states per floor and the truth."""

    doors: Mapping[str, DoorState]  # floor id -> the robot's latest DoorState there
    truth: ElevatorTruth | None = None


def elevator_scene(
    building: Building, views: Mapping[str, ElevatorView], stamp_ns: int, lifetime_s: float = 5.0
) -> fm.SceneUpdate:
    """Every car at every stop: the car floor (solid where the car stands, faint elsewhere), the
    door line coloured by the monitor's state (green open, red closed, grey unknown), the door
    leaves as far open as the simulator says, and a label."""
    ents = []
    for e in building.elevators.values():
        view = views.get(e.id, ElevatorView({}))
        for floor_id, door in e.stops.items():
            ents.append(
                _stop_entity(
                    e.id, floor_id, door, e.car_width_m, e.car_depth_m, view, stamp_ns, lifetime_s
                )
            )
    return update(stamp_ns, ents)


def _stop_entity(
    eid: str,
    floor_id: str,
    door,
    width_m: float,
    depth_m: float,
    view: ElevatorView,
    stamp_ns: int,
    lifetime_s: float,
) -> fm.SceneEntity:
    t = view.truth
    here = t is not None and t.floor_id == floor_id and not t.moving
    poly = np.asarray(door.car_polygon(width_m, depth_m), float)
    cx, cy = poly.mean(axis=0)
    ax, ay = door.along
    yaw = math.atan2(ay, ax)
    car = fm.CubePrimitive(
        pose=pose(float(cx), float(cy), yaw, 0.01),
        size=fm.Vector3(x=width_m, y=depth_m, z=0.02),
        color=colour(0.24, 0.47, 0.9, 0.45 if here else 0.12),
    )
    outline = fm.LinePrimitive(
        type=fm.LinePrimitiveLineType.LineLoop,
        pose=pose(0, 0, 0),
        thickness=0.03,
        scale_invariant=False,
        points=[fm.Point3(x=float(x), y=float(y), z=0.03) for x, y in poly],
        color=colour(0.12, 0.27, 0.7, 0.9),
    )
    ds = view.doors.get(floor_id)
    state = ds.state if ds is not None else "unknown"
    line = fm.LinePrimitive(
        type=fm.LinePrimitiveLineType.LineStrip,
        pose=pose(0, 0, 0),
        thickness=0.12,
        scale_invariant=False,
        points=[
            fm.Point3(x=door.left[0], y=door.left[1], z=0.06),
            fm.Point3(x=door.right[0], y=door.right[1], z=0.06),
        ],
        color=colour(*DOOR_RGBA.get(state, DOOR_RGBA["unknown"])),
    )
    lines = [outline, line] + _door_leaves(door, t.door_opening if (here and t) else 0.0)
    label = f"{eid}: {state}"
    if ds is not None and ds.state != "unknown":
        label += f" (gamma {ds.gamma:.2f})"
    if t is not None:
        motion = {1: "up", -1: "down"}.get(t.direction, "") if t.moving else "stopped"
        label += f" | car f{t.floor_id} {motion} door {100 * t.door_opening:.0f}%"
    text = _text(float(cx), float(cy), 2.3, label, (0.0, 0.0, 0.4, 1.0), 12.0)
    return _entity(
        stamp_ns,
        floor_frame(floor_id),
        f"elevator/{eid}/{floor_id}",
        lifetime_s,
        cubes=[car],
        lines=lines,
        texts=[text],
    )


def _door_leaves(door, opening: float) -> list[fm.LinePrimitive]:
    """The two door leaves, each covering (1 - opening) / 2 of the door from its corner."""
    half = 0.5 * (1.0 - min(1.0, max(0.0, opening)))
    if half < 0.01:
        return []
    left, right = np.asarray(door.left, float), np.asarray(door.right, float)
    mid = (left + right) / 2
    out = []
    for a in (left, right):
        b = a + (mid - a) * 2 * half
        out.append(
            fm.LinePrimitive(
                type=fm.LinePrimitiveLineType.LineStrip,
                pose=pose(0, 0, 0),
                thickness=0.05,
                scale_invariant=False,
                points=[
                    fm.Point3(x=float(a[0]), y=float(a[1]), z=0.15),
                    fm.Point3(x=float(b[0]), y=float(b[1]), z=0.15),
                ],
                color=colour(0.9, 0.59, 0.0, 1.0),
            )
        )
    return out


# -- the mission's log --------------------------------------------------------------------------
@dataclass
class MissionLog:
    """Task statuses, help requests and nav statuses as Foxglove log lines, one per change."""

    _path: str = ""
    _outcome: str = ""
    _error: str = ""
    _nav: str = ""

    def task(self, st: TaskStatus) -> list[fm.Log]:
        out = []
        path = "/".join(st.state_path) or st.phase
        if path != self._path:
            where = f"floor {st.floor_id or '?'}" + (
                f", elevator {st.elevator_id}" if st.elevator_id else ""
            )
            out.append(
                self._line(
                    st.header.stamp_ns,
                    fm.LogLevel.Info,
                    "task_planner",
                    f"{st.goal_id or 'no goal'}: {path} ({where}, {st.elapsed_s:.1f} s)",
                )
            )
            self._path = path
        if st.outcome != self._outcome:
            if st.outcome in ("succeeded", "failed", "canceled"):
                level = {"succeeded": fm.LogLevel.Info, "failed": fm.LogLevel.Error}.get(
                    st.outcome, fm.LogLevel.Warning
                )
                extra = f": {st.last_error}" if st.last_error else ""
                out.append(
                    self._line(
                        st.header.stamp_ns,
                        level,
                        "task_planner",
                        f"mission {st.goal_id} {st.outcome} after {st.elapsed_s:.1f} s, "
                        f"{st.rides} ride(s){extra}",
                    )
                )
            self._outcome = st.outcome
        if st.last_error and st.last_error != self._error:
            out.append(
                self._line(st.header.stamp_ns, fm.LogLevel.Warning, "task_planner", st.last_error)
            )
        self._error = st.last_error
        return out

    def help_request(self, req: HelpRequest) -> list[fm.Log]:
        what = req.text or (
            f"please call the {req.elevator_id} car ({req.direction})"
            if req.action == "call"
            else f"please press {req.target_floor}"
        )
        return [
            self._line(
                req.header.stamp_ns,
                fm.LogLevel.Warning,
                "hri",
                f"help request {req.request_id} at floor {req.floor_id}: {what}",
            )
        ]

    def nav(self, st: NavStatus) -> list[fm.Log]:
        if st.state == self._nav:
            return []
        self._nav = st.state
        level = fm.LogLevel.Warning if st.state in ("failed", "canceled") else fm.LogLevel.Debug
        reason = f": {st.reason}" if st.reason else ""
        return [
            self._line(
                st.header.stamp_ns, level, "nav", f"goal {st.goal_id or '-'} {st.state}{reason}"
            )
        ]

    @staticmethod
    def _line(stamp_ns: int, level, name: str, text: str) -> fm.Log:
        return fm.Log(timestamp=timestamp(stamp_ns), level=level, message=text, name=name)


def door_views(
    doors: Mapping[tuple[str, str], DoorState], truths: Mapping[str, ElevatorTruth]
) -> dict[str, ElevatorView]:
    """Group (elevator, floor) -> DoorState and the truths into ElevatorViews by elevator."""
    by: dict[str, dict[str, DoorState]] = {}
    for (eid, fid), ds in doors.items():
        by.setdefault(eid, {})[fid] = ds
    return {eid: ElevatorView(by.get(eid, {}), truths.get(eid)) for eid in set(by) | set(truths)}
