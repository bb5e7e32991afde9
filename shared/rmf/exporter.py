"""liftnav building -> Open-RMF traffic-editor ``building.yaml`` (``liftnav building export-rmf``).

Every floor becomes a ``reference_image`` level whose drawing is its map (a PNG, 1 pixel = 1
cell, free white, occupied black, unknown grey) and whose pixel grid is the map's: pixel
``(c, r)`` from the image's top-left corner, one measurement across the image giving the cell
size. RMF reads that back as metres ``(x - x0, y - y0)`` where ``(x0, y0)`` is the map's
top-left corner, (0, 0) for a map that ``import-rmf`` wrote, so import -> export -> import keeps
every frame. ``elevation`` is the floor's height (storeys summed).

- vertices: every location (``yaw`` as a double parameter), each lift's cabin centre
  (``lift_cabin``) and the waiting point in front of its door (``elevator_<id>_front``, unless
  the floor names one); lanes (graph 0) along the map's free space (``shared.rmf.lanes``) join
  them, and every waiting point to its cabin;
- fiducials: the floor's features and every door corner (``elevator:<id>:left``/``right``), so
  RMF aligns the levels as liftnav does;
- lifts: the cabin placed behind the reference floor's door (the floor's own stop, else the
  lowest one), ``yaw`` turning its +y towards the hallway, ``width`` / ``depth`` the car's;
  each stop's door in that cabin frame, one RMF door per distinct (side, position), and
  ``level_doors`` naming the door each floor uses.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from shared.building import Building, BuildingError, Door, Elevator, FloorMap
from shared.geometry import SE2
from shared.rmf.frames import GAP_M, Warnings

FRONT_M = 1.1  # waiting point before a door where none is named (task_planner's front_distance_m)
_LANE = {"bidirectional": [4, True], "graph_idx": [2, 0], "orientation": [1, ""]}


class _Frame:
    """A floor map's pixel grid: metres <-> drawing pixels (top-left origin, y down)."""

    def __init__(self, fmap: FloorMap) -> None:
        self.res = fmap.resolution_m
        self.x0 = fmap.origin[0]
        self.y0 = fmap.origin[1] + fmap.height * self.res

    def px(self, x: float, y: float) -> list[float]:
        return [round((x - self.x0) / self.res, 4), round((self.y0 - y) / self.res, 4)]


def map_image(fmap: FloorMap) -> np.ndarray:
    """The map as a grey image, top row first: free 254, occupied 0, unknown 205."""
    img = np.full(fmap.grid.shape, 205, np.uint8)
    img[fmap.grid == 0] = 254
    img[fmap.grid >= 65] = 0
    return np.flipud(img).copy()


def cabin_of(door: Door, e: Elevator) -> SE2:
    """Cabin frame (RMF: +y through the door towards the hallway) in the door's floor frame."""
    nx, ny = door.inward_normal
    cx, cy = door.center
    d = e.car_depth_m / 2 + GAP_M
    return SE2(cx + nx * d, cy + ny * d, math.atan2(nx, -ny))


def door_in_cabin(door: Door, e: Elevator, cabin: SE2) -> tuple[str, float, float, float]:
    """(side, x, y, residual): the door's centre in the cabin frame, the cabin side it stands on
    and how far off that side's shaft edge it lies."""
    c = cabin.inverse().apply(np.array(door.center))
    u, v = float(c[0]), float(c[1])
    hw, hd = e.car_width_m / 2 + GAP_M, e.car_depth_m / 2 + GAP_M
    edges = {"front": v - hd, "back": -v - hd, "right": u - hw, "left": -u - hw}
    side = min(edges, key=lambda k: abs(edges[k]))
    return side, u, v, abs(edges[side])


def _lift_door(
    doors: dict[str, dict], eid: str, side: str, u: float, v: float, width_m: float
) -> str:
    """The name of the RMF door at this place of the cabin (made on first use)."""
    along = u if side in ("front", "back") else v
    for name, d in doors.items():
        same = abs(d["_along"] - along) < 0.05 and abs(d["width"] - width_m) < 0.05
        if d["_side"] == side and same:
            return name
    name = f"{eid}_door" if not doors else f"{eid}_door_{len(doors) + 1}"
    axis = 0.0 if side in ("front", "back") else round(math.pi / 2, 6)
    doors[name] = {
        "door_type": 2,
        "motion_axis_orientation": axis,
        "width": round(width_m, 4),
        "x": round(u, 4),
        "y": round(v, 4),
        "_side": side,
        "_along": along,
    }
    return name


