"""What a fleet run measures from the simulator's truth and every service's Health: the
distances between robots, collisions between them, double boardings, the real-time factor,
CPU by host and service, and one PNG per floor with every robot's trajectory.

Only the evaluator reads the truth; the robots never do (they see each other by lidar and by
the poses they share on the bus).
"""

from __future__ import annotations

import math
import statistics
import threading
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from missions.report import decoding
from services.task_planner.core_arbitration import ArbitrationParams, car_capacity
from shared import keys
from shared.building import Building
from shared.bus import Bus
from shared.msgs import Clock, ElevatorTruth, Health, RobotTruth

ROBOT_RADIUS_M = math.hypot(0.6, 0.6) / 2  # the simulated robot's footprint circle (core_robot)
COLORS = [(220, 40, 40), (40, 90, 220), (30, 160, 60), (200, 120, 0), (150, 40, 180), (0, 160, 170)]


@dataclass
class FleetCollector:
    bus: Bus
    robots: list[str]
    building: Building
    params: ArbitrationParams = field(default_factory=ArbitrationParams)
    measuring: bool = False
    trajectory: dict[str, dict[str, list[tuple[float, float]]]] = field(
        default_factory=lambda: defaultdict(lambda: defaultdict(list))
    )  # robot -> floor -> xy
    truth: dict[str, RobotTruth] = field(default_factory=dict)
    elevators: dict[str, ElevatorTruth] = field(default_factory=dict)
    min_clearance_m: float = math.inf
    robot_collisions: int = 0
    collision_what: list[str] = field(default_factory=list)
    double_boardings: int = 0
    rtf: list[float] = field(default_factory=list)
    cpu: dict[tuple[str, str], list[float]] = field(default_factory=lambda: defaultdict(list))
    _crowded: set = field(default_factory=set)
    _counted: dict[str, int] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _subs: list = field(default_factory=list)

    def start(self) -> None:
        subs = [(keys.truth_robot(r), RobotTruth, self._on_robot) for r in self.robots]
        subs += [
            ("liftnav/sim/truth/elevator/*", ElevatorTruth, self._on_elevator),
            (keys.health_all(), Health, self._on_health),
            (keys.sim_clock(), Clock, self._on_clock),
        ]
        for key, typ, cb in subs:
            self._subs.append(self.bus.subscribe(key, decoding(typ, cb, self._lock)))

    def _on_clock(self, c: Clock) -> None:
        if self.measuring and c.header.robot in (
            "",
            self.robots[0],
        ):  # one robot's copy of the clock
            self.rtf.append(c.real_time_factor)

    def _on_elevator(self, e: ElevatorTruth) -> None:
        self.elevators[e.elevator_id] = e

    def _on_health(self, h: Health) -> None:
        if self.measuring and h.uptime_s > 2.0:
            self.cpu[(h.instance if h.instance in self.robots else "building", h.service)].append(
                h.cpu_fraction
            )

    def _on_robot(self, t: RobotTruth) -> None:
        robot = t.header.robot
        self.truth[robot] = t
        if not self.measuring:
            self._counted[robot] = t.collision_count
            return
        if t.floor_id:
            traj = self.trajectory[robot][t.floor_id]
            if not traj or math.dist(traj[-1], (t.pose.x, t.pose.y)) > 0.05:
                traj.append((t.pose.x, t.pose.y))
        self._count_collisions(robot, t)
        self._distances(robot, t)
        self._boardings()

    def _count_collisions(self, robot: str, t: RobotTruth) -> None:
        new = t.collision_count - self._counted.get(robot, t.collision_count)
        self._counted[robot] = t.collision_count
        if new <= 0:
            return
        for c in t.collisions[-new:]:
            if c.what.startswith("robot:"):
                self.robot_collisions += 1
                what = f"{robot}-{c.what.split(':', 1)[1]}"
                if what not in self.collision_what:
                    self.collision_what.append(what)

    def _distances(self, robot: str, t: RobotTruth) -> None:
        for other, o in self.truth.items():
            if other == robot or not t.floor_id or o.floor_id != t.floor_id:
                continue
            gap = math.hypot(o.pose.x - t.pose.x, o.pose.y - t.pose.y) - 2 * ROBOT_RADIUS_M
            self.min_clearance_m = min(self.min_clearance_m, gap)

    def _boardings(self) -> None:
        """Robots in one car beyond its room (robot footprints, less the people in it)."""
        by_car: dict[str, set[str]] = defaultdict(set)
        for r, t in self.truth.items():
            if t.in_elevator:
                by_car[t.in_elevator].add(r)
        crowded = set()
        for eid, robots in by_car.items():
            e, truth = self.building.elevators.get(eid), self.elevators.get(eid)
            if e is None or len(robots) < 2:
                continue
            people = len(truth.passengers) if truth is not None else 0
            if len(robots) > max(
                1, car_capacity(e.car_width_m * e.car_depth_m, people, self.params)
            ):
                crowded.add((eid, frozenset(robots)))
        self.double_boardings += len(crowded - self._crowded)
        self._crowded = crowded

    def close(self) -> None:
        for s in self._subs:
            s.close()

    # -- results -----------------------------------------------------------------------------------
    def results(self) -> dict:
        with self._lock:
            by_host: dict[str, dict[str, float]] = defaultdict(dict)
            for (host, svc), v in sorted(self.cpu.items()):
                by_host[host][svc] = round(float(np.median(v)), 3)
            mux = by_host.get("building", {}).get("map_mux")
            return {
                "double_boardings": self.double_boardings,
                "robot_collisions": self.robot_collisions,
                "robot_collision_with": self.collision_what,
                "min_robot_distance_m": round(self.min_clearance_m, 3)
                if self.min_clearance_m < 1e9
                else None,
                "rtf": round(statistics.median(self.rtf), 3) if self.rtf else None,
                "rtf_min": round(min(self.rtf), 3) if self.rtf else None,
                "cpu_by_service": dict(by_host),
                "cpu_total": round(sum(sum(v.values()) for v in by_host.values()), 3),
                "map_mux_cpu_fraction": mux,
            }


