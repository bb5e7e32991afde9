"""The nav service's logic without the bus: localization, costmaps, goals, planning and driving.

``Navigator`` takes decoded messages and ``now_ns`` and returns what to publish; the node
(``node.py``) only wires it to the bus, and the bench drives it against the in-process
simulator. The goal lifecycle is a statechart (``GoalChart``): idle, waiting (no map or no
pose), active, recovering, succeeded, failed, canceled.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from services.nav import goals, replanning
from services.nav.config import NavConfig
from services.nav.controller import along_path, nearest_index
from services.nav.core_amcl import Amcl, AmclError
from services.nav.core_costmap import LETHAL
from services.nav.core_floor_switch import FloorSwitchError, carry_pose
from services.nav.core_freshness import SpeedLimit, speed_limit
from services.nav.core_global_planner import Plan, PlanningError
from services.nav.core_recovery import ProgressMonitor, RecoveryRunner
from services.nav.core_scan_guard import ScanGuard
from services.nav.costmaps import (
    FloorCostmaps,
    build_floor_costmaps,
    clearance,
    distance_field,
    grow,
    map_with_cars,
    point_in_convex,
    riders_in_cars,
)
from services.nav.goal_chart import GoalChart
from services.nav.plugins import make_controller, make_planner
from services.nav.pose_resets import PoseResets
from shared.building import Building
from shared.msgs import (
    DoorState,
    LaserScan,
    NavGoal,
    NavGoalReply,
    NavStatus,
    OccupancyGrid,
    Odometry,
    PeopleTracks,
    PoseEstimate,
    TaskStatus,
)
from shared.msgs.base import Pose2D
from shared.msgs.nav import LEASE_EXPIRED

log = logging.getLogger("liftnav.nav")
DEAF_GAP_NS = 1_000_000_000  # a step this long after the last: nav heard nothing meanwhile


@dataclass
class StepResult:
    v_mps: float = 0.0
    w_rps: float = 0.0
    phase: str = "idle"
    path_changed: bool = False
    teb_ms: float = 0.0


class Navigator(PoseResets):
    def __init__(self, cfg: NavConfig, building: Building | None, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.building = building
        self.amcl = Amcl(cfg.amcl, rng)
        self.chart = GoalChart()
        self.maps: FloorCostmaps | None = None
        self.floor_id = ""
        self.map_version = -1
        self.odom: tuple[float, float, float] | None = None
        self._odoms: deque[tuple[int, tuple[float, float, float]]] = deque(maxlen=50)
        self.guard = ScanGuard()
        self._restart: tuple | None = None  # a saved pose waiting for odometry to carry it
        self.vel = (0.0, 0.0)
        self.people = np.zeros((0, 4))
        self.bodies = np.zeros((0, 2))
        self.riders = np.zeros((0, 2))
        self.door_open: dict[str, bool] = {}
        self.pending_initial: PoseEstimate | None = None
        self._settle_updates = 0  # standing-still AMCL updates due at the next initialisation
        self.transforms: dict = {}
        self.goal: NavGoal | None = None
        self.plan: Plan | None = None
        self.path_index = 0
        self.goal_length_m = 1.0
        self.reason = "no map yet"
        self.recovery_name = ""
        self.planner = make_planner(cfg)
        self.driver = make_controller(cfg)
        self.progress = ProgressMonitor(cfg.recovery)
        self.recovery = RecoveryRunner(cfg.recovery)
        self._last_plan_ns = 0
        self._last_global_ns = 0
        self._last_step_ns = 0
        self._plan_failures = 0
        self._rejection_relocalized_ns = 0
        self.plan_ms: list[float] = []
        self.stamps: dict[str, int | None] = {
            "scan": None,
            "odom": None,
            "people": None,
        }  # latest input stamps
        self.limit = SpeedLimit(1.0, "")
        self.lease_renewed_ns = 0  # the last TaskStatus naming the goal (goals with a lease)
        self.chart.wait()

    # -- state ------------------------------------------------------------------------------------
    @property
    def state(self) -> str:
        return str(self.chart.current_state_value)

    @property
    def localized(self) -> bool:
        return self.amcl.initialized and self.amcl.has_map

    def pose(self) -> tuple[float, float, float] | None:
        if not self.localized:
            return None
        return self.amcl.estimate()[0]

    # -- inputs -----------------------------------------------------------------------------------
    def on_odom(self, msg: Odometry) -> None:
        self.stamps["odom"] = msg.header.stamp_ns
        self.odom = msg.pose.as_tuple()
        self._odoms.append((msg.header.stamp_ns, self.odom))
        self.vel = (msg.linear_mps, msg.angular_rps)
        if self._restart is not None:
            self._apply_restart()

    def _odom_at(self, stamp_ns: int) -> tuple[float, float, float] | None:
        """The odometry pose nearest in time to ``stamp_ns`` (the latest for an unstamped one)."""
        if not stamp_ns or not self._odoms:
            return self.odom
        return min(self._odoms, key=lambda so: abs(so[0] - stamp_ns))[1]

    def on_map(self, msg: OccupancyGrid) -> str:
        """A map from map_mux: first map, a new version of this floor's, or a new floor after a
        ride."""
        grid = np.asarray(msg.data)
        if grid.ndim != 2 or grid.size == 0 or not msg.floor_id:
            raise ValueError(f"unusable map: floor {msg.floor_id!r}, shape {grid.shape}")
        if msg.floor_id == self.floor_id and msg.version == self.map_version:
            return "unchanged"
        origin = (msg.origin.x, msg.origin.y)
        prev_floor, est = self.floor_id, (self.amcl.estimate() if self.localized else None)
        self.amcl.set_map(
            map_with_cars(grid, msg.resolution_m, origin, self.building, msg.floor_id),
            msg.resolution_m,
            origin,
            msg.floor_id,
        )
        self.maps = build_floor_costmaps(
            self.cfg, msg.floor_id, grid, msg.resolution_m, origin, self.building
        )
        for eid, is_open in self.door_open.items():
            self.maps.set_door_open(eid, is_open)
        self.floor_id, self.map_version = msg.floor_id, msg.version
        self.people = np.zeros((0, 4))
        self.bodies = np.zeros((0, 2))
        self.riders = np.zeros((0, 2))
        what = "loaded"
        if est is not None and prev_floor == msg.floor_id:
            self.amcl.initialize(est[0], est[1] + np.diag([1e-4, 1e-4, 1e-5]))
            what = "updated"
        elif est is not None and prev_floor:
            what = self._switch_floor(prev_floor, est)
        else:
            self._initial_pose_for(msg.floor_id)
        if (
            self.goal is not None
            and self.goal.floor_id != msg.floor_id
            and self.state in ("active", "recovering")
        ):
            self._finish("fail", f"floor changed to {msg.floor_id!r} during the goal")
        self.plan = None
        self.driver.reset()
        self._refresh_waiting()
        return what

    def _switch_floor(self, prev_floor: str, est) -> str:
        pose, cov = est[0], est[1]
        elevator = None
        if self.building is not None:
            for e in self.building.elevators.values():
                door = e.stops.get(prev_floor)
                if door is not None and _in_car(
                    door, e.car_width_m, e.car_depth_m, pose, margin_m=0.5
                ):
                    elevator = e.id
        try:
            if self.building is None:
                raise FloorSwitchError("no building file: cannot carry the pose to another floor")
            new_pose, new_cov = carry_pose(
                pose,
                cov,
                prev_floor,
                self.floor_id,
                self.building,
                elevator,
                self.transforms or None,
            )
        except FloorSwitchError as exc:
            log.warning(
                "floor switch %s -> %s: %s; global localization", prev_floor, self.floor_id, exc
            )
            self.amcl.initialize_global()
            return "switched floor (global localization)"
        self.amcl.initialize(new_pose, new_cov)
        self.amcl.request_nomotion_update(self.cfg.floor_switch_updates)
        return f"switched floor {prev_floor} -> {self.floor_id}" + (
            f" by elevator {elevator}" if elevator else ""
        )

    def _initial_pose_for(self, floor_id: str) -> None:
        p = self.pending_initial
        if p is not None and p.floor_id in ("", floor_id):
            self._init_amcl(p)
            self.pending_initial = None
            return
        cfg = self.cfg
        if cfg.initial_location and cfg.initial_floor == floor_id and self.building is not None:
            locs = self.building.floor(floor_id).locations
            if cfg.initial_location not in locs:
                raise ValueError(
                    f"initial_location {cfg.initial_location!r} is not a location of floor "
                    f"{floor_id!r}"
                )
            x, y, yaw = locs[cfg.initial_location]
            self.amcl.initialize(
                (x, y, yaw),
                np.diag([cfg.initial_sigma_xy_m**2] * 2 + [cfg.initial_sigma_yaw_rad**2]),
            )

    def _init_amcl(self, p: PoseEstimate) -> None:
        cov = np.asarray(p.covariance, float).reshape(3, 3)
        if not np.any(cov):
            cov = np.diag(
                [self.cfg.initial_sigma_xy_m**2] * 2 + [self.cfg.initial_sigma_yaw_rad**2]
            )
        self.amcl.initialize(p.pose.as_tuple(), cov)
        if self._settle_updates:
            self.amcl.request_nomotion_update(self._settle_updates)
            self._settle_updates = 0

    def on_initial_pose(self, msg: PoseEstimate) -> str:
        if self.amcl.has_map and msg.floor_id in ("", self.floor_id):
            self._init_amcl(msg)
            self.driver.reset()
            self._refresh_waiting()
            return "initialized"
        self.pending_initial = msg
        return "pending (no map of that floor yet)"

    def on_scan(self, msg: LaserScan) -> bool:
        """Localize on the scan and feed the obstacle layers; True when AMCL updated."""
        self.stamps["scan"] = msg.header.stamp_ns
        if not self.localized or self.odom is None or len(msg.ranges) == 0:
            return False
        ranges = np.asarray(msg.ranges, float)
        angles = msg.angles()
        mount = msg.mount.as_tuple()
        try:
            updated = self.amcl.update(self.odom, ranges, angles, mount, msg.range_max or 30.0)
        except AmclError as exc:
            log.warning("scan not used: %s", exc)
            return False
        at = self._odom_at(msg.header.stamp_ns)
        self.guard.add_scan(at, ranges, angles, mount, msg.range_min, msg.header.stamp_ns)
        x, y, yaw = self.amcl.estimate()[0]
        c, s = math.cos(yaw), math.sin(yaw)
        sensor = (x + c * mount[0] - s * mount[1], y + s * mount[0] + c * mount[1], yaw + mount[2])
        rr = np.where(ranges < max(msg.range_min, 0.01), np.nan, ranges)
        self.maps.add_scan(sensor, rr, angles)
        return updated

    def on_door(self, msg: DoorState) -> None:
        if msg.floor_id and self.floor_id and msg.floor_id != self.floor_id:
            return
        if msg.state == "unknown" or not msg.elevator_id:
            # not in view, occluded, or the laser on the door line (mid-entry): keep what was last
            # seen; the lidar's obstacle layer still marks a door panel that closes meanwhile
            return
        is_open = msg.state == "open"
        self.door_open[msg.elevator_id] = is_open
        if self.maps is not None and self.maps.set_door_open(msg.elevator_id, is_open):
            self._last_plan_ns = 0  # replan through (or around) the door now

    def on_people(self, msg: PeopleTracks) -> None:
        self.stamps["people"] = msg.header.stamp_ns
        if msg.floor_id and msg.floor_id != self.floor_id:
            return
        people = np.array([[t.x, t.y, t.vx, t.vy] for t in msg.tracks], float).reshape(-1, 4)
        # everyone, riders included: the safety stop keeps off them
        self.bodies = people[:, :2].copy()
        self.riders = (
            riders_in_cars(self.maps.zones, self.bodies) if self.maps else np.zeros((0, 2))
        )
        g = self.goal if self.state in ("active", "recovering") else None
        if g is not None and g.mode == "enter_elevator" and self.maps is not None:
            # riders standing in the car being entered: the goal spot was chosen clear of them,
            # and their proxemic cost would keep the robot out of the car; the lidar still marks
            # their legs
            z = next((z for z in self.maps.zones if z.elevator_id == g.elevator_id), None)
            if z is not None:
                people = people[
                    [not point_in_convex(grow(z.car_polygon, 0.1), p[:2]) for p in people]
                ].reshape(-1, 4)
        self.people = people
        if self.maps is not None:
            self.maps.set_people(self.people)

    def set_transforms(self, transforms: dict) -> None:
        self.transforms = dict(transforms)

    # -- goals ------------------------------------------------------------------------------------
    def handle_goal(self, g: NavGoal, now_ns: int) -> NavGoalReply:
        if g.cancel:
            if self.state in ("active", "recovering") and (
                not g.goal_id or self.goal is None or g.goal_id == self.goal.goal_id
            ):
                self._finish("cancel", "canceled on request")
                return NavGoalReply(goal_id=g.goal_id, accepted=True, reason="canceled")
            return NavGoalReply(
                goal_id=g.goal_id, accepted=False, reason="no such active goal to cancel"
            )
        reason = goals.check_goal(self, g)
        if reason:
            return NavGoalReply(goal_id=g.goal_id, accepted=False, reason=reason)
        g = goals.normalise_goal(self, g)
        try:
            p = self._plan_to(g, now_ns)
        except PlanningError as exc:
            reason = str(exc)
            if self._relocalize_after_rejection(reason, now_ns):
                reason += "; relocalising (the pose estimate may be off)"
            return NavGoalReply(goal_id=g.goal_id, accepted=False, reason=reason)
        self.goal, self.plan, self.path_index = g, p, 0
        self.goal_length_m = max(p.length_m, 1e-6)
        self.reason, self.recovery_name = "", ""
        self.recovery.reset()
        self.driver.reset(new_goal=True)
        self.progress.reset(now_ns, self.pose()[:2])
        self.lease_renewed_ns = now_ns
        self.chart.start()
        return NavGoalReply(goal_id=g.goal_id, accepted=True, reason=f"path {p.length_m:.1f} m")

    def _plan_to(self, g: NavGoal, now_ns: int, within_cost: float | None = None) -> Plan:
        self._update_global(now_ns, force=True)
        t0 = time.perf_counter()
        p = self.planner.plan(
            self.maps.global_cm.master, self.pose()[:2], (g.x, g.y, g.yaw), within_cost=within_cost
        )
        self.plan_ms.append((time.perf_counter() - t0) * 1e3)
        self._last_plan_ns = now_ns
        return p

    def _finish(self, event: str, reason: str) -> None:
        self.chart.send(event)
        self.reason = reason
        self.recovery_name = ""
        self.driver.reset()

    def _refresh_waiting(self) -> None:
        if self.maps is None or not self.localized:
            self.reason = (
                "no map yet (waiting for the robot's map)"
                if self.maps is None
                else "map loaded, waiting for an initial pose"
            )
            if self.state in ("idle", "succeeded", "failed", "canceled", "waiting"):
                self.chart.wait()
        elif self.state == "waiting":
            self.chart.ready()
            self.reason = ""

    # -- the control cycle ------------------------------------------------------------------------
    def _update_global(self, now_ns: int, force: bool = False) -> None:
        if (
            force
            or (now_ns - self._last_global_ns) / 1e9 >= self.cfg.global_costmap.update_period_s
        ):
            self.maps.global_cm.update(self.pose())
            self._last_global_ns = now_ns

    def on_task_status(self, msg: TaskStatus, now_ns: int) -> None:
        """The planner's status names the nav goal it has out: that renews the goal's lease."""
        if self.goal is not None and msg.nav_goal_id == self.goal.goal_id:
            self.lease_renewed_ns = now_ns

    def _input_ages(self, now_ns: int) -> tuple[float | None, ...]:
        """Age [s] of the latest scan, odometry and people tracks (unstamped inputs count as
        fresh)."""
        return tuple(
            None if t is None else (max(0.0, (now_ns - t) / 1e9) if t else 0.0)
            for t in (self.stamps["scan"], self.stamps["odom"], self.stamps["people"])
        )

    def step(self, now_ns: int) -> StepResult:
        if self._last_step_ns and now_ns - self._last_step_ns > DEAF_GAP_NS:
            # nav did not step (starved, or its clock stood still): it heard nothing either, so
            # the planner's silence over that time says nothing about the planner
            self.lease_renewed_ns += now_ns - self._last_step_ns
        self._last_step_ns = now_ns
        self.driver.note_cycle(now_ns)
        self.limit = speed_limit(*self._input_ages(now_ns), self.cfg.freshness)
        if self._lease_expired(now_ns):
            return StepResult(phase="canceled")
        if self.maps is None or not self.localized:
            self._refresh_waiting()
            return StepResult(phase="waiting")
        pose = self.pose()
        z = self.maps.zone_of(pose[:2])
        self.maps.set_robot_car(z.elevator_id if z is not None else "")
        self.driver.in_car = z is not None
        self.driver.scan_points = self.guard.points(pose, self.amcl.estimate_odom)
        self.maps.local_cm.update(pose)
        self._update_global(now_ns)
        if self.state not in ("active", "recovering") or self.goal is None or self.plan is None:
            return StepResult(phase=self.state)
        field = distance_field(self.maps.local_cm.master)
        if self.limit.factor <= 0.0:  # driving blind: stand still, keep the goal, not stuck
            self.progress.reset(now_ns, pose[:2])
            return StepResult(phase="stale")
        if self.state == "recovering":
            running = self._recovery_step(now_ns, pose, field)
            if running is not None:
                return running
        changed = replanning.maybe_replan(self, now_ns, pose)
        if self.state != "active":
            return StepResult(phase=self.state)
        return self._drive(now_ns, pose, field, changed)

    def _lease_expired(self, now_ns: int) -> bool:
        """Cancels the goal when the task planner has not renewed its lease in time."""
        g = self.goal
        if (
            g is not None
            and g.lease_s > 0
            and self.state in ("active", "recovering")
            and (now_ns - self.lease_renewed_ns) / 1e9 > g.lease_s
        ):
            self._finish(
                "cancel",
                f"{LEASE_EXPIRED}: no word of goal {g.goal_id} from the task planner "
                f"for {g.lease_s:g} s",
            )
            return True
        return False

    def _recovery_step(self, now_ns: int, pose, field) -> StepResult | None:
        """One cycle of the running recovery behaviour; None once it has ended and the goal is
        active again."""
        v, w, done = self.recovery.step(
            now_ns, pose, clearance(field, pose, self.cfg.robot_radius_m)
        )
        v, w = v * self.limit.factor, w * self.limit.factor
        if not done and v < 0.0 and self.driver.in_car:
            # riders stand behind a robot in a car, out of the lidar's view: no backing up there
            self.recovery.current, done = None, True
        if not done and not self.driver.safe(
            pose, v, w, field, bodies=self.bodies, riders=self.riders, v_now=self.vel[0]
        ):
            # the footprint would hit something: end this behaviour
            self.recovery.current, done = None, True
        if not done:
            return StepResult(v, w, f"recovery:{self.recovery_name}")
        if self.recovery_name == "relocalize":
            self.maps.clear()  # what the lidar marked from the wrong pose is in the wrong place
        self.chart.resume()
        self.recovery_name = ""
        self.progress.reset(now_ns, pose[:2])
        self._last_plan_ns = 0
        return None

    def _drive(self, now_ns: int, pose, field, changed: bool) -> StepResult:
        """The controller's command along the plan, and what follows from it: success, the
        progress monitor, a new route for a band that stays blocked, recovery."""
        poses = self.plan.poses
        self.path_index = nearest_index(poses, pose, self.path_index)
        g = self.goal
        c = self.cfg.controller
        geometry_factor = goals.speed_factor(self, pose)
        cmd = self.driver.command(
            pose,
            self.vel,
            poses,
            self.path_index,
            (g.x, g.y, g.yaw),
            g.tolerance_m,
            g.yaw_tolerance_rad,
            field,
            self.people,
            geometry_factor * self.limit.factor,
            1.0 / self.cfg.controller.control_rate_hz,
            bodies=self.bodies,
            riders=self.riders,
            turn_factor=max(geometry_factor, c.turn_in_place_factor) * self.limit.factor,
        )
        if cmd.done:
            self._finish("succeed", "goal reached")
            return StepResult(phase="succeeded", path_changed=changed)
        if cmd.phase in ("align", "rotate"):
            self.progress.reset(now_ns, pose[:2])
        if self.driver.infeasible >= self.cfg.controller.teb_fail_limit:
            # the band stays blocked: plan a new route now, and re-seed the band on it
            self.driver.reset()
            self._last_plan_ns = 0
        if self.progress.stuck(now_ns, pose[:2]):
            return self._begin_recovery(
                now_ns,
                pose,
                f"no progress for {self.cfg.recovery.stuck_timeout_s:.0f} s ({cmd.phase})",
            )
        return StepResult(cmd.v_mps, cmd.w_rps, cmd.phase, changed, cmd.teb_ms)

    def _begin_recovery(self, now_ns: int, pose, why: str) -> StepResult:
        self.driver.reset()
        if self.recovery.exhausted:
            self._finish("fail", f"stuck after every recovery ({why})")
            return StepResult(phase="failed")
        name = self.recovery.begin(now_ns, pose)
        if name == "clear_costmaps":
            self.maps.clear()
        elif name == "relocalize":
            self._relocalize()
        if self.state == "active":
            self.chart.stuck()
        self.recovery_name = name
        self.progress.reset(now_ns, pose[:2])
        self._plan_failures = 0
        log.info("recovery %s (%s)", name, why)
        return StepResult(phase=f"recovery:{name}")

    # -- outputs ----------------------------------------------------------------------------------
    def status(self) -> NavStatus:
        g = self.goal
        progress, remaining = 0.0, 0.0
        if self.plan is not None and len(self.plan.poses) > 1:
            s = along_path(self.plan.poses)
            remaining = float(s[-1] - s[min(self.path_index, len(s) - 1)])
            progress = float(np.clip(1.0 - remaining / self.goal_length_m, 0.0, 1.0))
        if self.state == "succeeded":
            progress, remaining = 1.0, 0.0
        return NavStatus(
            goal_id=g.goal_id if g else "",
            state=self.state if self.state != "recovering" else "active",
            reason=self.reason,
            progress=progress,
            distance_remaining_m=remaining,
            recovery=self.recovery_name,
        )

    def pose_estimate(self) -> PoseEstimate | None:
        if not self.localized:
            return None
        (x, y, yaw), cov, n, conv = self.amcl.estimate()
        return PoseEstimate(
            floor_id=self.floor_id,
            pose=Pose2D(x, y, yaw),
            covariance=[float(v) for v in np.ravel(cov)],
            particles=n,
            converged=conv,
        )

    def cost_at(self, xy) -> int:
        return int(self.maps.global_cm.master.cost_at(np.asarray(xy, float)))

    def lethal_at(self, xy) -> bool:
        return self.cost_at(xy) >= LETHAL


def _in_car(door, width_m: float, depth_m: float, pose, margin_m: float = 0.0) -> bool:
    from services.nav.costmaps import grow, point_in_convex

    return point_in_convex(grow(door.car_polygon(width_m, depth_m), margin_m), pose[:2])
