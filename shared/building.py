"""Building files (ARCHITECTURE section 4).

``load_building(path)`` parses and validates ``building.yaml`` and raises ``BuildingError``
listing every problem, each naming the file, the field and a fix; ``shared.building_check``
returns them all (for ``liftnav building check``), including the checks that need the maps.
Map io lives in ``shared.rosmap`` and is re-exported here.

The format (ARCHITECTURE section 4), per elevator stop::

    stops:
      "3": {door: [[-5.35, -3.15], [-4.20, -3.15]],   # left, right corner seen from the hallway
            lantern: [-4.78, -3.18, 2.25]}            # optional hall lantern [x, y, z], floor frame

``lantern`` is the centre of the hall lantern that shows the car's direction at that door, in
the floor's frame, z in metres above the floor; it must lie within 3 m of the door's centre and
0.5-4 m up. Left out, the lantern is centred above the door on the hallway face of the wall,
2.25 m up (``Door.lantern_xyz``), where most office buildings mount it over each entrance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shared.geometry import SE2, fit_rigid_2d
from shared.rosmap import BuildingError, FloorMap, Problem, load_ros_map, read_yaml, save_ros_map

__all__ = [
    "Building",
    "BuildingError",
    "Door",
    "Elevator",
    "Floor",
    "FloorMap",
    "Problem",
    "load_building",
    "load_ros_map",
    "save_ros_map",
]


LANTERN_HEIGHT_M = (
    2.25  # default hall lantern: centred above the door (door 2.1 m high), on the wall
)
LANTERN_PROUD_M = 0.03  # ... standing this far proud of the wall, into the hallway
LANTERN_MAX_OFFSET_M = 3.0  # a lantern farther than this from its door centre is a mistake


@dataclass(frozen=True)
class Door:
    """Door line of one elevator stop: corners left and right as seen from the hallway, and the
    hall lantern above it (``lantern``: [x, y, z] in the floor's frame, z above the floor; None:
    the default, centred above the door)."""

    left: tuple[float, float]
    right: tuple[float, float]
    lantern: tuple[float, float, float] | None = None

    @property
    def lantern_xyz(self) -> tuple[float, float, float]:
        """The hall lantern's centre: as given, else centred above the door on the hallway side."""
        if self.lantern is not None:
            return self.lantern
        (cx, cy), (nx, ny) = self.center, self.inward_normal
        return (cx - nx * LANTERN_PROUD_M, cy - ny * LANTERN_PROUD_M, LANTERN_HEIGHT_M)

    @property
    def width_m(self) -> float:
        return math.dist(self.left, self.right)

    @property
    def center(self) -> tuple[float, float]:
        return ((self.left[0] + self.right[0]) / 2, (self.left[1] + self.right[1]) / 2)

    @property
    def inward_normal(self) -> tuple[float, float]:
        """Unit normal pointing into the car: (right - left) turned 90 deg counter-clockwise."""
        dx, dy = self.right[0] - self.left[0], self.right[1] - self.left[1]
        n = math.hypot(dx, dy)
        return (-dy / n, dx / n)

    @property
    def along(self) -> tuple[float, float]:
        """Unit vector from left to right corner."""
        dx, dy = self.right[0] - self.left[0], self.right[1] - self.left[1]
        n = math.hypot(dx, dy)
        return (dx / n, dy / n)

    def car_polygon(self, width_m: float, depth_m: float) -> np.ndarray:
        """(4, 2) corners of the car interior: width centred on the door, depth beyond the line."""
        cx, cy = self.center
        ax, ay = self.along
        nx, ny = self.inward_normal
        h = width_m / 2
        return np.array(
            [
                [cx - ax * h, cy - ay * h],
                [cx + ax * h, cy + ay * h],
                [cx + ax * h + nx * depth_m, cy + ay * h + ny * depth_m],
                [cx - ax * h + nx * depth_m, cy - ay * h + ny * depth_m],
            ]
        )


@dataclass(frozen=True)
class Elevator:
    id: str
    car_width_m: float
    car_depth_m: float
    stops: dict[str, Door]

    def serves(self, floor_id: str) -> bool:
        return floor_id in self.stops


@dataclass
class Floor:
    id: str
    level: int
    map_path: Path
    height_m: float
    features: dict[str, tuple[float, float]] = field(default_factory=dict)
    locations: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    to_reference: SE2 | None = None


