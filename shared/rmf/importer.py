"""RMF building -> liftnav building (``liftnav building import-rmf``).

``convert(rmf, res_m)`` is pure (it reads a level's drawing only for a level without walls):

- floors are the RMF levels (ids = level names), ``level`` their rank by elevation (0 the
  lowest), ``height_m`` the elevation step to the next level up (the top level repeats the
  typical step, which is also ``floor_height_m``); ``pressure_per_floor_pa`` the 12 Pa/m prior
  (48 Pa per 4 m storey, as ``data/gdc``) times that storey;
- each floor's map rasterised by ``shared.rmf.raster`` in the level's own metric frame;
- ``features``: the named fiducials; ``locations``: the named vertices (yaw: the vertex's
  ``yaw`` parameter, else along its first lane towards the lane's other end; a vertex in a wall
  moves to the nearest free cell within 0.5 m);
- elevators: the lifts (``shared.rmf.lifts``); ``to_reference``: ``shared.rmf.frames.level_fits``.

Every choice the file leaves open is a warning naming the element. ``write(result, out_dir)``
writes ``building.yaml`` and ``maps/<floor>/<floor>.{yaml,pgm}``.
"""

from __future__ import annotations

import math
import re
import statistics
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from shared.rmf import frames
from shared.rmf.frames import LevelFit, Warnings
from shared.rmf.lifts import Stop, lift_stops, lift_warnings, shared_shafts
from shared.rmf.model import Level, RmfBuilding, param
from shared.rmf.raster import LevelGeometry, Shaft, from_drawing, rasterise
from shared.rosmap import FloorMap, save_ros_map

PA_PER_M = 12.0  # barometric prior [Pa/m] near sea level
MAX_LOCATION_SHIFT_M = 0.5  # a named vertex in a wall moves at most this far to free space
_BAD_ID = re.compile(r"[/*$#?@:\s]")


@dataclass
class Imported:
    building: dict  # the content of building.yaml
    maps: dict[str, FloorMap]  # floor id -> map
    warnings: Warnings
    fits: dict[str, LevelFit] = field(default_factory=dict)  # by level name
    floor_ids: dict[str, str] = field(default_factory=dict)  # level name -> floor id
    stops: dict[str, dict[str, Stop]] = field(default_factory=dict)  # elevator id -> level -> stop


def safe_id(name: str) -> str:
    """A name usable as a liftnav id (in key expressions and FLOOR:LOCATION goals)."""
    return _BAD_ID.sub("_", name.strip()) or "_"


def _ids(names: list[str], what: str, where: str, warns: Warnings) -> dict[str, str]:
    out: dict[str, str] = {}
    for n in names:
        i = safe_id(n)
        while i in out.values():
            i += "_"
        if i != n:
            warns.add(
                f"{where}.{n}",
                f"{what} name {n!r} is not a liftnav id: imported as {i!r}",
                "rename it without '/', '*', '$', '#', '?', '@', ':' or spaces",
            )
        out[n] = i
    return out


def storeys(rmf: RmfBuilding, warns: Warnings) -> tuple[list[str], dict[str, float], float]:
    """Level names from the lowest up, each level's storey height [m], the typical storey."""
    order = sorted(rmf.levels, key=lambda n: rmf.levels[n].elevation_m)  # ties keep file order
    elev = [rmf.levels[n].elevation_m for n in order]
    gaps = [b - a for a, b in zip(elev, elev[1:], strict=False)]
    for name, below, gap in zip(order[1:], order[:-1], gaps, strict=True):
        if gap < 1e-6:
            warns.add(
                f"levels.{name}.elevation",
                f"same elevation as level {below}: ordered as in "
                "the file, storey height the building's typical one",
                "give each level its own elevation",
            )
    pos = [g for g in gaps if g > 1e-6]
    typical = float(statistics.median(pos)) if pos else 4.0
    heights = {
        n: gaps[i] if i < len(gaps) and gaps[i] > 1e-6 else typical for i, n in enumerate(order)
    }
    return order, heights, typical


def _geometry(rmf: RmfBuilding, s: float, lv: Level, shafts: list[Shaft]) -> LevelGeometry:
    m = [frames.to_metric(rmf, s, v.x, v.y) for v in lv.vertices]
    return LevelGeometry(
        walls=[(m[e.a], m[e.b]) for e in lv.walls],
        doors=[(m[e.a], m[e.b]) for e in lv.doors],
        floors=[np.array([m[i] for i in p]) for p in lv.floors],
        holes=[np.array([m[i] for i in p]) for p in lv.holes],
        shafts=shafts,
        points=m + [frames.to_metric(rmf, s, f.x, f.y) for f in lv.fiducials],
    )


def _notes(lv: Level, warns: Warnings) -> None:
    """What the file has that the map leaves out."""
    where = f"levels.{lv.name}"
    if lv.models:
        warns.add(
            f"{where}.models",
            f"{lv.models} models (furniture) not drawn: the file has only "
            "their meshes, no footprints",
            "add walls around furniture robots must avoid",
        )
    if lv.doors:
        names = [str(param(d.params, "name", "")) for d in lv.doors]
        more = ", ..." if len(names) > 3 else ""
        warns.add(
            f"{where}.doors",
            f"{len(names)} doors ({', '.join(names[:3])}{more}) drawn as "
            "open doorways: liftnav simulates lift doors only",
            "ignore unless robots must stop at them",
        )


