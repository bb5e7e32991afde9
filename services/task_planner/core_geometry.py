"""Where the robot waits, stands in the car and leaves it, from the building's door lines."""

from __future__ import annotations

import math

import numpy as np

from shared.building import Building, Door, Elevator


def front_pose(
    building: Building, elevator: Elevator, floor_id: str, distance_m: float
) -> tuple[float, float, float]:
    """Waiting pose in the hallway facing the door: the position of the floor's
    ``elevator_<id>_front`` location if the building names one, else ``distance_m`` in front of
    the door centre. The heading always faces the door, whatever the location's yaw says: the
    door monitor needs the door in the lidar's view."""
    door = elevator.stops[floor_id]
    nx, ny = door.inward_normal
    cx, cy = door.center
    locs = building.floor(floor_id).locations
    for name in (f"elevator_{elevator.id}_front", f"elevator:{elevator.id}:front"):
        if name in locs:
            x, y, _ = locs[name]
            return (x, y, math.atan2(cy - y, cx - x))
    return (cx - nx * distance_m, cy - ny * distance_m, math.atan2(ny, nx))


def waiting_pose(
    building: Building,
    elevator: Elevator,
    floor_id: str,
    distance_m: float,
    side_m: float,
    clearance_m: float = 0.5,
    toward_others: bool = False,
) -> tuple[float, float, float]:
    """Where to wait for the car: the front pose moved ``side_m`` along the door, off the path of
    people walking out of the car, on a side where the map leaves the robot room (the side
    farther from the floor's other elevator doors first; nearer them with ``toward_others``, where
    the lidar sees their doors too), facing the door centre; the front pose itself if neither
    side has room or ``side_m`` is 0."""
    x, y, yaw = front_pose(building, elevator, floor_id, distance_m)
    if side_m <= 0:
        return (x, y, yaw)
    door = elevator.stops[floor_id]
    (ax, ay), (cx, cy) = door.along, door.center
    others = [
        e.stops[floor_id].center
        for e in building.elevators.values()
        if e.id != elevator.id and floor_id in e.stops
    ]
    sign = 1.0 if toward_others else -1.0
    sides = sorted(
        (side_m, -side_m),
        key=lambda s: (
            sign
            * min((math.hypot(x + ax * s - ox, y + ay * s - oy) for ox, oy in others), default=0.0)
        ),
    )
    fmap = building.load_map(floor_id)
    for s in sides:
        px, py = x + ax * s, y + ay * s
        if _room_at(fmap, px, py, clearance_m):
            return (px, py, math.atan2(cy - py, cx - px))
    return (x, y, yaw)


def exit_poses(
    building: Building,
    elevator: Elevator,
    floor_id: str,
    distance_m: float,
    side_m: float,
    clearance_m: float = 0.5,
) -> list[tuple[float, float, float]]:
    """Where to drive out of the car to, in order of preference: the front pose (at least
    ``distance_m`` out, where the robot can turn round even with the door shut behind it: a named
    front location may lie closer), then ``side_m`` along the door on each side where the map
    leaves room (people waiting for the car may stand in front of the door). Each faces the door."""
    x, y, yaw = front_pose(building, elevator, floor_id, distance_m)
    door = elevator.stops[floor_id]
    (ax, ay), (nx, ny), (cx, cy) = door.along, door.inward_normal, door.center
    fmap = building.load_map(floor_id)
    short = distance_m + signed_door_distance(door, x, y)  # (negative: in front of the door line)
    if short > 0 and _room_at(fmap, x - nx * short, y - ny * short, clearance_m):
        x, y = x - nx * short, y - ny * short
        yaw = math.atan2(cy - y, cx - x)
    poses = [(x, y, yaw)]
    for s in (side_m, -side_m):
        px, py = x + ax * s, y + ay * s
        if side_m > 0 and _room_at(fmap, px, py, clearance_m):
            poses.append((px, py, math.atan2(cy - py, cx - px)))
    return poses


def _room_at(fmap, x: float, y: float, clearance_m: float) -> bool:
    """The map is known and free within ``clearance_m`` of (x, y)."""
    return all(
        0 <= fmap.value_at(x + r * math.cos(a), y + r * math.sin(a)) < 50
        for r in (0.0, clearance_m / 2, clearance_m)
        for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)
    )


def car_pose(elevator: Elevator, floor_id: str, depth_share: float) -> tuple[float, float, float]:
    """Riding pose inside the car, facing the door (so the robot can leave forwards)."""
    door = elevator.stops[floor_id]
    nx, ny = door.inward_normal
    cx, cy = door.center
    d = elevator.car_depth_m * depth_share
    return (cx + nx * d, cy + ny * d, math.atan2(-ny, -nx))


