"""The simulated robot base: differential drive with velocity and acceleration limits and a
rectangular footprint; a step that would overlap a wall, a door, a car wall, a person or another
robot is refused, the robot stops, and the contact is recorded (once per contact). A person
who stepped into a standing robot does not hold it: a step that takes the footprint no closer to
any body it overlaps is free (moving off them), only one that presses in is a contact.

Kinematics: the unicycle model integrated exactly over a step (arc of radius v/w; Siegwart,
Nourbakhsh, Scaramuzza, "Introduction to Autonomous Mobile Robots", sec. 3.2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from services.hw_bridge.core_sim_floor import FloorSim
from services.hw_bridge.sim_config import RobotSim
from shared.msgs.sim import Collision


def integrate_unicycle(
    x: float, y: float, yaw: float, v: float, w: float, dt_s: float
) -> tuple[float, float, float]:
    """Exact pose after moving at (v, w) for dt_s."""
    if abs(w) < 1e-9:
        return x + v * dt_s * math.cos(yaw), y + v * dt_s * math.sin(yaw), yaw
    r = v / w
    yaw2 = yaw + w * dt_s
    return (
        x + r * (math.sin(yaw2) - math.sin(yaw)),
        y - r * (math.cos(yaw2) - math.cos(yaw)),
        math.atan2(math.sin(yaw2), math.cos(yaw2)),
    )


def limit(cmd: float, current: float, max_abs: float, max_rate: float, dt_s: float) -> float:
    target = max(-max_abs, min(max_abs, cmd))
    step = max(-max_rate * dt_s, min(max_rate * dt_s, target - current))
    return current + step


@dataclass
class RobotState:
    id: str
    params: RobotSim
    floor_id: str  # the floor whose frame the pose is in (kept while riding)
    x: float
    y: float
    yaw: float
    v: float = 0.0
    w: float = 0.0
    cmd_v: float = 0.0
    cmd_w: float = 0.0
    in_elevator: str = ""
    riding: bool = False  # inside a car that is away from floor_id (truth floor is "")
    contact: str = ""  # what the robot touches now ("" = nothing)
    collisions: list[Collision] = field(default_factory=list)
    collision_count: int = 0
    _outline: np.ndarray | None = None

    def outline(self) -> np.ndarray:
        """(K, 2) points on the footprint's edge and inside it, base frame, every ~5 cm."""
        if self._outline is None:
            hl, hw = self.params.length_m / 2, self.params.width_m / 2
            xs = np.linspace(-hl, hl, max(2, int(self.params.length_m / 0.05) + 1))
            ys = np.linspace(-hw, hw, max(2, int(self.params.width_m / 0.05) + 1))
            pts = [
                np.stack([xs, np.full_like(xs, -hw)], 1),
                np.stack([xs, np.full_like(xs, hw)], 1),
                np.stack([np.full_like(ys, -hl), ys], 1),
                np.stack([np.full_like(ys, hl), ys], 1),
            ]
            self._outline = np.vstack(pts)
        return self._outline

    def footprint_radius(self) -> float:
        return math.hypot(self.params.length_m, self.params.width_m) / 2