@dataclass
class Building:
    name: str
    path: Path
    floor_height_m: float
    pressure_per_floor_pa: float | None
    reference_floor: str
    floors: dict[str, Floor]
    elevators: dict[str, Elevator]
    _maps: dict[str, FloorMap] = field(default_factory=dict, repr=False)

    def floor(self, floor_id: str) -> Floor:
        try:
            return self.floors[floor_id]
        except KeyError:
            raise KeyError(
                f"unknown floor {floor_id!r} in building {self.name!r}; "
                f"floors: {', '.join(self.floors)}"
            ) from None

    def floor_ids_by_level(self) -> list[str]:
        return sorted(self.floors, key=lambda f: self.floors[f].level)

    def load_map(self, floor_id: str) -> FloorMap:
        """The floor's map (loaded once, then cached)."""
        if floor_id not in self._maps:
            self._maps[floor_id] = load_ros_map(self.floor(floor_id).map_path)
        return self._maps[floor_id]

    def features(self, floor_id: str) -> dict[str, tuple[float, float]]:
        """Named alignment points of a floor, elevator door corners included."""
        out = dict(self.floor(floor_id).features)
        for e in self.elevators.values():
            door = e.stops.get(floor_id)
            if door is not None:
                out[f"elevator:{e.id}:left"] = door.left
                out[f"elevator:{e.id}:right"] = door.right
        return out

    def height_of(self, floor_id: str) -> float:
        """Barometric height [m] of a floor above the lowest level (storey heights summed)."""
        f = self.floor(floor_id)
        below = [g for g in self.floors.values() if g.level < f.level]
        lowest = min(g.level for g in self.floors.values())
        # Storeys between the lowest listed floor and this one, each of its own height where known.
        levels = {g.level: g.height_m for g in self.floors.values()}
        return (
            sum(levels.get(lv, self.floor_height_m) for lv in range(lowest, f.level))
            if below
            else 0.0
        )

    def elevators_serving(self, *floor_ids: str) -> list[Elevator]:
        return [e for e in self.elevators.values() if all(e.serves(f) for f in floor_ids)]

    def common_features(self, a: str, b: str) -> tuple[list[str], np.ndarray, np.ndarray]:
        fa, fb = self.features(a), self.features(b)
        names = sorted(set(fa) & set(fb))
        return (
            names,
            np.array([fa[n] for n in names]).reshape(-1, 2),
            np.array([fb[n] for n in names]).reshape(-1, 2),
        )

    def transform_to_reference(self, floor_id: str) -> SE2:
        """Known transform floor -> reference frame: ``to_reference`` if given, else the closed-form
        fit of the common features (identity for the reference floor itself)."""
        f = self.floor(floor_id)
        if floor_id == self.reference_floor:
            return SE2()
        if f.to_reference is not None:
            return f.to_reference
        names, src, dst = self.common_features(floor_id, self.reference_floor)
        if len(names) < 2:
            raise BuildingError(
                [
                    Problem(
                        str(self.path),
                        f"floors.{floor_id}",
                        "fewer than 2 features shared with reference floor "
                        f"{self.reference_floor!r}",
                        "add named features on both floors or give to_reference",
                    )
                ]
            )
        return fit_rigid_2d(src, dst)


# ---------------------------------------------------------------------------------------------
def _num(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))


def _point(v: object, n: int) -> bool:
    return isinstance(v, (list, tuple)) and len(v) == n and all(_num(x) for x in v)


def _mapping(v: object) -> bool:
    return isinstance(v, dict)


def _text_key(k: object) -> bool:
    return isinstance(k, (str, int)) and not isinstance(k, bool)


class _Problems(list):
    """Problems of one building file; ``add(field, message, fix)``."""

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = str(path)

    def add(self, fld: str, msg: str, fix: str) -> None:
        self.append(Problem(self.path, fld, msg, fix))


def _parse(path: Path) -> tuple[Building | None, list[Problem]]:
    try:
        raw = read_yaml(path, "building file", "-")
    except BuildingError as exc:
        return None, exc.problems
    problems = _Problems(path)
    if not _mapping(raw):
        problems.add("-", "top level is not a mapping", "see ARCHITECTURE section 4 for the format")
        return None, problems
    name = raw.get("name")
    if not isinstance(name, str) or not name or any(ch in name for ch in "/*$#?@ "):
        problems.add(
            "name",
            f"missing or invalid building id {name!r}",
            "give `name:` letters, digits, '_' or '-'",
        )
        name = str(name or "building")
    fh = raw.get("floor_height_m", 4.0)
    if not _num(fh) or fh <= 0:
        problems.add(
            "floor_height_m", f"must be a positive number, got {fh!r}", "e.g. floor_height_m: 4.0"
        )
        fh = 4.0
    ppf = raw.get("pressure_per_floor_pa")
    if ppf is not None and (not _num(ppf) or ppf <= 0):
        problems.add(
            "pressure_per_floor_pa",
            f"must be a positive number, got {ppf!r}",
            "about 48 for a 4 m storey, or leave it out",
        )
        ppf = None
    floors = _parse_floors(path, raw.get("floors"), float(fh), problems)
    ref = raw.get("reference_floor")
    if ref is not None and not _text_key(ref):
        problems.add(
            "reference_floor",
            f"must be a floor id, got {ref!r}",
            "give the id of one floor, e.g. '3'",
        )
        ref = None
    ref = next(iter(floors), "") if ref is None else str(ref)
    if floors and ref not in floors:
        problems.add(
            "reference_floor", f"unknown floor {ref!r}", f"use one of: {', '.join(floors)}"
        )
        ref = next(iter(floors))
    elevators = _parse_elevators(raw.get("elevators"), floors, problems)
    b = Building(name, path, float(fh), None if ppf is None else float(ppf), ref, floors, elevators)
    return b, list(problems)