def car_spots(
    elevator: Elevator,
    floor_id: str,
    depth_share: float,
    robot_width_m: float,
    robot_length_m: float | None = None,
    margin_m: float = 0.05,
    min_depth_m: float = 0.5,
    front_wall_m: float = 0.15,
) -> list[tuple[float, float, float]]:
    """Riding poses to choose from, all facing the door: the car pose (``depth_share`` of the
    depth, on the centre line) first, then the centre line and both sides at the front, middle
    and back of the car, as far over as the robot can still turn in place there (its
    circumscribed radius clear of the walls, the car's front wall ``front_wall_m`` deep beside the
    door included) and at least ``min_depth_m`` past the door line."""
    door = elevator.stops[floor_id]
    x0, y0, yaw = car_pose(elevator, floor_id, depth_share)
    (ax, ay), (nx, ny), (cx, cy) = door.along, door.inward_normal, door.center
    turn_r = (
        math.hypot(robot_width_m, robot_length_m if robot_length_m is not None else robot_width_m)
        / 2
        + margin_m
    )
    side = max(elevator.car_width_m / 2 - turn_r, 0.0)
    lo, hi = max(min_depth_m, turn_r + front_wall_m), elevator.car_depth_m - turn_r
    depths = (
        sorted({round(v, 3) for v in (lo, (lo + hi) / 2, hi)})
        if hi > lo
        else [elevator.car_depth_m * depth_share]
    )
    spots = [(x0, y0, yaw)]
    for d in depths:
        for lat in (0.0, side, -side) if side > 0.05 else (0.0,):
            spots.append((cx + nx * d + ax * lat, cy + ny * d + ay * lat, yaw))
    return spots


def choose_spot(
    spots: list[tuple[float, float, float]],
    people_xy: list[tuple[float, float]],
    clearance_m: float,
    exclude: list[tuple[float, float, float]] = (),
) -> tuple[float, float, float] | None:
    """The spot nearest the first one (the usual car pose) that is at least ``clearance_m`` from
    every person and not excluded (nav found no way to it); None if there is none."""
    home = spots[0]
    for s in sorted(spots, key=lambda s: math.hypot(s[0] - home[0], s[1] - home[1])):
        if s in exclude:
            continue
        if all(math.hypot(s[0] - px, s[1] - py) >= clearance_m for px, py in people_xy):
            return s
    return None


def _segment_distance(
    p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]
) -> float:
    (px, py), (ax, ay), (bx, by) = p, a, b
    dx, dy = bx - ax, by - ay
    t = max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / max(dx * dx + dy * dy, 1e-12)))
    return math.hypot(px - (ax + t * dx), py - (ay + t * dy))


def room_spot(
    spots: list[tuple[float, float, float]],
    robot_xy: tuple[float, float],
    door: Door,
    behind_xy: list[tuple[float, float]],
    riders_xy: list[tuple[float, float]],
    clearance_m: float,
    gain_m: float = 0.2,
) -> tuple[float, float, float] | None:
    """Where to stand so that the riders behind the robot can walk out: the spot farthest from
    their straight ways to the door centre, ``clearance_m`` from every rider, and ``gain_m``
    farther from those ways than the robot is now; None when no spot does better."""
    if not behind_xy:
        return None

    def lane_clearance(x: float, y: float) -> float:
        return min(_segment_distance((x, y), b, door.center) for b in behind_xy)

    now = lane_clearance(*robot_xy)
    best, best_score = None, now + gain_m
    for s in spots:
        if not all(math.hypot(s[0] - px, s[1] - py) >= clearance_m for px, py in riders_xy):
            continue
        score = lane_clearance(s[0], s[1])
        if score > best_score:
            best, best_score = s, score
    return best


def signed_door_distance(door: Door, x: float, y: float) -> float:
    """Distance of a point beyond the door line (into the car) [m]; negative on the hallway side."""
    nx, ny = door.inward_normal
    return (x - door.center[0]) * nx + (y - door.center[1]) * ny


def along_door(door: Door, x: float, y: float) -> float:
    """Offset of a point along the door line from its centre [m] (left negative)."""
    ax, ay = door.along
    return (x - door.center[0]) * ax + (y - door.center[1]) * ay


def in_car(elevator: Elevator, floor_id: str, x: float, y: float) -> bool:
    """Whether a point lies inside the car (past the door line, within its width and depth)."""
    door = elevator.stops[floor_id]
    return (
        0.0 < signed_door_distance(door, x, y) < elevator.car_depth_m
        and abs(along_door(door, x, y)) < elevator.car_width_m / 2
    )


def on_door_line(door: Door, x: float, y: float, half_length_m: float) -> bool:
    """Whether a robot of half length ``half_length_m`` at (x, y) straddles the door line."""
    return (
        abs(signed_door_distance(door, x, y)) < half_length_m
        and abs(along_door(door, x, y)) < door.width_m / 2 + half_length_m
    )


def lobby_cars(
    building: Building, elevator: Elevator, from_floor: str, to_floor: str, radius_m: float
) -> list[Elevator]:
    """The cars serving both floors whose door on ``from_floor`` is within ``radius_m`` of
    ``elevator``'s (itself included), in id order: the cars a person in that lobby could take."""
    cx, cy = elevator.stops[from_floor].center
    return sorted(
        (
            e
            for e in building.elevators_serving(from_floor, to_floor)
            if math.dist(e.stops[from_floor].center, (cx, cy)) <= radius_m
        ),
        key=lambda e: e.id,
    )


def choose_elevator(
    building: Building,
    from_floor: str,
    to_floor: str,
    x: float,
    y: float,
    claimed: set[str] = frozenset(),
) -> Elevator | None:
    """Nearest elevator (straight line to its door on this floor) serving both floors;
    cars claimed by other robots count as 15 m farther, so a fleet spreads over the cars."""
    best, best_d = None, math.inf
    for e in building.elevators_serving(from_floor, to_floor):
        cx, cy = e.stops[from_floor].center
        d = math.hypot(cx - x, cy - y) + (15.0 if e.id in claimed else 0.0)
        if d < best_d:
            best, best_d = e, d
    return best
