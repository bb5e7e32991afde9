"""An Open-RMF traffic-editor ``building.yaml``, parsed into plain dataclasses.

Only what a liftnav building needs is read: per level the elevation, drawing, measurements,
vertices, walls, lanes, doors, floor and hole polygons, fiducials and the number of models;
the lifts with their cabin pose and size, doors and ``level_doors``. Coordinates stay as the
file gives them (drawing pixels, y down, for ``reference_image``; metres for
``cartesian_meters``); ``shared.rmf.frames`` converts them. Parameters in the file are
``[type, value]`` pairs (1 string, 2 int, 3 double, 4 bool); ``param()`` reads one.

A file that cannot be read raises ``RmfError`` with one ``Problem`` naming the file, the field
and a fix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from shared.rosmap import BuildingError, Problem

COORDINATE_SYSTEMS = ("reference_image", "cartesian_meters")


class RmfError(BuildingError):
    """An RMF building file that cannot be converted."""


@dataclass(frozen=True)
class Vertex:
    x: float
    y: float
    name: str
    params: dict[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class Edge:
    """A wall, lane, door or measurement: two vertex indices and the edge's parameters."""

    a: int
    b: int
    params: dict[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class Fiducial:
    x: float
    y: float
    name: str


@dataclass
class Level:
    name: str
    elevation_m: float = 0.0
    drawing: str = ""
    vertices: list[Vertex] = field(default_factory=list)
    walls: list[Edge] = field(default_factory=list)
    lanes: list[Edge] = field(default_factory=list)
    doors: list[Edge] = field(default_factory=list)
    measurements: list[Edge] = field(default_factory=list)
    floors: list[list[int]] = field(default_factory=list)
    holes: list[list[int]] = field(default_factory=list)
    fiducials: list[Fiducial] = field(default_factory=list)
    models: int = 0
    transform: dict | None = None  # {translation_x, translation_y, yaw} into the reference level


@dataclass(frozen=True)
class LiftDoor:
    name: str
    x: float  # door position in the cabin frame [m] (x along the cabin width, y along its depth)
    y: float
    width_m: float
    motion_axis_rad: float
    door_type: int


@dataclass
class Lift:
    name: str
    x: float  # cabin centre in the reference level's file coordinates (pixels or metres)
    y: float
    yaw_rad: float  # in the metric (y up) frame of the reference level
    width_m: float  # cabin extent along its x axis
    depth_m: float  # cabin extent along its y axis
    reference_level: str
    doors: dict[str, LiftDoor] = field(default_factory=dict)
    level_doors: dict[str, list[str]] = field(default_factory=dict)
    plugins: bool = True


@dataclass
class RmfBuilding:
    path: Path
    name: str
    coordinate_system: str
    reference_level: str
    levels: dict[str, Level]
    lifts: dict[str, Lift]

    @property
    def y_flip(self) -> float:
        """-1 where y runs down the drawing (reference_image), +1 for metres."""
        return -1.0 if self.coordinate_system == "reference_image" else 1.0


def read_yaml(text: str) -> object:
    """YAML through libyaml where PyYAML has it (a 270 kB traffic-editor file: 1.4 s, not 11 s)."""
    return yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))


def param(params: dict[str, object], name: str, default: object = None) -> object:
    """The value of a ``[type, value]`` parameter (or a bare value), ``default`` if absent."""
    v = params.get(name, default)
    if isinstance(v, list) and len(v) == 2 and isinstance(v[0], int):
        return v[1]
    return v


