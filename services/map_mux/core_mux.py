"""The map multiplexer (paper section III.C, Fig. 2): every floor pre-loaded, one map per robot.

A standard map server holds one floor and must restart to change it; the multiplexer keeps
every floor's grid encoded once (the wire bytes, zlib-compressed by the codec) and, when a
robot's floor changes, hands back those bytes to publish: no reload, no re-encode, no gap.

``MapMux`` is pure state: ``on_floor(robot, floor_id, confirmed)`` returns the payload to publish
(or None when nothing changed), ``robot_payload(robot)`` answers a late nav's query, and
``problems()`` lists what is wrong (maps that failed to load, robots on unknown floors).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np

from shared.codec import encode
from shared.msgs import FloorTransform, Header, OccupancyGrid, Pose2D
from shared.rosmap import FloorMap


def map_version(floor_id: str, fm: FloorMap) -> int:
    """A stable 31-bit content version: the same map gets the same number across restarts."""
    h = zlib.crc32(np.ascontiguousarray(fm.grid).tobytes())
    h = zlib.crc32(f"{floor_id}|{fm.resolution_m}|{fm.origin}|{fm.grid.shape}".encode(), h)
    return h & 0x7FFFFFFF


def grid_message(building: str, floor_id: str, fm: FloorMap, stamp_ns: int) -> OccupancyGrid:
    return OccupancyGrid(
        header=Header(stamp_ns=stamp_ns, frame=f"{floor_id}/map", robot=""),
        building=building,
        floor_id=floor_id,
        resolution_m=fm.resolution_m,
        origin=Pose2D(*fm.origin),
        data=np.ascontiguousarray(fm.grid, dtype=np.int8),
        version=map_version(floor_id, fm),
    )


def transform_message(
    building: str,
    floor_id: str,
    to_floor: str,
    x: float,
    y: float,
    yaw: float,
    rms_m: float,
    method: str,
    stamp_ns: int,
) -> FloorTransform:
    return FloorTransform(
        header=Header(stamp_ns=stamp_ns, frame=f"{to_floor}/map", robot=""),
        building=building,
        floor_id=floor_id,
        to_floor=to_floor,
        x=x,
        y=y,
        yaw=yaw,
        rms_m=rms_m,
        method=method,
    )


@dataclass
class RobotFloor:
    floor_id: str = ""
    switches: int = 0


@dataclass
class MapMux:
    """Encoded floors and the floor each robot is on."""

    building: str
    maps: dict[str, bytes] = field(default_factory=dict)  # floor -> encoded OccupancyGrid
    transforms: dict[str, bytes] = field(default_factory=dict)  # floor -> encoded FloorTransform
    load_errors: dict[str, str] = field(default_factory=dict)  # floor -> why its map did not load
    transform_errors: dict[str, str] = field(default_factory=dict)
    require_confirmed: bool = False
    robots: dict[str, RobotFloor] = field(default_factory=dict)
    unknown_floor: dict[str, str] = field(
        default_factory=dict
    )  # robot -> floor it reports that we cannot serve

    def add_map(self, building: str, floor_id: str, fm: FloorMap, stamp_ns: int) -> None:
        self.maps[floor_id] = encode(grid_message(building, floor_id, fm, stamp_ns))

    def on_floor(self, robot: str, floor_id: str, confirmed: bool = True) -> bytes | None:
        """A FloorState arrived: the map bytes to publish if the robot's floor changed, else None.

        An empty ``floor_id`` (monitor unsure) never changes the floor. A floor with no map
        (unknown id, or its map failed to load) is remembered as a problem and nothing is sent;
        the robot keeps the map it has.
        """
        if not floor_id or (self.require_confirmed and not confirmed):
            return None
        rf = self.robots.setdefault(robot, RobotFloor())
        if floor_id == rf.floor_id:
            return None
        payload = self.maps.get(floor_id)
        if payload is None:
            self.unknown_floor[robot] = floor_id
            return None
        self.unknown_floor.pop(robot, None)
        rf.floor_id = floor_id
        rf.switches += 1
        return payload

    def robot_floor(self, robot: str) -> str:
        rf = self.robots.get(robot)
        return rf.floor_id if rf else ""

    def robot_payload(self, robot: str) -> bytes | None:
        """The current map of a robot, or None while its floor is unknown."""
        f = self.robot_floor(robot)
        return self.maps.get(f) if f else None

    def known_robots(self) -> list[str]:
        return sorted(r for r, rf in self.robots.items() if rf.floor_id)

    def problems(self) -> list[str]:
        out = [
            f"map of floor {f!r} failed to load: {why}"
            for f, why in sorted(self.load_errors.items())
        ]
        out += [
            f"no transform for floor {f!r}: {why}"
            for f, why in sorted(self.transform_errors.items())
        ]
        out += [
            f"robot {r!r} reports floor {f!r}, which has no map"
            for r, f in sorted(self.unknown_floor.items())
        ]
        return out
