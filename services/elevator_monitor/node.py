"""elevator_monitor node: lidar door state and barometric floor state of one robot.

Reads   ``liftnav/<robot>/sensor/scan``      LaserScan      (door monitor, one DoorState each)
        ``liftnav/<robot>/sensor/pressure``  Pressure       (floor monitor, one FloorState each)
        ``liftnav/<robot>/nav/pose``         PoseEstimate   (robot pose in its floor's map)
        ``liftnav/<robot>/task/status``      TaskStatus     (elevator to watch, known floor, phase)
Writes  ``liftnav/<robot>/elevator/door``    DoorState      (the watched door's, then each other
                                                             door in range)
        ``liftnav/<robot>/elevator/floor``   FloorState     (floor_id set only when confirmed)

The node decodes, calls the two cores (``core_door``, ``core_floor``) and publishes; the door
core's debounced state feeds the floor core (a stop is confirmed when the door opens). FloorState
is held back for ``startup_wait_s`` after start (or until a TaskStatus arrives) so that a monitor
restarted in mid-ride hears the planner say "ride" before it publishes the initial floor.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from pathlib import Path

import numpy as np

from services.elevator_monitor.anchor_file import load_anchor, save_anchor
from services.elevator_monitor.config import MonitorConfig
from services.elevator_monitor.core_door import DoorMonitor
from services.elevator_monitor.core_floor import FloorMonitor
from services.elevator_monitor.core_floor_params import FloorEstimate
from services.elevator_monitor.spec import SPEC
from shared import keys
from shared.building import Building
from shared.bus import Bus
from shared.clock import Clock
from shared.msgs import DoorState, FloorState, Header, LaserScan, PoseEstimate, Pressure, TaskStatus
from shared.node import Node
from shared.service import ServiceContext

log = logging.getLogger("liftnav.elevator_monitor")


def build(ctx: ServiceContext) -> ElevatorMonitorNode:
    state_dir = ctx.args.state_dir
    anchor = Path(state_dir) / f"elevator_monitor_{ctx.robot}.json" if state_dir else None
    return ElevatorMonitorNode(ctx.bus, ctx.robot, ctx.building, ctx.config, ctx.clock, anchor)


class ElevatorMonitorNode:
    def __init__(
        self,
        bus: Bus,
        robot: str,
        building: Building,
        config: MonitorConfig,
        clock: Clock,
        anchor_file: Path | None = None,
    ) -> None:
        self.robot = robot
        self.anchor_file = anchor_file
        self.config = config
        self.node = Node.for_spec(SPEC, bus, robot, clock, building.name)
        stops = {eid: dict(e.stops) for eid, e in building.elevators.items()}
        self.door = DoorMonitor(stops, config.door, config.debounce_scans)
        levels = {fid: f.level for fid, f in building.floors.items()}
        served = {eid: frozenset(e.stops) for eid, e in building.elevators.items()}
        heights = {
            fid: building.height_of(fid) for fid in building.floors
        }  # storeys of their own heights
        self.floor = FloorMonitor(
            levels,
            served,
            config.floor_params(building.pressure_per_floor_pa, building.floor_height_m),
            heights,
        )
        if config.initial_floor and config.initial_floor not in levels:
            raise ValueError(
                f"initial_floor {config.initial_floor!r} is not a floor of building "
                f"{building.name!r} ({', '.join(levels)})"
            )
        self._saved: dict | None = None  # the snapshot last written to anchor_file
        self._saved_wall_s = 0.0
        if not self._resume():
            self.floor.start(config.initial_floor)
        self._lock = threading.Lock()
        self._pose: PoseEstimate | None = None
        self._task: TaskStatus | None = None
        self._start_ns = clock.now_ns()
        self._floor_live = False  # FloorState publishing has begun
        self._last_floor: FloorEstimate | None = None
        self._last_stamp_ns = 0
        self.node.subscribe(keys.nav_pose(robot), PoseEstimate, self._on_pose)
        self.node.subscribe(keys.task_status(robot), TaskStatus, self._on_task)
        self.node.subscribe(keys.scan(robot), LaserScan, self._on_scan)
        self.node.subscribe(keys.pressure(robot), Pressure, self._on_pressure)

    # -- inputs ----------------------------------------------------------------------------------
    def _on_pose(self, key: str, msg: PoseEstimate) -> None:
        with self._lock:
            self._pose = msg

    def _on_task(self, key: str, msg: TaskStatus) -> None:
        with self._lock:
            self._task = msg
            stamp = msg.header.stamp_ns or self.node.clock.now_ns()
            self.floor.on_task(stamp, msg.phase, msg.floor_id, msg.elevator_id)
            self._floor_live = True

    def _on_scan(self, key: str, msg: LaserScan) -> None:
        problem = _scan_problem(msg)
        if problem:
            self.node.stats.dropped[key] += 1
            self.node.stats.set_status("degraded", f"bad scan: {problem}")
            return
        with self._lock:
            pose, task = self._pose, self._task
            pose_problem = ""
            if pose is None:
                pose_problem = "no robot pose on nav/pose yet"
            elif (
                pose.header.stamp_ns
                and msg.header.stamp_ns
                and abs(msg.header.stamp_ns - pose.header.stamp_ns)
                > self.config.max_pose_age_s * 1e9
            ):
                pose_problem = f"robot pose older than {self.config.max_pose_age_s:g} s"
            floor_id = pose.floor_id if pose is not None else ""
            rep = self.door.update(
                msg.ranges,
                msg.angle_min,
                msg.angle_increment,
                msg.range_min,
                msg.range_max,
                msg.mount.as_tuple(),
                pose.pose.as_tuple() if pose is not None else None,
                floor_id,
                task.elevator_id if task is not None else "",
                pose_problem,
            )
            self.floor.on_door(msg.header.stamp_ns, rep.state, rep.elevator_id)
            others = []
            if self.config.watch_other_doors and not pose_problem and pose is not None:
                others = self.door.update_others(
                    msg.ranges,
                    msg.angle_min,
                    msg.angle_increment,
                    msg.range_min,
                    msg.range_max,
                    msg.mount.as_tuple(),
                    pose.pose.as_tuple(),
                    floor_id,
                    rep.elevator_id,
                )
        frame = f"{floor_id}/map" if floor_id else ""
        for r in [rep, *others]:  # the watched door first: a reader that takes one per scan gets it
            out = DoorState(
                header=Header(msg.header.stamp_ns, frame, self.robot),
                elevator_id=r.elevator_id,
                floor_id=r.floor_id,
                state=r.state,  # type: ignore[arg-type]
                gamma=float(r.gamma),
                sigma=float(r.sigma),
                reason=r.reason,
            )
            self.node.publish(keys.elevator_door(self.robot), out, drop_ok=False)

    def _on_pressure(self, key: str, msg: Pressure) -> None:
        if not math.isfinite(msg.pressure_pa) or not 30_000.0 < msg.pressure_pa < 120_000.0:
            self.node.stats.dropped[key] += 1
            self.node.stats.set_status("degraded", f"implausible pressure {msg.pressure_pa!r} Pa")
            return
        with self._lock:
            est = self.floor.on_pressure(msg.header.stamp_ns, msg.pressure_pa, msg.temperature_c)
            self._last_floor, self._last_stamp_ns = est, msg.header.stamp_ns
            live = self._floor_live
        if live:
            self._publish_floor(est, msg.header.stamp_ns)

    # -- outputs ---------------------------------------------------------------------------------
    def _publish_floor(self, est: FloorEstimate, stamp_ns: int) -> None:
        out = FloorState(
            header=Header(stamp_ns, "base", self.robot),
            floor_id=est.floor_id,
            level=est.level,
            moving=est.moving,
            confirmed=est.confirmed,
            confidence=float(est.confidence),
            reference_pa=est.reference_pa,
            delta_pa=float(est.delta_pa),
            elevator_id=est.elevator_id,
        )
        self.node.publish(keys.elevator_floor(self.robot), out)

    def _resume(self) -> bool:
        snap = load_anchor(self.anchor_file) if self.anchor_file is not None else None
        if snap is None:
            return False
        try:
            resumed = self.floor.resume(snap)
        except (KeyError, TypeError, ValueError) as exc:
            log.warning("saved floor anchor %s not used: %s", self.anchor_file, exc)
            return False
        if resumed:
            log.info("resumed from %s: %s", self.anchor_file, self.floor.reason)
        return resumed

    def _save_anchor(self) -> None:
        """At once when the anchor floor or stage changes, else at most once a second."""
        with self._lock:
            snap = self.floor.snapshot()
        last, now = self._saved, time.monotonic()
        if snap == last:
            return
        changed = last is None or (snap["stage"], snap["f0"]) != (last["stage"], last["f0"])
        if not changed and now - self._saved_wall_s < 1.0:
            return
        if save_anchor(self.anchor_file, snap):
            self._saved, self._saved_wall_s = snap, now
        else:
            self.node.stats.dropped["state_file"] += 1
            self.node.stats.set_status("degraded", f"cannot write {self.anchor_file}")

    def tick(self) -> None:
        """Start FloorState after the startup wait (publishing the initial floor at once)."""
        if self.anchor_file is not None:
            self._save_anchor()
        now = self.node.clock.now_ns()
        with self._lock:
            first = (
                not self._floor_live and now - self._start_ns >= self.config.startup_wait_s * 1e9
            )
            if first:
                self._floor_live = True
                est = self._last_floor or self.floor.estimate()
        if first:
            self._publish_floor(est, self._last_stamp_ns or now)
        self.node.tick()

    def activate(self) -> None:
        self.node.activate()
        log.info(
            "%d elevators, initial floor %r, %.1f Pa/floor",
            len(self.door.stops),
            self.config.initial_floor,
            self.floor.params.pressure_per_floor_pa,
        )

    def close(self) -> None:
        self.node.close()


def _scan_problem(msg: LaserScan) -> str:
    r = msg.ranges
    if not isinstance(r, np.ndarray) or r.ndim != 1 or r.size == 0:
        return "ranges must be a non-empty 1-D array"
    if not (
        math.isfinite(msg.angle_increment)
        and msg.angle_increment > 0
        and math.isfinite(msg.angle_min)
    ):
        return f"angle_increment {msg.angle_increment!r} must be a positive number"
    if not (math.isfinite(msg.range_max) and msg.range_max > 0):
        return f"range_max {msg.range_max!r} must be positive"
    return ""
