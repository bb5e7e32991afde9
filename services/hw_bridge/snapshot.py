"""Top-down pictures of a floor (``liftnav sim snapshot``).

``draw_floor`` is the reusable drawing: the occupancy grid (unknown grey, free white, walls
black), elevator cars (blue, with the door drawn by its open fraction and a label with the car's
floor, height and motion), lidar rays from the robot, the robot's trajectory and footprint,
people (red) and people tracks (coloured polylines). The demo uses it for one PNG per visited
floor. ``snapshot`` runs the simulator (``core_world.World``) for a few simulated seconds and
draws one floor of it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from shared.building import FloorMap

_TRACK_COLOURS = (
    (230, 120, 0),
    (0, 150, 60),
    (160, 0, 200),
    (0, 120, 220),
    (200, 0, 90),
    (120, 90, 0),
)


@dataclass(frozen=True)
class ElevatorView:
    """What the picture shows of one elevator at this floor (floor frame)."""

    id: str
    door_left: tuple[float, float]
    door_right: tuple[float, float]
    car_polygon: np.ndarray  # (4, 2) car interior
    door_opening: float = 0.0  # 0 closed .. 1 open
    car_here: bool = True  # the car stands at this floor
    label: str = ""


def _base_image(fmap: FloorMap, car_mask: np.ndarray | None) -> np.ndarray:
    g = fmap.grid
    img = np.full(g.shape + (3,), 190, np.uint8)
    img[(g >= 0) & (g < 20)] = 255
    img[(g >= 20) & (g < 65)] = 150
    img[g >= 65] = 25
    if car_mask is not None and car_mask.shape == g.shape:
        img[car_mask & (g < 65)] = (205, 225, 250)
    return np.flipud(img)  # row 0 at the top for the picture


def draw_floor(
    fmap: FloorMap,
    robot_poses: Sequence[Sequence[float]] = (),
    people_xy: Sequence[Sequence[float]] = (),
    rays: tuple[Sequence[float], np.ndarray] | None = None,
    elevators: Sequence[ElevatorView] = (),
    tracks: Mapping[int, np.ndarray] | None = None,
    car_mask: np.ndarray | None = None,
    robot_radius_m: float = 0.35,
    scale: float | None = None,
    title: str = "",
    crop: bool = True,
) -> Image.Image:
    """Draw a floor top-down. ``robot_poses``: (x, y, yaw) trajectory, the last is the robot now;
    ``people_xy``: (x, y[, yaw]) per person; ``rays``: (origin (x, y), endpoints (N, 2));
    ``tracks``: id -> (K, 2) positions. All in the map's frame. ``scale``: pixels per cell
    (default: fit about 1200 pixels wide). Returns an RGB image."""
    img = _base_image(fmap, car_mask)
    h, w = fmap.grid.shape
    r0, r1, c0, c1 = _crop_window(fmap) if crop else (0, h, 0, w)
    img = img[r0:r1, c0:c1]
    k = scale if scale is not None else max(0.5, min(4.0, 1200.0 / max(1, img.shape[1])))
    im = Image.fromarray(img).resize(
        (max(1, int(img.shape[1] * k)), max(1, int(img.shape[0] * k))), Image.NEAREST
    )
    res = fmap.resolution_m
    ox, oy = fmap.origin[0], fmap.origin[1]

    def px(x: float, y: float) -> tuple[float, float]:
        col = (x - ox) / res - c0
        row = (h - (y - oy) / res) - r0
        return (col * k, row * k)

    d = ImageDraw.Draw(im, "RGBA")
    for e in elevators:
        _draw_elevator(d, px, k, e)
    if rays is not None:
        _draw_rays(d, px, rays)
    _draw_tracks(d, px, k, tracks or {})
    _draw_people(d, px, k, max(2.0, 0.22 / res * k), people_xy)
    _draw_robot(d, px, k, robot_radius_m / res * k, robot_poses)
    if title:
        d.rectangle([0, 0, 8 + 6 * len(title), 16], fill=(255, 255, 255, 200))
        d.text((4, 3), title, fill=(0, 0, 0, 255))
    return im


def _crop_window(fmap: FloorMap) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1) of the picture around the known cells, with a 20-cell margin
    (the whole grid when nothing is known)."""
    h, w = fmap.grid.shape
    known = np.flipud(fmap.grid >= 0)
    if not known.any():
        return 0, h, 0, w
    rows, cols = np.nonzero(known.any(axis=1))[0], np.nonzero(known.any(axis=0))[0]
    m = 20
    r0, r1 = max(0, rows[0] - m), min(h, rows[-1] + m + 1)
    c0, c1 = max(0, cols[0] - m), min(w, cols[-1] + m + 1)
    return r0, r1, c0, c1


