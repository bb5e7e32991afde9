"""ROS map_server maps. ``load_ros_map(yaml)`` reads a map_server YAML + PGM/PNG into a
``FloorMap`` whose grid follows the ROS OccupancyGrid convention (row 0 at the bottom, -1
unknown, 0..100).

Whatever the files hold, loading either succeeds or raises ``BuildingError`` naming the file,
the field and a fix: every field is type-checked before use, and an image's size is checked
from its header, before any pixel is decoded, against ``MAX_MAP_CELLS``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from shared.msgs.maps import MAX_MAP_CELLS


class BuildingError(ValueError):
    """A building file or map that cannot be used; ``problems`` lists every finding."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = problems
        super().__init__("\n".join(str(p) for p in problems))


@dataclass(frozen=True)
class Problem:
    file: str
    field: str
    message: str
    fix: str
    severity: str = "error"  # "error" makes `building check` fail; "warning" is only reported

    def __str__(self) -> str:
        tag = "" if self.severity == "error" else f"{self.severity}: "
        return f"{self.file}: {self.field}: {tag}{self.message} (fix: {self.fix})"


# ---------------------------------------------------------------------------------------------
# ROS maps
@dataclass
class FloorMap:
    """An occupancy grid in one floor's own map frame.

    ``grid[r, c]``: -1 unknown, 0 free .. 100 occupied. Row 0 is the bottom edge (y = origin y);
    cell (r, c) spans
    x in [ox + c*res, ox + (c+1)*res), y in [oy + r*res, oy + (r+1)*res) (origin yaw 0 assumed by
    the helpers; a non-zero origin yaw is kept in ``origin`` for completeness).
    """

    grid: np.ndarray
    resolution_m: float
    origin: tuple[float, float, float]
    source: str = ""

    @property
    def height(self) -> int:
        return int(self.grid.shape[0])

    @property
    def width(self) -> int:
        return int(self.grid.shape[1])

    def occupied(self, threshold: int = 65) -> np.ndarray:
        return self.grid >= threshold

    def free(self) -> np.ndarray:
        return (self.grid >= 0) & (self.grid < 20)

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) world points -> (..., 2) integer (row, col); may fall outside the grid."""
        xy = np.asarray(xy, float)
        col = np.floor((xy[..., 0] - self.origin[0]) / self.resolution_m).astype(int)
        row = np.floor((xy[..., 1] - self.origin[1]) / self.resolution_m).astype(int)
        return np.stack([row, col], axis=-1)

    def cell_to_world(self, rc: np.ndarray) -> np.ndarray:
        """(..., 2) (row, col) -> (..., 2) world centres of the cells."""
        rc = np.asarray(rc, float)
        x = self.origin[0] + (rc[..., 1] + 0.5) * self.resolution_m
        y = self.origin[1] + (rc[..., 0] + 0.5) * self.resolution_m
        return np.stack([x, y], axis=-1)

    def in_bounds(self, rc: np.ndarray) -> np.ndarray:
        rc = np.asarray(rc)
        return (
            (rc[..., 0] >= 0)
            & (rc[..., 0] < self.height)
            & (rc[..., 1] >= 0)
            & (rc[..., 1] < self.width)
        )

    def value_at(self, x: float, y: float) -> int:
        """Cell value at a world point; -1 outside the grid."""
        r, c = self.world_to_cell(np.array([x, y]))
        if 0 <= r < self.height and 0 <= c < self.width:
            return int(self.grid[r, c])
        return -1

    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the grid in its frame."""
        ox, oy = self.origin[0], self.origin[1]
        return (ox, ox + self.width * self.resolution_m, oy, oy + self.height * self.resolution_m)


class _ImageTooLarge(ValueError):
    pass


