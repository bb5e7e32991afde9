"""What the demo measures while a mission runs: sim truth, tracks and Health, then the report
numbers (distances to people, collisions, final error, CPU by service) and one PNG per floor
(drawn by ``floor_pictures``).
"""

from __future__ import annotations

import math
import threading
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shared import keys
from shared.building import Building
from shared.bus import Bus
from shared.codec import DecodeError, decode
from shared.msgs import ElevatorTruth, Health, PeopleTracks, PeopleTruth, RobotTruth


def decoding(typ, cb, lock: threading.Lock):
    """A bus callback decoding ``typ`` and calling ``cb(msg)`` under ``lock``; undecodable
    payloads are skipped (a truth recorder, not a service: nothing to count)."""

    def on(key: str, payload: bytes) -> None:
        try:
            msg = decode(payload, typ, key)
        except DecodeError:
            return
        with lock:
            cb(msg)

    return on


@dataclass
class TruthCollector:
    """Subscribes to the simulator's truth, the robot's people tracks and every Health."""

    bus: Bus
    robot: str
    # floor -> (x, y, yaw, t [s] since the first measured pose), the robot's true path
    trajectory: dict[str, list[tuple[float, float, float, float]]] = field(
        default_factory=lambda: defaultdict(list)
    )
    rode: set[str] = field(default_factory=set)  # elevators the robot was inside
    t0_ns: int | None = None
    people_seen: dict[str, list[tuple[float, float]]] = field(
        default_factory=lambda: defaultdict(list)
    )
    tracks: dict[str, dict[int, list[tuple[float, float]]]] = field(
        default_factory=lambda: defaultdict(lambda: defaultdict(list))
    )
    elevators: dict[str, ElevatorTruth] = field(default_factory=dict)
    cpu: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    min_dist_outside_car: float = math.inf
    min_dist_any: float = math.inf
    collisions: int = 0
    collision_what: list[str] = field(default_factory=list)
    last_truth: RobotTruth | None = None
    measuring: bool = False
    _people: PeopleTruth | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _subs: list = field(default_factory=list)

    def start(self) -> None:
        for key, typ, cb in (
            (keys.truth_robot(self.robot), RobotTruth, self._on_robot),
            (keys.truth_people(), PeopleTruth, self._on_people),
            ("liftnav/sim/truth/elevator/*", ElevatorTruth, self._on_elevator),
            (keys.people(self.robot), PeopleTracks, self._on_tracks),
            (keys.health_all(), Health, self._on_health),
        ):
            self._subs.append(self.bus.subscribe(key, decoding(typ, cb, self._lock)))

    def _on_robot(self, t: RobotTruth) -> None:
        self.last_truth = t
        if not self.measuring:
            return
        if self.t0_ns is None:
            self.t0_ns = t.header.stamp_ns
        if t.in_elevator:
            self.rode.add(t.in_elevator)
        if t.floor_id:
            traj = self.trajectory[t.floor_id]
            if not traj or math.dist(traj[-1][:2], (t.pose.x, t.pose.y)) > 0.05:
                traj.append(
                    (t.pose.x, t.pose.y, t.pose.yaw, (t.header.stamp_ns - self.t0_ns) / 1e9)
                )
        self.collisions = max(self.collisions, t.collision_count)
        for c in t.collisions:
            if c.what not in self.collision_what:
                self.collision_what.append(c.what)
        p = self._people
        if p is None or not t.floor_id:
            return
        for person in p.people:
            if person.floor_id != t.floor_id:
                continue
            d = math.hypot(person.x - t.pose.x, person.y - t.pose.y)
            self.min_dist_any = min(self.min_dist_any, d)
            if not person.in_elevator and not t.in_elevator:
                self.min_dist_outside_car = min(self.min_dist_outside_car, d)

    def _on_people(self, p: PeopleTruth) -> None:
        self._people = p
        if not self.measuring:
            return
        for person in p.people:
            if person.floor_id:
                self.people_seen[person.floor_id].append((person.x, person.y))

    def _on_elevator(self, e: ElevatorTruth) -> None:
        self.elevators[e.elevator_id] = e

    def _on_tracks(self, t: PeopleTracks) -> None:
        if self.measuring and t.floor_id:
            for tr in t.tracks:
                self.tracks[t.floor_id][tr.id].append((tr.x, tr.y))

    def _on_health(self, h: Health) -> None:
        if self.measuring and h.uptime_s > 2.0:
            self.cpu[h.service].append(h.cpu_fraction)

    def close(self) -> None:
        for s in self._subs:
            s.close()

    # -- results -----------------------------------------------------------------------------------
    def cpu_by_service(self) -> dict[str, float]:
        """Median share of one core per service over the mission (instances of a service summed)."""
        with self._lock:
            return {svc: round(float(np.median(v)), 3) for svc, v in sorted(self.cpu.items()) if v}

    def final_error_m(self, building: Building, floor_id: str, location: str) -> float | None:
        t = self.last_truth
        if (
            t is None
            or t.floor_id != floor_id
            or location not in building.floor(floor_id).locations
        ):
            return None
        x, y, _ = building.floor(floor_id).locations[location]
        return round(math.hypot(t.pose.x - x, t.pose.y - y), 3)


def draw_floors(
    building: Building,
    collector: TruthCollector,
    out_dir: Path,
    title: str,
    start: str = "",
    goal: str = "",
    track_ids: bool = False,
) -> list[str]:
    """One PNG per floor the robot drove on (``floor_pictures``): start and goal are
    FLOOR:LOCATION."""
    from missions.floor_pictures import CarView, FloorPicture, draw, time_mark_step_s

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    marks = {}
    for what, spec in (("start", start), ("goal", goal)):
        floor, _, loc = spec.partition(":")
        if floor in building.floors and loc in building.floors[floor].locations:
            marks[what] = (floor, building.floors[floor].locations[loc])
    times = [q[3] for traj in collector.trajectory.values() for q in traj]
    step = time_mark_step_s(max(times) - min(times)) if times else 0.0
    for floor_id, traj in sorted(collector.trajectory.items()):
        cars = [
            CarView(
                e.id,
                e.stops[floor_id].car_polygon(e.car_width_m, e.car_depth_m),
                e.stops[floor_id].left,
                e.stops[floor_id].right,
                e.id in collector.rode,
            )
            for e in building.elevators.values()
            if floor_id in e.stops
        ]
        tracks = {
            tid: np.asarray(pts)
            for tid, pts in collector.tracks.get(floor_id, {}).items()
            if len(pts) > 1
        }
        pic = FloorPicture(
            floor_id,
            building.load_map(floor_id),
            list(traj),
            tracks,
            cars,
            start=marks["start"][1] if marks.get("start", ("",))[0] == floor_id else None,
            goal=marks["goal"][1] if marks.get("goal", ("",))[0] == floor_id else None,
            title=f"{title} - floor {floor_id}",
            mark_step_s=step,
        )
        path = out_dir / f"floor_{floor_id}.png"
        draw(pic, path, track_ids=track_ids)
        written.append(str(path))
    return written