def _draw_elevator(d: ImageDraw.ImageDraw, px, k: float, e: ElevatorView) -> None:
    """The car (faint when it is not here), its door leaves by the open fraction, its label."""
    poly = [px(*p) for p in np.asarray(e.car_polygon, float)]
    d.polygon(poly, fill=(60, 120, 230, 90 if e.car_here else 30), outline=(30, 70, 180, 255))
    left, right = np.array(e.door_left, float), np.array(e.door_right, float)
    half = 0.5 * (1.0 - float(np.clip(e.door_opening, 0.0, 1.0)))
    centre = (left + right) / 2
    width = max(2, int(k * 2))
    for a, b in (
        (left, left + (centre - left) * 2 * half),
        (right, right + (centre - right) * 2 * half),
    ):
        if half > 0.01:
            d.line([px(*a), px(*b)], fill=(230, 150, 0, 255), width=width)
    d.line([px(*left), px(*right)], fill=(230, 150, 0, 120), width=1)
    if e.label:
        far = np.asarray(e.car_polygon, float)[2:].mean(axis=0)
        lx, ly = px(*far)
        d.rectangle(
            [lx - 3 * len(e.label) - 2, ly - 14, lx + 3 * len(e.label) + 2, ly - 2],
            fill=(255, 255, 255, 210),
        )
        d.text((lx - 3 * len(e.label), ly - 13), e.label, fill=(0, 0, 120, 255))


