"""Nav in the loop with the in-process simulator (``services.hw_bridge.core_world.World``), on a
simulated clock and without processes: the bench and the drive tests use it.

Perception the nav service would get from other services is taken from the simulator's truth
the way those services report it: the floor's map (map_mux), the door of each car at the
robot's floor (elevator_monitor: open when ``door_opening`` > 0.9), and tracked people within
``people_range_m`` (people_tracker). Scans and odometry come from the simulated sensors.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from services.hw_bridge.core_world import World
from services.nav.config import NavConfig
from services.nav.navigator import Navigator
from shared.geometry import wrap_angle
from shared.msgs import DoorState, NavGoal, OccupancyGrid, PeopleTracks, PoseEstimate, Track
from shared.msgs.base import Pose2D


@dataclass
class DriveStats:
    pose_err_m: list[float] = field(default_factory=list)
    yaw_err_rad: list[float] = field(default_factory=list)
    teb_ms: list[float] = field(default_factory=list)
    step_ms: list[float] = field(default_factory=list)
    nav_cpu_s: float = 0.0
    driven_sim_s: float = 0.0


def grid_message(world: World, floor_id: str, version: int = 1) -> OccupancyGrid:
    m = world.building.load_map(floor_id)
    return OccupancyGrid(
        building=world.building.name,
        floor_id=floor_id,
        resolution_m=m.resolution_m,
        origin=Pose2D(*m.origin),
        data=m.grid,
        version=version,
    )


class NavSim:
    """One robot's nav controller driving the simulated robot ``robot``."""

    def __init__(
        self,
        world: World,
        cfg: NavConfig,
        robot: str = "r1",
        seed: int = 0,
        people_range_m: float = 8.0,
    ) -> None:
        self.world, self.cfg, self.robot = world, cfg, robot
        self.ctrl = Navigator(cfg, world.building, np.random.default_rng(seed))
        self.people_range_m = people_range_m
        self.stats = DriveStats()
        self._floor = ""

    def truth(self) -> tuple[str, tuple[float, float, float]]:
        t = self.world.truth_robot(self.robot)
        return t.floor_id, t.pose.as_tuple()

    def start(self, sigma_xy_m: float = 0.1, sigma_yaw_rad: float = 0.05) -> None:
        """Load the robot's floor's map and start AMCL at its true pose (as the sim start
        location)."""
        floor, pose = self.truth()
        self.ctrl.on_odom(self.world.odometry(self.robot))
        self.ctrl.on_initial_pose(
            PoseEstimate(
                floor_id=floor,
                pose=Pose2D(*pose),
                covariance=list(np.diag([sigma_xy_m**2] * 2 + [sigma_yaw_rad**2]).ravel()),
            )
        )
        self.ctrl.on_map(grid_message(self.world, floor))
        self._floor = floor

    def _perceive(self) -> None:
        w, floor = self.world, self.ctrl.floor_id
        _, (x, y, _) = self.truth()
        for eid, e in w.building.elevators.items():
            if floor in e.stops:
                et = w.truth_elevator(eid)
                at = et.floor_id == floor and not et.moving
                self.ctrl.on_door(
                    DoorState(
                        elevator_id=eid,
                        floor_id=floor,
                        state="open" if at and et.door_opening > 0.9 else "closed",
                    )
                )
        tracks = [
            Track(id=p.id, x=p.x, y=p.y, vx=p.vx, vy=p.vy, confidence=1.0)
            for p in w.truth_people().people
            if p.floor_id == floor and math.hypot(p.x - x, p.y - y) <= self.people_range_m
        ]
        self.ctrl.on_people(PeopleTracks(floor_id=floor, tracks=tracks))

    def run_for(self, duration_s: float, until_done: bool = True, measure: bool = True) -> str:
        """Run world and nav for ``duration_s`` of sim time (control at the config's rate); returns
        the final state."""
        w = self.world
        period = 1.0 / self.cfg.controller.control_rate_hz
        phys = w.cfg.physics_dt_s
        n_phys = max(int(round(period / phys)), 1)
        t_end = w.t_s + duration_s
        while w.t_s < t_end:
            for _ in range(n_phys):
                w.step(phys)
            c0, t0 = time.process_time(), time.perf_counter()
            self.ctrl.on_odom(w.odometry(self.robot))
            self._perceive()
            self.ctrl.on_scan(w.scan(self.robot))
            res = self.ctrl.step(w.stamp_ns)
            w.set_cmd_vel(self.robot, res.v_mps, res.w_rps)
            active = self.ctrl.state in ("active", "recovering")
            if measure and active:
                self.stats.nav_cpu_s += time.process_time() - c0
                self.stats.step_ms.append((time.perf_counter() - t0) * 1e3)
                self.stats.driven_sim_s += period
                if res.teb_ms:
                    self.stats.teb_ms.append(res.teb_ms)
                floor, truth = self.truth()
                est = self.ctrl.pose()
                if est is not None and floor == self.ctrl.floor_id:
                    self.stats.pose_err_m.append(math.hypot(est[0] - truth[0], est[1] - truth[1]))
                    self.stats.yaw_err_rad.append(abs(float(wrap_angle(est[2] - truth[2]))))
            if until_done and not active:
                break
        return self.ctrl.state

    def goto(
        self,
        x: float,
        y: float,
        yaw: float,
        timeout_s: float,
        goal_id: str = "g",
        mode: str = "normal",
        tolerance_m: float = 0.25,
    ):
        """Send a goal and drive until it ends or ``timeout_s``; returns (reply, final state,
        reason)."""
        reply = self.ctrl.handle_goal(
            NavGoal(
                goal_id=goal_id,
                floor_id=self.ctrl.floor_id,
                x=x,
                y=y,
                yaw=yaw,
                tolerance_m=tolerance_m,
                mode=mode,
            ),
            self.world.stamp_ns,
        )
        if not reply.accepted:
            return reply, "rejected", reply.reason
        state = self.run_for(timeout_s)
        self.world.set_cmd_vel(self.robot, 0.0, 0.0)
        if state in ("active", "recovering"):
            self.ctrl.handle_goal(NavGoal(goal_id=goal_id, cancel=True), self.world.stamp_ns)
            return reply, "timeout", f"not reached within {timeout_s:.0f} s"
        return reply, state, self.ctrl.reason

    def collisions(self) -> int:
        return int(self.world.truth_robot(self.robot).collision_count)
