"""nav node: the thin bus adapter around ``Navigator`` (keys in README.md).

Callbacks only store the latest scan and map (and apply small messages under a lock); the
control loop (``step``, at ``control_rate_hz``) localizes on the newest scan, loads a new map,
updates the costmaps, drives and publishes ``cmd/vel``, ``nav/pose``, ``nav/status`` and
``nav/path``. Goals are answered by the ``nav/goal`` queryable.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path as PathLib

import msgspec
import numpy as np

from services.nav.config import NavConfig
from services.nav.navigator import Navigator
from services.nav.pose_file import MAX_POSE_FILE_AGE_S, load_pose, save_pose
from services.nav.spec import SPEC
from shared import keys
from shared.building import Building
from shared.bus import Bus
from shared.clock import Clock, WallClock
from shared.config import ConfigError
from shared.msgs import (
    DoorState,
    FloorTransform,
    LaserScan,
    NavGoal,
    NavGoalReply,
    OccupancyGrid,
    Odometry,
    Path,
    PeopleTracks,
    PoseEstimate,
    TaskStatus,
    Twist,
)
from shared.msgs.base import Header
from shared.node import Node
from shared.service import ServiceContext

log = logging.getLogger("liftnav.nav")


def build(ctx: ServiceContext) -> NavNode:
    cfg, building = ctx.config, ctx.building
    if building is not None and cfg.initial_location:
        if cfg.initial_location not in building.floor(cfg.initial_floor).locations:
            raise ConfigError(
                f"initial pose {cfg.initial_floor}:{cfg.initial_location}: "
                f"no such location in {ctx.args.building}"
            )
    state = PathLib(ctx.args.state_dir) / f"nav_{ctx.robot}.json" if ctx.args.state_dir else None
    return NavNode(ctx.bus, cfg, ctx.robot, building, ctx.clock, state)


class NavNode:
    def __init__(
        self,
        bus: Bus,
        cfg: NavConfig,
        robot: str,
        building: Building | None = None,
        clock: Clock | None = None,
        pose_file: PathLib | None = None,
    ) -> None:
        self.cfg, self.robot, self.building = cfg, robot, building
        self.pose_file = pose_file
        self._pose_saved = 0.0
        self.clock = clock or WallClock()
        self.node = Node.for_spec(SPEC, bus, robot, self.clock, building.name if building else "")
        self.ctrl = Navigator(cfg, building, np.random.default_rng(cfg.seed))
        self._lock = threading.Lock()
        self._inbox_lock = threading.Lock()
        self._inbox: dict[str, tuple] = {}
        self._scan: LaserScan | None = None
        self._map: OccupancyGrid | None = None
        self._last = {"pose": -1e18, "status": -1e18, "idle_cmd": -1e18}
        self._last_state = ""
        self._was_active = False
        n = self.node
        n.subscribe(keys.scan(robot), LaserScan, lambda k, m: self._store("_scan", m))
        n.subscribe(keys.robot_map(robot), OccupancyGrid, lambda k, m: self._store("_map", m))
        # The inputs wait in an inbox (the newest per slot) for the next step: a callback that
        # waited for the step's lock held up every later message of its key, and nav drove on
        # odometry and people a second old while its step ran.
        n.subscribe(keys.odom(robot), Odometry, self._to_inbox("odom", self.ctrl.on_odom))
        n.subscribe(keys.elevator_door(robot), DoorState, self._to_inbox("door", self.ctrl.on_door))
        n.subscribe(keys.people(robot), PeopleTracks, self._to_inbox("people", self.ctrl.on_people))
        n.subscribe(
            keys.nav_initial_pose(robot),
            PoseEstimate,
            self._to_inbox("initial_pose", self.ctrl.on_initial_pose),
        )
        n.subscribe(
            keys.task_status(robot),
            TaskStatus,
            self._to_inbox("status", lambda s: self.ctrl.on_task_status(s, self.clock.now_ns())),
        )
        n.serve(keys.nav_goal(robot), NavGoal, self._on_goal)

    def _store(self, attr: str, msg) -> None:
        with self._inbox_lock:  # never the step's lock (see the inbox)
            if attr == "_scan" and self._scan is not None:
                self.node.stats.dropped["scan_replaced"] += (
                    1  # an unprocessed scan replaced by a newer one
                )
            setattr(self, attr, msg)

    def _locked(self, fn, msg) -> None:
        with self._lock:
            fn(msg)

    def _to_inbox(self, slot: str, apply):
        """A callback keeping the newest message of ``slot`` (per elevator for doors)."""

        def on(key: str, msg) -> None:
            name = f"{slot}:{msg.elevator_id}" if slot == "door" else slot
            with self._inbox_lock:
                self._inbox[name] = (apply, msg)

        return on

    def _apply_inbox(self) -> None:
        """Hand the waiting inputs to the navigator (holding the step's lock)."""
        with self._inbox_lock:
            inbox, self._inbox = self._inbox, {}
        for apply, msg in inbox.values():
            apply(msg)

    def _on_goal(self, key: str, goal: NavGoal | None) -> NavGoalReply:
        if goal is None:
            return NavGoalReply(accepted=False, reason="empty or undecodable goal")
        with self._lock:
            self._apply_inbox()  # the goal is planned from the newest pose and doors
            reply = self.ctrl.handle_goal(goal, self.clock.now_ns())
            log.info(
                "goal %s (%s %.2f, %.2f on %s): %s %s",
                goal.goal_id,
                goal.mode,
                goal.x,
                goal.y,
                goal.floor_id,
                "accepted" if reply.accepted else "rejected",
                reply.reason,
            )
            if reply.accepted:
                self._publish_path()
            self._publish_status()
        return msgspec.structs.replace(reply, header=self._header("map"))  # stamped: sim time

    # -- lifecycle --------------------------------------------------------------------------------
    def activate(self) -> None:
        self.node.activate()
        saved = (
            load_pose(self.pose_file, MAX_POSE_FILE_AGE_S) if self.pose_file is not None else None
        )
        if saved is not None:  # a restart: go on from where nav last was, not from the start pose
            log.info(
                "starting from the pose saved in %s: floor %s (%.2f, %.2f)",
                self.pose_file,
                saved.estimate.floor_id,
                saved.estimate.pose.x,
                saved.estimate.pose.y,
            )
            self._locked(
                lambda est: self.ctrl.on_restart_pose(est, saved.odom, saved.age_s),
                saved.estimate,
            )
        m = self.node.query_one(keys.robot_map(self.robot), OccupancyGrid, timeout_s=2.0)
        if m is not None:
            self._store("_map", m)
        else:
            log.info("no map yet: waiting for %s", keys.robot_map(self.robot))

    def on_reconnect(self) -> None:
        """After a router outage: the map map_mux pushed meanwhile was lost; ask for it again
        (the same version is ignored, a new floor's brings its transforms)."""
        m = self.node.query_one(keys.robot_map(self.robot), OccupancyGrid, timeout_s=2.0)
        if m is not None:
            self._store("_map", m)

    def close(self) -> None:
        self.node.publish(keys.cmd_vel(self.robot), Twist(header=self._header("base")))
        self.node.close()

    def _header(self, frame: str) -> Header:
        return Header(self.clock.now_ns(), frame, self.robot)

    def _transforms(self, grid: OccupancyGrid) -> dict:
        name = grid.building or (self.building.name if self.building else "")
        out = {}
        if name and self.ctrl.floor_id and grid.floor_id != self.ctrl.floor_id:
            for fid in (self.ctrl.floor_id, grid.floor_id):
                t = self.node.query_one(
                    keys.building_transform(name, fid), FloorTransform, timeout_s=1.0
                )
                if t is not None:
                    out[fid] = t
        return out

    # -- the control loop -------------------------------------------------------------------------
    def tick(self) -> None:
        self.step()
        self.node.tick()

    def step(self) -> None:
        with self._inbox_lock:
            grid, self._map = self._map, None
            scan, self._scan = self._scan, None
        if grid is not None:
            transforms = self._transforms(grid)
            with self._lock:
                try:
                    self.ctrl.set_transforms(transforms)
                    log.info(
                        "map of floor %s v%d: %s",
                        grid.floor_id,
                        grid.version,
                        self.ctrl.on_map(grid),
                    )
                except ValueError as exc:
                    log.warning("map not used: %s", exc)
                    self.node.stats.set_status("degraded", f"map not used: {exc}")
        with self._lock:
            self._apply_inbox()
            if scan is not None:
                self.ctrl.on_scan(scan)
            now = self.clock.now_ns()
            res = self.ctrl.step(now)
            active = self.ctrl.state in ("active", "recovering")
            stopped = self._was_active and not active  # the goal just ended: stop at once
            self._was_active = active
            if active or stopped or (now - self._last["idle_cmd"]) / 1e9 >= 0.5:
                self.node.publish(
                    keys.cmd_vel(self.robot),
                    Twist(header=self._header("base"), linear_mps=res.v_mps, angular_rps=res.w_rps),
                )
                self._last["idle_cmd"] = now
            if res.path_changed:
                self._publish_path()
            c = self.cfg.controller
            if (now - self._last["pose"]) / 1e9 >= c.pose_publish_period_s:
                est = self.ctrl.pose_estimate()
                if (
                    est is not None
                    and self.pose_file is not None
                    and time.monotonic() - self._pose_saved >= 1.0
                ):
                    self._pose_saved = time.monotonic()
                    save_pose(self.pose_file, est, self.ctrl.amcl.estimate_odom)
                if est is not None:
                    self.node.publish(
                        keys.nav_pose(self.robot),
                        PoseEstimate(
                            header=self._header(f"{est.floor_id}/map"),
                            floor_id=est.floor_id,
                            pose=est.pose,
                            covariance=est.covariance,
                            particles=est.particles,
                            converged=est.converged,
                        ),
                    )
                self._last["pose"] = now
            if (
                self.ctrl.state != self._last_state
                or (now - self._last["status"]) / 1e9 >= c.status_publish_period_s
            ):
                self._publish_status()

    def _publish_status(self) -> None:
        st = self.ctrl.status()
        self.node.publish(
            keys.nav_status(self.robot),
            st.__class__(
                header=self._header(""),
                goal_id=st.goal_id,
                state=st.state,
                reason=st.reason,
                progress=st.progress,
                distance_remaining_m=st.distance_remaining_m,
                recovery=st.recovery,
            ),
        )
        self._last["status"] = self.clock.now_ns()
        self._last_state = self.ctrl.state
        limit = self.ctrl.limit
        degraded = self.ctrl.state == "waiting" or limit.factor < 1.0
        self.node.stats.set_status(
            "degraded" if degraded else "ok", "; ".join(r for r in (st.reason, limit.reason) if r)
        )

    def _publish_path(self) -> None:
        p = self.ctrl.plan
        if p is not None:
            self.node.publish(
                keys.nav_path(self.robot),
                Path(
                    header=self._header(f"{self.ctrl.floor_id}/map"),
                    floor_id=self.ctrl.floor_id,
                    goal_id=self.ctrl.goal.goal_id if self.ctrl.goal else "",
                    poses=p.poses,
                ),
            )