def _draw_rays(d: ImageDraw.ImageDraw, px, rays: tuple[Sequence[float], np.ndarray]) -> None:
    """Lidar rays (at most about 270 lines) from the origin, and every end point."""
    o = px(float(rays[0][0]), float(rays[0][1]))
    ends = np.asarray(rays[1], float).reshape(-1, 2)
    step = max(1, len(ends) // 270)
    for x, y in ends[::step]:
        d.line([o, px(x, y)], fill=(0, 170, 0, 60), width=1)
    for x, y in ends:
        q = px(x, y)
        d.point(q, fill=(0, 140, 0, 255))


def _draw_tracks(d: ImageDraw.ImageDraw, px, k: float, tracks: Mapping[int, np.ndarray]) -> None:
    """People tracks as coloured polylines labelled with their id at the last point."""
    for i, (tid, pts) in enumerate(sorted(tracks.items())):
        pts = np.asarray(pts, float).reshape(-1, 2)
        colour = _TRACK_COLOURS[i % len(_TRACK_COLOURS)] + (255,)
        if len(pts) > 1:
            d.line([px(*p) for p in pts], fill=colour, width=max(1, int(k)))
        if len(pts):
            tx, ty = px(*pts[-1])
            d.text((tx + 4, ty - 4), str(tid), fill=colour)


def _draw_people(
    d: ImageDraw.ImageDraw, px, k: float, pr: float, people_xy: Sequence[Sequence[float]]
) -> None:
    """People as red discs of ``pr`` pixels, with a heading tick when a yaw is given."""
    for p in people_xy:
        x, y = px(float(p[0]), float(p[1]))
        d.ellipse(
            [x - pr, y - pr, x + pr, y + pr], fill=(220, 30, 30, 220), outline=(120, 0, 0, 255)
        )
        if len(p) > 2:
            d.line(
                [(x, y), (x + 1.8 * pr * math.cos(p[2]), y - 1.8 * pr * math.sin(p[2]))],
                fill=(120, 0, 0, 255),
                width=max(1, int(k)),
            )


def _draw_robot(
    d: ImageDraw.ImageDraw, px, k: float, rr: float, robot_poses: Sequence[Sequence[float]]
) -> None:
    """The robot's trajectory, and its footprint (``rr`` pixels) with a heading at the last pose."""
    poses = [tuple(float(v) for v in q) for q in robot_poses]
    if len(poses) > 1:
        d.line([px(q[0], q[1]) for q in poses], fill=(0, 90, 255, 255), width=max(1, int(1.5 * k)))
    if poses:
        x, y, yaw = poses[-1]
        c = px(x, y)
        d.ellipse(
            [c[0] - rr, c[1] - rr, c[0] + rr, c[1] + rr],
            fill=(0, 90, 255, 160),
            outline=(0, 40, 160, 255),
            width=2,
        )
        d.line(
            [c, (c[0] + 1.6 * rr * math.cos(yaw), c[1] - 1.6 * rr * math.sin(yaw))],
            fill=(0, 20, 120, 255),
            width=max(2, int(k)),
        )


def scan_endpoints(
    pose_xyyaw: Sequence[float],
    mount_xyyaw: Sequence[float],
    angles: np.ndarray,
    ranges: np.ndarray,
    max_range_m: float,
) -> tuple[tuple[float, float], np.ndarray]:
    """Lidar origin and the finite beams' end points in the floor frame (inf/NaN beams dropped)."""
    x, y, yaw = pose_xyyaw
    mx, my, myaw = mount_xyyaw
    lx = x + mx * math.cos(yaw) - my * math.sin(yaw)
    ly = y + mx * math.sin(yaw) + my * math.cos(yaw)
    r = np.asarray(ranges, float)
    ok = np.isfinite(r) & (r > 0) & (r <= max_range_m)
    a = np.asarray(angles, float)[ok] + yaw + myaw
    return (lx, ly), np.stack([lx + r[ok] * np.cos(a), ly + r[ok] * np.sin(a)], axis=1)


def snapshot(
    building_path: str | Path,
    floor_id: str,
    sim_path: str | Path | None = None,
    seconds: float = 5.0,
    seed: int | None = None,
    robot: str = "r1",
) -> Image.Image:
    """Run the simulator for ``seconds`` of sim time with the robot on ``floor_id`` (its sim-file
    start if that is on this floor, else the floor's first location) and draw that floor."""
    world = _make_world(building_path, floor_id, sim_path, seed, robot)
    dt = world.cfg.physics_dt_s
    trail = []
    for i in range(int(round(seconds / dt))):
        world.step(dt)
        if i % 10 == 0:
            st = world.robot_state(robot)
            if st.floor_id == floor_id:
                trail.append((st.x, st.y, st.yaw))
    return floor_view(world, floor_id, robot, trail)


def _make_world(
    building_path: str | Path,
    floor_id: str,
    sim_path: str | Path | None,
    seed: int | None,
    robot: str,
):
    from services.hw_bridge.core_world import World
    from services.hw_bridge.sim_config import load_sim_config
    from shared.building import load_building

    b = load_building(building_path)
    b.floor(floor_id)  # KeyError naming the floors if unknown
    cfg = load_sim_config(sim_path)
    world = World(b, cfg, np.random.default_rng(cfg.seed if seed is None else seed))
    start = world.parse_start(cfg.robot.start)
    if start[0] != floor_id:
        locs = b.floor(floor_id).locations
        if not locs:
            raise ValueError(
                f"floor {floor_id!r} has no locations to put the robot on; "
                "give the sim file a robot.start on it"
            )
        start = (floor_id, *next(iter(locs.values())))
    world.add_robot(robot, pose=start)
    world.spawn_people()
    return world


def floor_view(
    world,
    floor_id: str,
    robot: str | None = "r1",
    trail: Sequence[Sequence[float]] = (),
    title: str = "",
) -> Image.Image:
    """Draw ``floor_id`` of a running ``World``: its carved grid, cars and doors, people, and the
    robot with its current lidar scan when it is on this floor."""
    f = world.floors[floor_id]
    grid = f.map.grid.copy()
    grid[f.car_mask & ~f.blocked] = 0  # the carved car interiors
    grid[f.blocked & ((grid >= 0) | f.car_mask)] = 100  # walls and car walls, unknown stays unknown
    fmap = FloorMap(grid=grid, resolution_m=f.resolution_m, origin=f.map.origin)
    elevators = []
    for eid, stop in f.cars.items():
        t = world.truth_elevator(eid)
        here = t.floor_id == floor_id and not t.moving
        motion = {1: "up", -1: "down"}.get(t.direction, "") if t.moving else "stopped"
        label = (
            f"{eid} f{t.floor_id} {t.car_height_m:.1f}m {motion} door {100 * t.door_opening:.0f}%"
        )
        elevators.append(
            ElevatorView(
                eid,
                stop.door.left,
                stop.door.right,
                stop.door.car_polygon(stop.width_m, stop.depth_m),
                t.door_opening if here else 0.0,
                here,
                label,
            )
        )
    people = [(x, y, p.yaw) for p, x, y in world.visible_people(floor_id)]
    poses, rays = list(trail), None
    if robot is not None and robot in world.robots:
        st = world.robot_state(robot)
        if st.floor_id == floor_id:
            poses.append((st.x, st.y, st.yaw))
            scan = world.scan(robot)
            rays = scan_endpoints(
                (st.x, st.y, st.yaw),
                (scan.mount.x, scan.mount.y, scan.mount.yaw),
                scan.angles(),
                scan.ranges,
                scan.range_max,
            )
    title = (
        title
        or f"{world.building.name} floor {floor_id}  t={world.t_s:.1f} s  people {len(people)}"
    )
    return draw_floor(fmap, poses, people, rays, elevators, car_mask=f.car_mask, title=title)