def level_map(
    rmf: RmfBuilding, scale: float, lv: Level, shafts: list[Shaft], res_m: float, warns: Warnings
) -> FloorMap:
    """The occupancy map of one level (with warnings for the choices it made)."""
    where = f"levels.{lv.name}"
    _notes(lv, warns)
    drawing = rmf.path.parent / lv.drawing if lv.drawing else None
    if not lv.walls and drawing is not None and drawing.is_file() and rmf.y_flip < 0:
        from shared.rosmap import _read_image

        warns.add(
            f"{where}.walls",
            f"no walls: the map is the drawing {lv.drawing}, thresholded "
            "as map_server reads an image (dark occupied, light free)",
            "draw the walls in the traffic editor",
        )
        gray, alpha = _read_image(drawing)
        return from_drawing(gray, alpha, scale, shafts, res_m)
    if not lv.walls:
        warns.add(
            f"{where}.walls",
            "no walls and no drawing to read: the map has only the floor polygons and lift shafts",
            "draw the walls in the traffic editor",
        )
    elif not lv.floors:
        warns.add(
            f"{where}.floors",
            "no floor polygons: what the walls enclose is taken as floor",
            "draw the floor polygons in the traffic editor",
        )
    fmap, empty = rasterise(_geometry(rmf, scale, lv, shafts), res_m, rmf.y_flip < 0)
    if empty:
        warns.add(
            f"{where}.walls",
            "the walls enclose nothing (gaps to the outside): all within their extent is free",
            "close the outline or draw floor polygons",
        )
    if not (fmap.grid == 0).any():
        warns.add(
            where,
            "no free space in the map: robots cannot use this level",
            "draw walls and floor polygons",
        )
    return fmap


def _yaw(rmf: RmfBuilding, s: float, lv: Level, i: int) -> float | None:
    """A vertex's ``yaw`` parameter, else the heading along its first lane to the other end."""
    y = param(lv.vertices[i].params, "yaw")
    if isinstance(y, (int, float)) and not isinstance(y, bool) and math.isfinite(y):
        return float(y)
    for e in lv.lanes:
        if i in (e.a, e.b) and e.a != e.b:
            x0, y0 = frames.vertex_m(rmf, s, lv, i)
            x1, y1 = frames.vertex_m(rmf, s, lv, e.b if e.a == i else e.a)
            return math.atan2(y1 - y0, x1 - x0)
    return None


def nearest_free(
    fmap: FloorMap, x: float, y: float, max_shift_m: float
) -> tuple[float, float] | None:
    """The centre of the free cell nearest to (x, y) within ``max_shift_m``; None if none is."""
    r, c = fmap.world_to_cell(np.array([x, y]))
    k = int(math.ceil(max_shift_m / fmap.resolution_m))
    r0, c0 = max(r - k, 0), max(c - k, 0)
    rows, cols = np.nonzero(fmap.grid[r0 : r + k + 1, c0 : c + k + 1] == 0)
    if rows.size == 0:
        return None
    pts = fmap.cell_to_world(np.column_stack([rows + r0, cols + c0]))
    d = np.hypot(pts[:, 0] - x, pts[:, 1] - y)
    j = int(np.argmin(d))
    return (float(pts[j, 0]), float(pts[j, 1])) if d[j] <= max_shift_m else None


def locations(
    rmf: RmfBuilding, s: float, lv: Level, fmap: FloorMap, warns: Warnings
) -> dict[str, list[float]]:
    """The level's named vertices (not lift cabin waypoints) as poses in its frame."""
    out: dict[str, list[float]] = {}
    for i, v in enumerate(lv.vertices):
        if not v.name or param(v.params, "lift_cabin"):
            continue
        where, name = f"levels.{lv.name}.vertices[{i}]", safe_id(v.name)
        if name != v.name:
            warns.add(where, f"name {v.name!r} is not a liftnav id: location {name!r}", "rename it")
        if name in out:
            warns.add(
                where,
                f"a second vertex named {v.name!r}: left out (the first is the location)",
                "give every vertex its own name",
            )
            continue
        x, y = frames.to_metric(rmf, s, v.x, v.y)
        yaw = _yaw(rmf, s, lv, i)
        if yaw is None:
            yaw = 0.0
            warns.add(
                where,
                f"vertex {v.name!r} has no yaw and no lane: the location faces +x",
                "join it by a lane or give it a yaw parameter",
            )
        if fmap.value_at(x, y) >= 65:
            moved = nearest_free(fmap, x, y, MAX_LOCATION_SHIFT_M)
            if moved is None:
                warns.add(
                    where,
                    f"vertex {v.name!r} lies in a wall, no free space within "
                    f"{MAX_LOCATION_SHIFT_M} m: left out",
                    "move it off the wall",
                )
                continue
            warns.add(
                where,
                f"vertex {v.name!r} lies in a wall: moved "
                f"{math.dist((x, y), moved):.2f} m to free space",
                "move it off the wall",
            )
            x, y = moved
        out[name] = [round(x, 4), round(y, 4), round(float(yaw), 4)]
    return out