def _parse_floors(
    path: Path, raw_floors: object, fh: float, problems: _Problems
) -> dict[str, Floor]:
    floors: dict[str, Floor] = {}
    if not isinstance(raw_floors, list) or not raw_floors:
        problems.add("floors", "missing or empty", "list every floor with id, level and map")
        return floors
    levels: dict[int, str] = {}
    for i, rf in enumerate(raw_floors):
        where = f"floors[{i}]"
        if not _mapping(rf):
            problems.add(where, "not a mapping", "give id, level and map")
            continue
        fid = _floor_id(rf.get("id"), where, problems)
        if fid is None:
            continue
        where = f"floors[{fid}]"
        if fid in floors:
            problems.add(f"{where}.id", "duplicate floor id", "give every floor its own id")
            continue
        level = _floor_level(rf.get("level"), where, levels, problems)
        levels[level] = fid
        floors[fid] = _parse_floor(path, rf, fid, level, where, fh, problems)
    return floors


def _floor_id(fid: object, where: str, problems: _Problems) -> str | None:
    """A floor's id as a string (an integer id is taken as its digits); None if unusable."""
    if isinstance(fid, int) and not isinstance(fid, bool):
        fid = str(fid)
    if not isinstance(fid, str) or not fid or any(ch in fid for ch in "/*$#?@ "):
        problems.add(
            f"{where}.id",
            f"missing or invalid floor id {fid!r}",
            "use a quoted string such as '3'",
        )
        return None
    return fid


def _floor_level(level: object, where: str, levels: dict[int, str], problems: _Problems) -> int:
    """A floor's storey index (0 if unusable); a level already taken is a problem too."""
    if not isinstance(level, int) or isinstance(level, bool):
        problems.add(
            f"{where}.level", f"must be an integer storey index, got {level!r}", "e.g. level: 3"
        )
        return 0
    if level in levels:
        problems.add(
            f"{where}.level",
            f"level {level} already used by floor {levels[level]!r}",
            "give each floor its own level",
        )
    return level


def _parse_floor(
    path: Path, rf: dict, fid: str, level: int, where: str, fh: float, problems: _Problems
) -> Floor:
    """One floor entry past its id and level: map, features, locations, to_reference, height."""
    m = rf.get("map")
    if not isinstance(m, str) or not m:
        problems.add(
            f"{where}.map",
            "missing",
            "give the path of the floor's map_server yaml, relative to the building file",
        )
        m = ""
    feats = _points(
        rf.get("features"),
        2,
        f"{where}.features",
        "[x, y]",
        "give two numbers in metres",
        problems,
    )
    locs = _points(
        rf.get("locations"),
        3,
        f"{where}.locations",
        "[x, y, yaw]",
        "give x, y in metres and yaw in radians",
        problems,
    )
    to_ref = _to_reference(rf.get("to_reference"), where, problems)
    h = rf.get("height_m", fh)
    if not _num(h) or h <= 0:
        problems.add(
            f"{where}.height_m",
            f"must be positive, got {h!r}",
            "leave it out to use floor_height_m",
        )
        h = fh
    return Floor(fid, int(level), (path.parent / m) if m else Path(), float(h), feats, locs, to_ref)  # type: ignore[arg-type]


def _to_reference(tr: object, where: str, problems: _Problems) -> SE2 | None:
    """A floor's given transform into the reference floor's frame, if any."""
    if tr is None:
        return None
    if not _mapping(tr) or not all(_num(tr.get(k)) for k in ("x", "y", "yaw")):
        problems.add(
            f"{where}.to_reference",
            f"must be {{x, y, yaw}}, got {tr!r}",
            "e.g. {x: 1.0, y: -2.0, yaw: 0.05} or leave it out",
        )
        return None
    return SE2(float(tr["x"]), float(tr["y"]), float(tr["yaw"]))