def _read_image(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Image as (gray uint8 array top row first, alpha or None); raises _ImageTooLarge before
    decoding an image of more than MAX_MAP_CELLS pixels."""
    from PIL import Image

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # our own limit is lower
        try:
            im = Image.open(path)
        except Image.DecompressionBombError as exc:
            claim = str(exc).split(" exceeds")[0]  # "Image size (400000000 pixels)"
            raise _ImageTooLarge(
                f"{claim}: more than the {MAX_MAP_CELLS} cells a map may have"
            ) from None
    with im:
        w, h = im.size
        if w * h > MAX_MAP_CELLS:
            raise _ImageTooLarge(
                f"image is {w} x {h} pixels, more than the {MAX_MAP_CELLS} cells a map may have"
            )
        alpha = None
        if im.mode in ("RGBA", "LA") or (im.mode == "P" and "transparency" in im.info):
            rgba = im.convert("RGBA")
            alpha = np.asarray(rgba)[..., 3]
            gray = np.asarray(rgba.convert("L"))
        elif im.mode in ("I;16", "I"):
            gray = (np.asarray(im).astype(np.float64) / 256.0).clip(0, 255).astype(np.uint8)
        else:
            gray = np.asarray(im.convert("L"))
    return np.array(gray, dtype=np.uint8), alpha


def occupancy_from_image(
    gray: np.ndarray,
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
    mode: str = "trinary",
    alpha: np.ndarray | None = None,
) -> np.ndarray:
    """Pixel values (top row first) -> ROS OccupancyGrid values (bottom row first), as map_server.

    p = (255 - v) / 255 (or v / 255 with negate). trinary: p > occ -> 100, p < free -> 0, else -1.
    scale: as trinary but in-between values map linearly to 1..99. raw: the pixel value itself.
    A fully transparent pixel is unknown in trinary and scale modes.
    """
    v = gray.astype(np.float64)
    if mode == "raw":
        out = gray.astype(np.int16)
        out = np.where(out > 100, -1, out).astype(np.int8)
        return np.flipud(out).copy()
    p = v / 255.0 if negate else (255.0 - v) / 255.0
    out = np.full(gray.shape, -1, dtype=np.int8)
    occ = p > occupied_thresh
    fre = p < free_thresh
    out[occ] = 100
    out[fre] = 0
    if mode == "scale":
        mid = ~occ & ~fre
        scaled = np.rint(99.0 * (p - free_thresh) / (occupied_thresh - free_thresh)).clip(1, 99)
        out[mid] = scaled[mid].astype(np.int8)
    elif mode != "trinary":
        raise ValueError(f"unknown map mode {mode!r}: use trinary, scale or raw")
    if alpha is not None:
        out[alpha == 0] = -1
    return np.flipud(out).copy()


def _number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))


def read_yaml(path: Path, what: str, fld: str) -> object:
    """The YAML document in ``path`` (a ``what``); BuildingError naming ``fld`` when the file
    cannot be read or parsed."""

    def bad(msg: str, fix: str) -> BuildingError:
        return BuildingError([Problem(str(path), fld, msg, fix)])

    try:
        text = path.read_text()
    except FileNotFoundError:
        raise bad(
            f"{what} not found", "check the path (a map's is relative to the building file)"
        ) from None
    except IsADirectoryError:
        raise bad(f"is a folder, not a {what}", f"give the {what} inside it") from None
    except (OSError, ValueError) as exc:  # unreadable, not text, a NUL in the path
        raise bad(f"cannot read the {what}: {exc}", f"give a readable {what}") from None
    try:
        return yaml.safe_load(text)
    except (
        yaml.YAMLError,
        ValueError,
        TypeError,
        RecursionError,
    ) as exc:  # bad syntax or a bad tag value
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise bad(f"not valid YAML: {first}", "fix the YAML syntax") from None


def _read_meta(path: Path) -> dict:
    meta = read_yaml(path, "map yaml", "map")
    if not isinstance(meta, dict):
        raise BuildingError(
            [
                Problem(
                    str(path),
                    "map",
                    "map yaml is not a mapping",
                    "use map_server's format (image, resolution, origin, ...)",
                )
            ]
        )
    return meta


def _map_params(
    path: Path, meta: dict
) -> tuple[float, tuple[float, float, float], bool, float, float, str]:
    """resolution, origin, negate, occupied and free thresholds, mode; every problem at once."""
    problems: list[Problem] = []

    def need(ok: bool, fld: str, msg: str, fix: str) -> None:
        if not ok:
            problems.append(Problem(str(path), fld, msg, fix))

    for key in ("image", "resolution", "origin"):
        need(key in meta, key, "missing", f"add `{key}:` as map_server defines it")
    res, origin = meta.get("resolution", 0.05), meta.get("origin", [0.0, 0.0, 0.0])
    need(
        _number(res) and res > 0,
        "resolution",
        f"must be a positive number, got {res!r}",
        "give the cell size in metres, e.g. 0.05",
    )
    need(
        isinstance(origin, list) and len(origin) == 3 and all(_number(v) for v in origin),
        "origin",
        f"must be [x, y, yaw], got {origin!r}",
        "e.g. origin: [-10.0, -5.0, 0.0]",
    )
    image = meta.get("image", "map.pgm")
    need(
        isinstance(image, str) and bool(image),
        "image",
        f"must be a file name, got {image!r}",
        "e.g. image: 3.pgm",
    )
    negate = meta.get("negate", 0)
    need(
        negate in (0, 1) or isinstance(negate, bool),
        "negate",
        f"must be 0 or 1, got {negate!r}",
        "use negate: 0 (black = occupied)",
    )
    occ_t, free_t = meta.get("occupied_thresh", 0.65), meta.get("free_thresh", 0.196)
    for fld, v in (("occupied_thresh", occ_t), ("free_thresh", free_t)):
        need(_number(v), fld, f"must be a number in [0, 1], got {v!r}", "use 0.196 and 0.65")
    if _number(occ_t) and _number(free_t):
        need(
            0.0 <= free_t < occ_t <= 1.0,
            "occupied_thresh/free_thresh",
            f"need 0 <= free ({free_t}) < occupied ({occ_t}) <= 1",
            "use 0.196 and 0.65",
        )
    mode = meta.get("mode", "trinary")
    need(
        mode in ("trinary", "scale", "raw"),
        "mode",
        f"unknown map mode {mode!r}",
        "use trinary, scale or raw",
    )
    if problems:
        raise BuildingError(problems)
    return (
        float(res),
        tuple(float(v) for v in origin),
        bool(negate),
        float(occ_t),
        float(free_t),
        mode,
    )  # type: ignore[return-value]


def load_ros_map(yaml_path: str | Path) -> FloorMap:
    """Load a ROS map_server YAML (+ its PGM/PNG image). Raises BuildingError naming the problem."""
    path = Path(yaml_path)
    meta = _read_meta(path)
    res, origin, negate, occ_t, free_t, mode = _map_params(path, meta)
    image = path.parent / meta["image"]

    def bad(msg: str, fix: str) -> BuildingError:
        return BuildingError([Problem(str(path), "image", msg, fix)])

    try:
        gray, alpha = _read_image(image)
    except FileNotFoundError:
        raise bad(
            f"image {image} not found", "put the PGM/PNG beside the yaml or fix `image:`"
        ) from None
    except _ImageTooLarge as exc:
        raise bad(
            f"{image}: {exc}", "crop the map to the building, or save it at a coarser resolution"
        ) from None
    except (
        OSError,
        ValueError,
        SyntaxError,
        EOFError,
        MemoryError,
    ) as exc:  # PIL's ways of saying "not an image"
        raise bad(f"cannot read image {image}: {exc}", "re-export the map as PGM or PNG") from None
    grid = occupancy_from_image(gray, negate, occ_t, free_t, mode, alpha)
    return FloorMap(grid=grid, resolution_m=res, origin=origin, source=str(path))


def save_ros_map(fmap: FloorMap, yaml_path: str | Path) -> None:
    """Write a FloorMap as map_server YAML + PGM (trinary: 0 black, 254 white, 205 unknown)."""
    from PIL import Image

    path = Path(yaml_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    img = np.full(fmap.grid.shape, 205, np.uint8)
    img[fmap.grid == 0] = 254
    img[fmap.grid >= 65] = 0
    pgm = path.with_suffix(".pgm")
    Image.fromarray(np.flipud(img)).save(pgm)
    meta = {
        "image": pgm.name,
        "resolution": float(fmap.resolution_m),
        "origin": [float(v) for v in fmap.origin],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    path.write_text(yaml.safe_dump(meta, sort_keys=False))