def _pt(p: tuple[float, float]) -> list[float]:
    return [round(float(p[0]), 4), round(float(p[1]), 4)]


def _floor(
    rmf: RmfBuilding,
    name: str,
    rank: int,
    fid: str,
    fmap: FloorMap,
    height_m: float,
    scale: float,
    fit: LevelFit,
    implied: set[str],
    warns: Warnings,
) -> dict:
    """One floor entry of building.yaml."""
    lv = rmf.levels[name]
    entry: dict = {
        "id": fid,
        "level": rank,
        "map": f"maps/{fid}/{fid}.yaml",
        "height_m": round(height_m, 4),
    }
    for f in lv.fiducials:
        if not f.name:
            warns.add(
                f"levels.{name}.fiducials",
                f"a fiducial without a name at ({f.x}, {f.y}): left out",
                "name it as on the other levels",
            )
    feats = {n: _pt(p) for n, p in frames.fiducials_m(rmf, scale, lv).items() if n not in implied}
    if feats:
        entry["features"] = feats
    entry["locations"] = locations(rmf, scale, lv, fmap, warns)
    if fit.transform is not None and name != rmf.reference_level:
        t = fit.transform
        entry["to_reference"] = {"x": round(t.x, 6), "y": round(t.y, 6), "yaw": round(t.yaw, 8)}
    return entry


def convert(rmf: RmfBuilding, res_m: float = 0.05) -> Imported:
    """The liftnav building of an RMF file: building.yaml content, maps and warnings."""
    warns = Warnings(rmf.path)
    scales = frames.level_scales(rmf, warns)
    fits = frames.level_fits(rmf, scales, warns)
    ids = _ids(list(rmf.levels), "level", "levels", warns)
    lift_ids = _ids(list(rmf.lifts), "lift", "lifts", warns)
    order, heights, typical = storeys(rmf, warns)
    stops: dict[str, dict[str, Stop]] = {}
    shafts: dict[str, dict[str, Shaft]] = {}
    for lift in rmf.lifts.values():
        st, sh = lift_stops(rmf, scales, fits, lift, warns)
        if not st:
            warns.add(
                f"lifts.{lift.name}.level_doors",
                "serves no level: left out",
                "name the levels its doors serve",
            )
            continue
        lift_warnings(lift, st, warns)
        stops[lift_ids[lift.name]], shafts[lift.name] = st, sh
    shared_shafts(shafts, warns)
    maps: dict[str, FloorMap] = {}
    floors = []
    for rank, name in enumerate(order):
        fid, lv_shafts = ids[name], [sh[name] for sh in shafts.values() if name in sh]
        maps[fid] = level_map(rmf, scales[name], rmf.levels[name], lv_shafts, res_m, warns)
        implied = {
            f"elevator:{e}:{k}" for e, st in stops.items() if name in st for k in ("left", "right")
        }  # liftnav adds the door corners as features itself
        floors.append(
            _floor(
                rmf,
                name,
                rank,
                fid,
                maps[fid],
                heights[name],
                scales[name],
                fits[name],
                implied,
                warns,
            )
        )
    elevators = []
    for eid, st in stops.items():
        first = next(iter(st.values())).cabin
        elevators.append(
            {
                "id": eid,
                "car_width_m": round(first.car_width_m, 4),
                "car_depth_m": round(first.car_depth_m, 4),
                "stops": {
                    ids[lv]: {"door": [_pt(s.door.left), _pt(s.door.right)]} for lv, s in st.items()
                },
            }
        )
    bname = safe_id(rmf.name)
    if bname != rmf.name:
        warns.add(
            "name",
            f"building name {rmf.name!r} is not a liftnav id: imported as {bname!r}",
            "rename it",
        )
    building = {
        "name": bname,
        "floor_height_m": round(typical, 4),
        "pressure_per_floor_pa": round(PA_PER_M * typical, 1),
        "reference_floor": ids[rmf.reference_level],
        "floors": floors,
        "elevators": elevators,
    }
    return Imported(building, maps, warns, fits, ids, stops)


def write(result: Imported, out_dir: str | Path, source: str = "", res_m: float = 0.05) -> Path:
    """Write ``building.yaml`` and its maps into ``out_dir``; return the building file's path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for fid, fmap in result.maps.items():
        save_ros_map(fmap, out / "maps" / fid / f"{fid}.yaml")
    path = out / "building.yaml"
    head = (
        f"# Imported from the Open-RMF building {source or '?'} by `liftnav building "
        f"import-rmf` ({res_m} m cells).\n"
    )
    body = yaml.safe_dump(result.building, sort_keys=False, default_flow_style=None, width=100)
    path.write_text(head + body)
    return path