def draw_fleet_floors(
    building: Building, collector: FleetCollector, out_dir: Path, title: str
) -> list[str]:
    """One PNG per floor any robot drove on: the map, the doors, each robot's trajectory in its
    colour."""
    from PIL import ImageDraw

    from services.hw_bridge.snapshot import ElevatorView, draw_floor

    out_dir.mkdir(parents=True, exist_ok=True)
    floors = sorted({f for per in collector.trajectory.values() for f in per})
    written = []
    for floor_id in floors:
        fmap = building.load_map(floor_id)
        doors = [
            ElevatorView(
                e.id,
                e.stops[floor_id].left,
                e.stops[floor_id].right,
                e.stops[floor_id].car_polygon(e.car_width_m, e.car_depth_m),
                0.0,
                False,
                e.id,
            )
            for e in building.elevators.values()
            if floor_id in e.stops
        ]
        k = max(0.5, min(4.0, 1200.0 / max(1, fmap.grid.shape[1])))
        img = draw_floor(
            fmap,
            (),
            (),
            None,
            doors,
            crop=False,
            scale=k,
            title=f"{title}: floor {floor_id} ({', '.join(collector.robots)})",
        )
        d = ImageDraw.Draw(img, "RGBA")
        h, res, (ox, oy) = fmap.grid.shape[0], fmap.resolution_m, fmap.origin[:2]
        for i, robot in enumerate(collector.robots):
            pts = [
                ((x - ox) / res * k, (h - (y - oy) / res) * k)
                for x, y in collector.trajectory[robot].get(floor_id, [])
            ]
            color = COLORS[i % len(COLORS)]
            if len(pts) > 1:
                d.line(pts, fill=(*color, 230), width=3)
            if pts:
                x, y = pts[-1]
                d.ellipse((x - 6, y - 6, x + 6, y + 6), outline=(*color, 255), width=3)
                d.text((x + 8, y - 8), robot, fill=(*color, 255))
        path = out_dir / f"floor_{floor_id}.png"
        img.save(path)
        written.append(str(path))
    return written
