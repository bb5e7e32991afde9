"""Elevator-car occupancy from tracks: what the robot needs to decide whether to board.

When the robot looks into an open car, the car interior is the polygon of
``Door.car_polygon(car_width_m, car_depth_m)`` in the floor's map frame. From the confirmed
tracks (and optionally the lidar points that fall inside the car, for carts and luggage):

- ``people_in_car``: tracks inside the polygon;
- ``free_area_m2``: car floor not within ``person_radius_m`` of a person or ``obstacle_radius_m``
  of a lidar point (sampled on a ``cell_m`` grid over the polygon);
- ``doorway_blocked``: a person in the doorway strip (``doorway_depth_m`` either side of the
  door line, across the door's width);
- ``someone_exiting``: a person in the car or doorway moving out (velocity along the outward
  normal above ``exit_speed_mps``).

The car is "observed" when its door is open and the door centre is within ``max_view_m`` of the
robot and within ``view_half_angle_rad`` of its heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shared.msgs import CarOccupancy, Track


@dataclass(frozen=True)
class CarParams:
    person_radius_m: float = 0.3
    obstacle_radius_m: float = 0.1
    cell_m: float = 0.05
    doorway_depth_m: float = 0.35
    exit_speed_mps: float = 0.25
    max_view_m: float = 6.0
    view_half_angle_rad: float = 1.0


def points_in_polygon(pts: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule, vectorised over points; ``poly`` (K, 2) in order."""
    pts = np.asarray(pts, float).reshape(-1, 2)
    x, y = pts[:, 0:1], pts[:, 1:2]
    x0, y0 = poly[:, 0][None], poly[:, 1][None]
    x1, y1 = np.roll(poly[:, 0], -1)[None], np.roll(poly[:, 1], -1)[None]
    cond = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return np.count_nonzero(cond & (x < xi), axis=1) % 2 == 1


def car_in_view(
    robot_xy_yaw: tuple[float, float, float], door_center: tuple[float, float], p: CarParams
) -> bool:
    x, y, yaw = robot_xy_yaw
    dx, dy = door_center[0] - x, door_center[1] - y
    if math.hypot(dx, dy) > p.max_view_m:
        return False
    bearing = math.atan2(dy, dx) - yaw
    return abs((bearing + math.pi) % (2 * math.pi) - math.pi) <= p.view_half_angle_rad


def car_occupancy(
    elevator_id: str,
    tracks: list[Track],
    polygon: np.ndarray,
    door_left: tuple[float, float],
    door_right: tuple[float, float],
    p: CarParams,
    obstacles_xy: np.ndarray | None = None,
) -> CarOccupancy:
    """The occupancy summary of an open car (``observed=True``); see the module docstring."""
    poly = np.asarray(polygon, float)
    lx, ly = door_left
    rx, ry = door_right
    w = math.hypot(rx - lx, ry - ly)
    ax, ay = (rx - lx) / w, (ry - ly) / w
    nx, ny = -ay, ax  # into the car
    cx, cy = (lx + rx) / 2, (ly + ry) / 2
    txy = np.array([[t.x, t.y] for t in tracks]).reshape(-1, 2)
    tv = np.array([[t.vx, t.vy] for t in tracks]).reshape(-1, 2)
    inside = points_in_polygon(txy, poly) if len(txy) else np.zeros(0, bool)
    rel = txy - [cx, cy]
    along = rel @ [ax, ay]
    depth = rel @ [nx, ny]
    in_door = (np.abs(along) <= w / 2) & (np.abs(depth) <= p.doorway_depth_m)
    outward = -(tv @ [nx, ny])
    exiting = (inside | in_door) & (outward > p.exit_speed_mps)
    # Free area: sample the car floor on a grid.
    lo, hi = poly.min(0), poly.max(0)
    gx, gy = np.meshgrid(
        np.arange(lo[0] + p.cell_m / 2, hi[0], p.cell_m),
        np.arange(lo[1] + p.cell_m / 2, hi[1], p.cell_m),
    )
    cells = np.stack([gx.ravel(), gy.ravel()], 1)
    cells = cells[points_in_polygon(cells, poly)]
    taken = np.zeros(len(cells), bool)
    for px, py in txy[inside | in_door]:
        taken |= np.hypot(cells[:, 0] - px, cells[:, 1] - py) <= p.person_radius_m
    if obstacles_xy is not None and len(obstacles_xy):
        obs = np.asarray(obstacles_xy, float).reshape(-1, 2)
        # Only points well inside: the car's own walls lie on the polygon's edges.
        car_w = float(np.linalg.norm(poly[1] - poly[0]))
        car_d = float(np.linalg.norm(poly[2] - poly[1]))
        o_rel = obs - [cx, cy]
        oa, od = o_rel @ [ax, ay], o_rel @ [nx, ny]
        m = p.obstacle_radius_m
        obs = obs[(np.abs(oa) < car_w / 2 - m) & (od > m) & (od < car_d - m)]
        for px, py in obs:
            taken |= np.hypot(cells[:, 0] - px, cells[:, 1] - py) <= p.obstacle_radius_m
    free = float(np.count_nonzero(~taken)) * p.cell_m**2
    return CarOccupancy(
        elevator_id=elevator_id,
        people_in_car=int(np.count_nonzero(inside)),
        free_area_m2=round(free, 3),
        doorway_blocked=bool(np.any(in_door)),
        someone_exiting=bool(np.any(exiting)),
        observed=True,
    )