def _points(raw: object, n: int, where: str, shape: str, fix: str, problems: _Problems) -> dict:
    """A mapping of name -> n numbers (features, locations); anything else is a problem."""
    if raw is None:
        return {}
    if not _mapping(raw):
        problems.add(
            where,
            f"must be a mapping of name: {shape}, got {type(raw).__name__}",
            f"write `name: {shape}` lines",
        )
        return {}
    out = {}
    for k, v in raw.items():
        if not _text_key(k):
            problems.add(where, f"name {k!r} is not a name", "use names such as office_302")
        elif not _point(v, n):
            problems.add(f"{where}.{k}", f"must be {shape}, got {v!r}", fix)
        else:
            out[str(k)] = tuple(float(x) for x in v)
    return out


def _parse_elevators(
    raw: object, floors: dict[str, Floor], problems: _Problems
) -> dict[str, Elevator]:
    elevators: dict[str, Elevator] = {}
    if raw is not None and not isinstance(raw, list):
        problems.add(
            "elevators",
            f"must be a list, got {type(raw).__name__}",
            "list each elevator with id, car size and stops",
        )
        return elevators
    for i, re_ in enumerate(raw or []):
        where = f"elevators[{i}]"
        if not _mapping(re_) or not isinstance(re_.get("id"), str) or not re_["id"]:
            problems.add(f"{where}.id", "missing elevator id", "give `id:` e.g. east")
            continue
        eid = re_["id"]
        where = f"elevators[{eid}]"
        if eid in elevators:
            problems.add(f"{where}.id", "duplicate elevator id", "give every elevator its own id")
            continue
        w, d = re_.get("car_width_m", 2.0), re_.get("car_depth_m", 2.0)
        if not (_num(w) and _num(d) and w > 0 and d > 0):
            problems.add(
                f"{where}.car_width_m/car_depth_m",
                f"must be positive numbers, got {w!r}, {d!r}",
                "measure the car inside, in metres",
            )
            w, d = 2.0, 2.0
        elevators[eid] = Elevator(
            eid, float(w), float(d), _parse_stops(re_.get("stops"), where, floors, problems)
        )
    return elevators


def _parse_stops(
    raw: object, where: str, floors: dict[str, Floor], problems: _Problems
) -> dict[str, Door]:
    stops: dict[str, Door] = {}
    if not _mapping(raw) or not raw:
        problems.add(
            f"{where}.stops", "missing or empty", "list each served floor with its door corners"
        )
        return stops
    for sf, stop in raw.items():
        sf = str(sf)
        sw = f"{where}.stops.{sf}"
        if sf not in floors:
            problems.add(
                sw, f"unknown floor {sf!r}", f"use one of: {', '.join(floors) or '(no floors)'}"
            )
            continue
        door = stop.get("door") if _mapping(stop) else None
        if not (isinstance(door, list) and len(door) == 2 and all(_point(c, 2) for c in door)):
            problems.add(
                f"{sw}.door",
                f"must be [[x, y], [x, y]] (left, right), got {door!r}",
                "give the two door corners seen from the hallway",
            )
            continue
        dd = Door((float(door[0][0]), float(door[0][1])), (float(door[1][0]), float(door[1][1])))
        if dd.width_m < 0.5 or dd.width_m > 5.0:
            problems.add(
                f"{sw}.door",
                f"door width {dd.width_m:.2f} m is implausible",
                "check the corner coordinates (metres, floor frame)",
            )
            continue
        lantern, problem = _lantern(stop.get("lantern"), dd)
        if problem:
            problems.add(
                f"{sw}.lantern",
                problem,
                "give [x, y, z]: floor-frame metres, z above the floor "
                "(or leave it out: above the door)",
            )
        stops[sf] = Door(dd.left, dd.right, lantern)
    return stops


def _lantern(v: object, door: Door) -> tuple[tuple[float, float, float] | None, str]:
    """A stop's ``lantern`` field: (position or None, problem or "")."""
    if v is None:
        return None, ""
    if not _point(v, 3):
        return None, f"must be [x, y, z], got {v!r}"
    x, y, z = (float(c) for c in v)  # type: ignore[union-attr]
    if not 0.5 <= z <= 4.0:
        return None, f"height z = {z:.2f} m is implausible (hall lanterns hang 1.8-2.6 m up)"
    off = math.dist((x, y), door.center)
    if off > LANTERN_MAX_OFFSET_M:
        return None, f"{off:.1f} m from its door's centre (more than {LANTERN_MAX_OFFSET_M} m)"
    return (x, y, z), ""


def load_building(path: str | Path) -> Building:
    """Parse and validate a building file (its maps load lazily); raises BuildingError."""
    b, problems = _parse(Path(path))
    if problems or b is None:
        raise BuildingError(problems)
    return b