class _Reader:
    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, msg: str, fix: str) -> RmfError:
        return RmfError([Problem(str(self.path), where, msg, fix)])

    def num(self, v: object, where: str, default: float | None = None) -> float:
        if v is None and default is not None:
            return default
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise self.fail(
                where, f"must be a number, got {v!r}", "fix the value in the traffic editor"
            )
        return float(v)

    def seq(self, node: dict, key: str, where: str) -> list:
        v = node.get(key)
        if v is None:
            return []
        if not isinstance(v, list):
            raise self.fail(
                f"{where}.{key}",
                f"must be a list, got {type(v).__name__}",
                "re-save the file with the traffic editor",
            )
        return v

    def edges(self, node: dict, key: str, where: str, n_vertices: int) -> list[Edge]:
        out = []
        for i, e in enumerate(self.seq(node, key, where)):
            w = f"{where}.{key}[{i}]"
            if not (
                isinstance(e, list)
                and len(e) >= 2
                and all(isinstance(k, int) and not isinstance(k, bool) for k in e[:2])
            ):
                raise self.fail(
                    w, f"must be [start, end, params], got {e!r}", "give two vertex indices"
                )
            if not (0 <= e[0] < n_vertices and 0 <= e[1] < n_vertices):
                raise self.fail(
                    w,
                    f"vertex index out of range ({e[0]}, {e[1]}; {n_vertices} vertices)",
                    "fix the edge's vertices",
                )
            params = e[2] if len(e) > 2 and isinstance(e[2], dict) else {}
            out.append(Edge(e[0], e[1], params))
        return out

    def polygons(self, node: dict, key: str, where: str, n_vertices: int) -> list[list[int]]:
        out = []
        for i, p in enumerate(self.seq(node, key, where)):
            w = f"{where}.{key}[{i}].vertices"
            idx = p.get("vertices") if isinstance(p, dict) else None
            if not isinstance(idx, list) or not all(
                isinstance(k, int) and 0 <= k < n_vertices for k in idx
            ):
                raise self.fail(
                    w,
                    "must list vertex indices of this level",
                    "fix the polygon in the traffic editor",
                )
            if len(idx) >= 3:
                out.append(list(idx))
        return out

    def level(self, name: str, node: object) -> Level:
        where = f"levels.{name}"
        if not isinstance(node, dict):
            raise self.fail(
                where, "not a mapping", "each level maps its fields (vertices, walls, ...)"
            )
        verts = []
        for i, v in enumerate(self.seq(node, "vertices", where)):
            w = f"{where}.vertices[{i}]"
            if not isinstance(v, list) or len(v) < 2:
                raise self.fail(
                    w, f"must be [x, y, z, name, params], got {v!r}", "give at least x and y"
                )
            vname = str(v[3]).strip() if len(v) > 3 and v[3] is not None else ""
            params = v[4] if len(v) > 4 and isinstance(v[4], dict) else {}
            verts.append(Vertex(self.num(v[0], w), self.num(v[1], w), vname, params))
        fids = []
        for i, f in enumerate(self.seq(node, "fiducials", where)):
            w = f"{where}.fiducials[{i}]"
            if not isinstance(f, list) or len(f) < 2:
                raise self.fail(
                    w,
                    f"must be [x, y, name], got {f!r}",
                    "give x, y and a name shared across levels",
                )
            fids.append(
                Fiducial(
                    self.num(f[0], w),
                    self.num(f[1], w),
                    str(f[2]).strip() if len(f) > 2 and f[2] is not None else "",
                )
            )
        n = len(verts)
        drawing = node.get("drawing")
        tr = node.get("transform")
        if tr is not None and not (
            isinstance(tr, dict)
            and all(
                isinstance(tr.get(k, 0.0), (int, float))
                for k in ("translation_x", "translation_y", "yaw")
            )
        ):
            raise self.fail(
                f"{where}.transform",
                f"must be {{translation_x, translation_y, yaw}}, got {tr!r}",
                "give metres and radians, or leave it out",
            )
        return Level(
            name=name,
            elevation_m=self.num(node.get("elevation"), f"{where}.elevation", 0.0),
            drawing=str(drawing.get("filename", "")) if isinstance(drawing, dict) else "",
            vertices=verts,
            walls=self.edges(node, "walls", where, n),
            lanes=self.edges(node, "lanes", where, n),
            doors=self.edges(node, "doors", where, n),
            measurements=self.edges(node, "measurements", where, n),
            floors=self.polygons(node, "floors", where, n),
            holes=self.polygons(node, "holes", where, n),
            fiducials=fids,
            models=len(self.seq(node, "models", where)),
            transform=tr,
        )

    def lift(self, name: str, node: object, levels: dict[str, Level], default_ref: str) -> Lift:
        where = f"lifts.{name}"
        if not isinstance(node, dict):
            raise self.fail(
                where, "not a mapping", "each lift maps x, y, yaw, width, depth, doors, level_doors"
            )
        for key in ("x", "y", "width", "depth"):
            if key not in node:
                raise self.fail(f"{where}.{key}", "missing", f"give the lift's {key}")
        ref = str(node.get("reference_floor_name") or default_ref)
        if ref not in levels:
            raise self.fail(
                f"{where}.reference_floor_name",
                f"unknown level {ref!r}",
                f"use one of: {', '.join(levels)}",
            )
        doors = {}
        for key in ("doors", "level_doors"):
            if not isinstance(node.get(key) or {}, dict):
                raise self.fail(
                    f"{where}.{key}",
                    "must be a mapping",
                    "re-save the file with the traffic editor",
                )
        for dname, d in (node.get("doors") or {}).items():
            w = f"{where}.doors.{dname}"
            if not isinstance(d, dict):
                raise self.fail(
                    w, "not a mapping", "give door_type, x, y, width, motion_axis_orientation"
                )
            doors[str(dname)] = LiftDoor(
                str(dname),
                self.num(d.get("x"), f"{w}.x"),
                self.num(d.get("y"), f"{w}.y"),
                self.num(d.get("width"), f"{w}.width"),
                self.num(d.get("motion_axis_orientation"), w, 0.0),
                int(self.num(d.get("door_type"), w, 2.0)),
            )
        level_doors = {}
        for lv, names in (node.get("level_doors") or {}).items():
            level_doors[str(lv)] = (
                [str(n) for n in names] if isinstance(names, list) else [str(names)]
            )
        width, depth = (
            self.num(node["width"], f"{where}.width"),
            self.num(node["depth"], f"{where}.depth"),
        )
        if not (width > 0 and depth > 0):
            raise self.fail(
                f"{where}.width/depth",
                f"must be positive, got {width}, {depth}",
                "give the cabin size in metres",
            )
        return Lift(
            name,
            self.num(node["x"], f"{where}.x"),
            self.num(node["y"], f"{where}.y"),
            self.num(node.get("yaw"), f"{where}.yaw", 0.0),
            width,
            depth,
            ref,
            doors,
            level_doors,
            bool(node.get("plugins", True)),
        )