def footprint_hits(
    robot: RobotState,
    pose: tuple[float, float, float],
    floor: FloorSim,
    segments: np.ndarray,
    bodies: np.ndarray,
    body_radii: np.ndarray,
    body_names: list[str],
) -> str:
    """What the footprint at ``pose`` would touch: "wall", "door", "car_wall", a body name,
    or ""."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    o = robot.outline()
    pts = np.stack([x + c * o[:, 0] - s * o[:, 1], y + s * o[:, 0] + c * o[:, 1]], 1)
    hit = floor.is_blocked(pts)
    if hit.any():
        h, w = floor.blocked.shape
        q = pts[hit][0]
        cc = int((q[0] - floor.origin_xy[0]) / floor.resolution_m)
        rr = int((q[1] - floor.origin_xy[1]) / floor.resolution_m)
        return "car_wall" if 0 <= rr < h and 0 <= cc < w and floor.car_mask[rr, cc] else "wall"
    hl, hw = robot.params.length_m / 2, robot.params.width_m / 2
    if len(segments):
        # sample each door segment every 2 cm and test the points against the rectangle
        a, b = segments[:, 0], segments[:, 1]
        k = np.linspace(0, 1, 40)[None, :, None]
        sp = (a[:, None, :] + (b - a)[:, None, :] * k).reshape(-1, 2)
        lx = c * (sp[:, 0] - x) + s * (sp[:, 1] - y)
        ly = -s * (sp[:, 0] - x) + c * (sp[:, 1] - y)
        if np.any((np.abs(lx) < hl) & (np.abs(ly) < hw)):
            return "door"
    if len(bodies):
        inside = body_gaps(robot, pose, bodies) < body_radii
        if inside.any():
            return body_names[int(np.flatnonzero(inside)[0])]
    return ""


def rect_distance(
    px: np.ndarray, py: np.ndarray, pose: tuple[float, float, float], hl: float, hw: float
) -> np.ndarray:
    """Distance from points (``px``, ``py``) to a rectangle of half sizes ``hl`` x ``hw`` at
    ``pose`` (x, y, yaw); 0 inside."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    lx = c * (px - x) + s * (py - y)
    ly = -s * (px - x) + c * (py - y)
    return np.hypot(np.maximum(np.abs(lx) - hl, 0.0), np.maximum(np.abs(ly) - hw, 0.0))


def body_gaps(
    robot: RobotState, pose: tuple[float, float, float], bodies: np.ndarray
) -> np.ndarray:
    """Distance from each body's centre ((N, 2)) to the footprint rectangle at ``pose``."""
    p = robot.params
    return rect_distance(bodies[:, 0], bodies[:, 1], pose, p.length_m / 2, p.width_m / 2)


def _eases_off(
    robot: RobotState, new: tuple[float, float, float], bodies: np.ndarray, body_radii: np.ndarray
) -> bool:
    """Every body the footprint at ``new`` overlaps, it overlaps now at least as deeply."""
    after = body_gaps(robot, new, bodies)
    over = after < body_radii
    before = body_gaps(robot, (robot.x, robot.y, robot.yaw), bodies[over])
    return bool(np.all(after[over] >= before - 1e-9))


def step_robot(
    robot: RobotState,
    floor: FloorSim,
    segments: np.ndarray,
    bodies: np.ndarray,
    body_radii: np.ndarray,
    body_names: list[str],
    dt_s: float,
    stamp_ns: int,
    max_kept: int = 50,
) -> None:
    """Advance the base by ``dt_s`` under its command, refusing colliding steps (in place)."""
    p = robot.params
    robot.v = limit(robot.cmd_v, robot.v, p.max_linear_mps, p.max_linear_accel_mps2, dt_s)
    robot.w = limit(robot.cmd_w, robot.w, p.max_angular_rps, p.max_angular_accel_rps2, dt_s)
    if robot.v == 0.0 and robot.w == 0.0:
        robot.contact = ""
        return
    new = integrate_unicycle(robot.x, robot.y, robot.yaw, robot.v, robot.w, dt_s)
    what = footprint_hits(robot, new, floor, segments, bodies, body_radii, body_names)
    if what in body_names and _eases_off(robot, new, bodies, body_radii):
        what = ""  # walls and doors are tested first: only bodies overlap, and none deeper
    if what:
        if what != robot.contact:  # a new contact
            robot.collisions.append(Collision(stamp_ns, floor.id, new[0], new[1], what))
            robot.collision_count += 1
            del robot.collisions[:-max_kept]
        robot.contact = what
        robot.v = robot.w = 0.0
        return
    robot.contact = ""
    robot.x, robot.y, robot.yaw = new