def _lift(
    b: Building, e: Elevator, frames: dict[str, _Frame], to_ref: dict[str, SE2], warns: Warnings
) -> dict:
    order = [f for f in b.floor_ids_by_level() if f in e.stops]
    home = b.reference_floor if b.reference_floor in e.stops else order[0]
    cabin = cabin_of(e.stops[home], e)
    doors: dict[str, dict] = {}
    level_doors: dict[str, list[str]] = {}
    for f in order:
        t = to_ref[home].inverse() @ to_ref[f]  # floor f -> the lift's floor
        dl, dr = t.apply(np.array(e.stops[f].left)), t.apply(np.array(e.stops[f].right))
        door = Door((float(dl[0]), float(dl[1])), (float(dr[0]), float(dr[1])))
        side, u, v, off = door_in_cabin(door, e, cabin)
        if off > 0.1:
            warns.add(
                f"elevators[{e.id}].stops.{f}",
                f"door lies {off:.2f} m off the cabin's {side} side once aligned with floor {home}",
                "check the floor alignment (to_reference, features) or the door corners",
            )
        level_doors[f] = [_lift_door(doors, e.id, side, u, v, door.width_m)]
    x, y = frames[home].px(cabin.x, cabin.y)
    return {
        "depth": round(e.car_depth_m, 4),
        "width": round(e.car_width_m, 4),
        "x": x,
        "y": y,
        "yaw": round(cabin.yaw, 6),
        "reference_floor_name": home,
        "initial_floor_name": order[0],
        "lowest_floor": order[0],
        "highest_floor": order[-1],
        "plugins": True,
        "doors": {
            n: {k: v for k, v in d.items() if not k.startswith("_")} for n, d in doors.items()
        },
        "level_doors": level_doors,
    }


def _front(e: Elevator, f: str) -> tuple[float, float]:
    d = e.stops[f]
    return d.center[0] - d.inward_normal[0] * FRONT_M, d.center[1] - d.inward_normal[1] * FRONT_M


def _level(b: Building, f: str, fr: _Frame, fmap: FloorMap, warns: Warnings) -> dict:
    from shared.rmf.lanes import components, lane_graph

    floor = b.floor(f)
    verts: list[list] = [[0.0, 0.0, 0.0, ""], [float(fmap.width), 0.0, 0.0, ""]]  # the measurement
    names, pts = [], []
    for name, (x, y, yaw) in floor.locations.items():
        verts.append([*fr.px(x, y), 0.0, name, {"yaw": [3, round(yaw, 6)]}])
        names.append(name)
        pts.append((x, y))
    for e in b.elevators_serving(f):
        if f"elevator_{e.id}_front" not in floor.locations:  # a waiting point where none is named
            verts.append([*fr.px(*_front(e, f)), 0.0, f"elevator_{e.id}_front", {}])
            names.append(f"elevator_{e.id}_front")
            pts.append(_front(e, f))
    graph_pts, pairs = lane_graph(fmap, np.array(pts, float).reshape(-1, 2))
    groups = components(len(graph_pts), pairs)
    if len(groups) > 1:
        lonely = sorted(names[i] for g in groups[1:] for i in g if i < len(names))
        warns.add(
            f"floors[{f}].locations",
            f"the lanes split into {len(groups)} groups "
            f"({', '.join(lonely[:4])}{', ...' if len(lonely) > 4 else ''} apart from the "
            "rest)",
            "add locations between them, or draw lanes in the traffic editor",
        )
    verts += [[*fr.px(float(x), float(y)), 0.0, "", {}] for x, y in graph_pts[len(pts) :]]
    base = 2  # the measurement's two vertices come first
    for e in b.elevators_serving(f):  # the cabin, joined to its waiting point through the door
        c = cabin_of(e.stops[f], e)
        params = {"lift_cabin": [1, e.id], "is_passthrough_point": [4, True]}
        verts.append([*fr.px(c.x, c.y), 0.0, "", params])
        pairs.append((names.index(f"elevator_{e.id}_front"), len(verts) - 1 - base))
    return {
        "drawing": {"filename": f"{f}.png"},
        "elevation": round(b.height_of(f), 4),
        "flattened_x_offset": 0,
        "flattened_y_offset": 0,
        "vertices": verts,
        "measurements": [[0, 1, {"distance": [3, round(fmap.width * fmap.resolution_m, 6)]}]],
        "fiducials": [[*fr.px(x, y), n] for n, (x, y) in b.features(f).items()],
        "lanes": [[a + base, c + base, dict(_LANE)] for a, c in pairs],
        "walls": [],
        "floors": [],
        "doors": [],
        "models": [],
    }


def export_building(b: Building, out_dir: str | Path) -> tuple[Path, Warnings]:
    """Write ``<name>.building.yaml`` and one ``<floor>.png`` per floor into ``out_dir``."""
    from PIL import Image

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    warns = Warnings(b.path)
    to_ref: dict[str, SE2] = {}
    for f in b.floors:
        try:
            to_ref[f] = b.transform_to_reference(f)
        except BuildingError as exc:
            to_ref[f] = SE2()
            warns.add(
                f"floors[{f}]",
                f"{exc.problems[0].message}: exported as drawn in the reference floor's frame",
                "give to_reference or shared features",
            )
    frames, levels = {}, {}
    for f in b.floor_ids_by_level():
        fmap = b.load_map(f)
        frames[f] = _Frame(fmap)
        Image.fromarray(map_image(fmap)).save(out / f"{f}.png")
        levels[f] = _level(b, f, frames[f], fmap, warns)
    lifts = {e.id: _lift(b, e, frames, to_ref, warns) for e in b.elevators.values() if e.stops}
    doc = {
        "name": b.name,
        "coordinate_system": "reference_image",
        "reference_level_name": b.reference_floor,
        "levels": levels,
        "lifts": lifts,
        "graphs": {},
    }
    path = out / f"{b.name}.building.yaml"
    head = f"# Exported from the liftnav building {b.path} by `liftnav building export-rmf`.\n"
    path.write_text(head + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100))
    return path, warns