def load_rmf(path: str | Path) -> RmfBuilding:
    """Parse a traffic-editor building file. Raises ``RmfError`` naming the field at fault."""
    path = Path(path)
    r = _Reader(path)
    try:
        raw = read_yaml(path.read_text())
    except FileNotFoundError:
        raise r.fail(
            "-", "file not found", "give the path of a traffic-editor .building.yaml"
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise r.fail("-", f"cannot read: {exc}", "give a readable .building.yaml") from None
    except yaml.YAMLError as exc:
        raise r.fail(
            "-", f"not valid YAML: {str(exc).splitlines()[0]}", "fix the YAML syntax"
        ) from None
    if not isinstance(raw, dict) or not isinstance(raw.get("levels"), dict) or not raw["levels"]:
        raise r.fail(
            "levels", "missing or empty", "an RMF building file maps level names to levels"
        )
    cs = str(raw.get("coordinate_system", "reference_image"))
    if cs not in COORDINATE_SYSTEMS:
        raise r.fail(
            "coordinate_system",
            f"{cs!r} is not supported",
            f"use one of: {', '.join(COORDINATE_SYSTEMS)}",
        )
    levels = {str(k): r.level(str(k), v) for k, v in raw["levels"].items()}
    ref = str(raw.get("reference_level_name") or next(iter(levels)))
    if ref not in levels:
        raise r.fail(
            "reference_level_name", f"unknown level {ref!r}", f"use one of: {', '.join(levels)}"
        )
    lifts_raw = raw.get("lifts") or {}
    if not isinstance(lifts_raw, dict):
        raise r.fail(
            "lifts", "must map lift names to lifts", "re-save the file with the traffic editor"
        )
    lifts = {str(k): r.lift(str(k), v, levels, ref) for k, v in lifts_raw.items()}
    name = str(raw.get("building_name") or raw.get("name") or path.name.split(".")[0])
    return RmfBuilding(path, name, cs, ref, levels, lifts)
