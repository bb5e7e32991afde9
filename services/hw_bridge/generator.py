"""Synthetic office buildings for the simulator (``liftnav building generate``).

A building is laid out once in a building frame: a double-loaded corridor (offices on both
sides) with an elevator lobby in the middle, two elevator shafts (``A``, ``B``) opening onto the
corridor and a stair core behind them. Every floor re-draws the offices (random widths,
doorways and furniture) around the same core, as real office floors differ above one another.

Each floor's occupancy grid is then resampled into its own map frame, offset by a random rigid
transform, as separate SLAM runs leave them; maps look like a SLAM map made with the elevator
doors closed: the door line is a wall and the shaft behind it unknown, never seen (the simulator
carves the car itself). ``building.yaml`` carries door corners, features and locations in each
floor's own frame but no ``to_reference``; the true floor -> reference-floor transforms go to
``sim_truth.yaml`` (``floors: {<id>: {x, y, yaw}}``) for the simulator and for tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from scipy import ndimage

from shared.building import FloorMap, save_ros_map
from shared.geometry import SE2

RES_M = 0.05
SIZE_M = (44.0, 18.0)  # building footprint in its own frame [m]
CORRIDOR_Y_M = (7.2, 9.6)  # corridor between the office rows
OUTER_WALL_M = 0.2
CORRIDOR_WALL_M = 0.15
ROOM_WALL_M = 0.1
LOBBY_X_M = (18.0, 25.6)  # south of the corridor: open lobby opposite the elevators
CORE_X_M = (18.6, 24.6)  # north of the corridor: shafts and stairs
SHAFTS = {"A": 19.0, "B": 22.0}  # shaft west edge [m]; shafts are 2.2 m wide and 2.2 m deep
SHAFT_W_M = 2.2
DOOR_W_M = 1.0
CAR_W_M, CAR_D_M = 2.0, 1.6  # a 1275-1600 kg office car (ISO 4190: 2.0 x 1.4 .. 2.1 x 1.6)
DOOR_Y_M = CORRIDOR_Y_M[1]  # door line = the corridor's north face
# An office is named only if its pose joins the lobby, in the floor's map, through cells this far
# from anything not free (the robot's inscribed 0.32 m and the planner's coarser cells): a desk
# placed across a room can cut an office off. Conservative: a few reachable offices go too.
REACH_CLEARANCE_M = 0.37
FEATURES_B = {  # fixed structure seen on every floor [m], building frame
    "core_sw": (CORE_X_M[0], DOOR_Y_M),
    "core_se": (CORE_X_M[1], DOOR_Y_M),
    "lobby_sw": (LOBBY_X_M[0], 5.0),
    "lobby_se": (LOBBY_X_M[1], 5.0),
    "corridor_w_end": (OUTER_WALL_M, 8.4),
    "corridor_e_end": (SIZE_M[0] - OUTER_WALL_M, 8.4),
}


@dataclass
class _Plan:
    """One floor in the building frame: occupancy raster and the named places."""

    grid: np.ndarray  # int8 (rows bottom-first), origin (-1, -1), RES_M
    rooms: list[tuple[float, float, float]] = field(default_factory=list)  # office (x, y, yaw)


class _Raster:
    def __init__(self) -> None:
        self.ox, self.oy = -1.0, -1.0
        w = int(round((SIZE_M[0] + 2) / RES_M))
        h = int(round((SIZE_M[1] + 2) / RES_M))
        self.g = np.full((h, w), -1, np.int8)

    def rect(self, x0: float, y0: float, x1: float, y1: float, value: int) -> None:
        """Fill cells whose centres lie in [x0, x1] x [y0, y1]."""
        c0 = int(math.ceil((min(x0, x1) - self.ox) / RES_M - 0.5))
        c1 = int(math.floor((max(x0, x1) - self.ox) / RES_M - 0.5))
        r0 = int(math.ceil((min(y0, y1) - self.oy) / RES_M - 0.5))
        r1 = int(math.floor((max(y0, y1) - self.oy) / RES_M - 0.5))
        self.g[max(r0, 0) : r1 + 1, max(c0, 0) : c1 + 1] = value

    def free_disc(self, x: float, y: float, r: float) -> bool:
        c = int((x - self.ox) / RES_M)
        rr = int((y - self.oy) / RES_M)
        k = int(math.ceil(r / RES_M))
        win = self.g[rr - k : rr + k + 1, c - k : c + k + 1]
        return win.size > 0 and bool((win == 0).all())


def _split(x0: float, x1: float, rng: np.random.Generator) -> list[tuple[float, float]]:
    """Split [x0, x1] into rooms about 3.2-5.0 m wide (the remainder is shared by the last two)."""
    out, x = [], x0
    while x1 - x > 8.2:
        w = float(rng.uniform(3.2, 5.0))
        out.append((x, x + w))
        x += w
    if x1 - x > 5.5:
        out.append((x, (x + x1) / 2))
        x = (x + x1) / 2
    out.append((x, x1))
    return out


def _office_row(
    r: _Raster,
    spans: list[tuple[float, float]],
    y_far: float,
    y_wall: float,
    side: int,
    rng: np.random.Generator,
    rooms: list[tuple[float, float, float]],
) -> None:
    """Offices between the far wall (y_far) and the corridor wall (y_wall); side +1 north,
    -1 south."""
    ylo, yhi = sorted((y_far, y_wall))
    for a, b in spans:
        for x0, x1 in _split(a, b, rng):
            r.rect(x1 - ROOM_WALL_M / 2, ylo, x1 + ROOM_WALL_M / 2, yhi, 100)  # partition
            dx = float(rng.uniform(x0 + 0.35, x1 - 1.25))
            door_y0, door_y1 = sorted((y_wall, y_wall - side * CORRIDOR_WALL_M))
            r.rect(dx, door_y0 - 0.05, dx + 0.9, door_y1 + 0.05, 0)  # doorway
            # Furniture along the far and side walls (desks, cabinets), clear of the doorway.
            for _ in range(int(rng.integers(2, 5))):
                w, d = (1.2, 0.6) if rng.random() < 0.6 else (0.5, 0.45)
                fx = float(rng.uniform(x0 + 0.2, max(x0 + 0.25, x1 - w - 0.2)))
                if abs(side) and rng.random() < 0.7:
                    fy = y_far - side * (0.05 + d) if side > 0 else y_far + 0.05
                else:
                    fy = float(rng.uniform(ylo + 1.0, yhi - 2.0))
                if fx + w > dx - 0.4 and fx < dx + 1.3 and abs(fy - y_wall) < 2.2:
                    continue
                r.rect(fx, fy, fx + w, fy + d, 100)
            # The office's named pose: a free spot near the room centre, facing the doorway.
            cx, cy = (x0 + x1) / 2, (ylo + yhi) / 2
            for k in range(40):
                px = cx + (rng.uniform(-1.0, 1.0) if k else 0.0)
                py = cy + (rng.uniform(-1.5, 1.5) if k else 0.0)
                if r.free_disc(px, py, 0.45):
                    rooms.append((float(px), float(py), math.atan2(y_wall - py, dx + 0.45 - px)))
                    break


def _plan_floor(rng: np.random.Generator) -> _Plan:
    r = _Raster()
    W, H = SIZE_M
    r.rect(0, 0, W, H, 100)
    r.rect(OUTER_WALL_M, OUTER_WALL_M, W - OUTER_WALL_M, H - OUTER_WALL_M, 0)
    yc0, yc1 = CORRIDOR_Y_M
    r.rect(OUTER_WALL_M, yc0 - CORRIDOR_WALL_M, W - OUTER_WALL_M, yc0, 100)
    r.rect(OUTER_WALL_M, yc1, W - OUTER_WALL_M, yc1 + CORRIDOR_WALL_M, 100)
    r.rect(LOBBY_X_M[0], 5.0, LOBBY_X_M[1], yc0, 0)  # lobby opening
    r.rect(LOBBY_X_M[0] - ROOM_WALL_M, OUTER_WALL_M, LOBBY_X_M[0], 5.0, 100)
    r.rect(LOBBY_X_M[1], OUTER_WALL_M, LOBBY_X_M[1] + ROOM_WALL_M, 5.0, 100)
    r.rect(LOBBY_X_M[0] - ROOM_WALL_M, 5.0 - ROOM_WALL_M, LOBBY_X_M[1] + ROOM_WALL_M, 5.0, 100)
    # Shafts + stair core: walls only, unknown inside, as a SLAM map records a wall it never saw
    # behind (a solid block would be a sink for AMCL's likelihood field: scan points pushed into
    # it still score as hits, so nothing holds the pose off the elevator wall).
    r.rect(CORE_X_M[0], yc1, CORE_X_M[1], H - OUTER_WALL_M, 100)
    r.rect(
        CORE_X_M[0] + CORRIDOR_WALL_M,
        yc1 + CORRIDOR_WALL_M,
        CORE_X_M[1] - CORRIDOR_WALL_M,
        H - OUTER_WALL_M - CORRIDOR_WALL_M,
        -1,
    )
    rooms: list[tuple[float, float, float]] = []
    south = [
        (OUTER_WALL_M, LOBBY_X_M[0] - ROOM_WALL_M),
        (LOBBY_X_M[1] + ROOM_WALL_M, W - OUTER_WALL_M),
    ]
    north = [(OUTER_WALL_M, CORE_X_M[0]), (CORE_X_M[1], W - OUTER_WALL_M)]
    _office_row(r, south, OUTER_WALL_M, yc0 - CORRIDOR_WALL_M, -1, rng, rooms)
    _office_row(r, north, H - OUTER_WALL_M, yc1 + CORRIDOR_WALL_M, +1, rng, rooms)
    r.rect(LOBBY_X_M[0] - ROOM_WALL_M, 5.0 - ROOM_WALL_M, LOBBY_X_M[1] + ROOM_WALL_M, 5.0, 100)
    kx = (LOBBY_X_M[0] + LOBBY_X_M[1]) / 2 - 0.5
    r.rect(kx, 5.0 - ROOM_WALL_M - 0.05, kx + 1.0, 5.05, 0)  # kitchen doorway off the lobby
    r.rect(
        LOBBY_X_M[0] + 0.3, OUTER_WALL_M + 0.05, LOBBY_X_M[0] + 3.3, OUTER_WALL_M + 0.7, 100
    )  # kitchen counter
    # Corridor clutter: bins and plant pots against the walls, away from doorways and the lobby.
    for _ in range(int(rng.integers(3, 7))):
        x = float(rng.uniform(1.0, W - 1.5))
        if LOBBY_X_M[0] - 1.0 < x < LOBBY_X_M[1] + 1.0:
            continue
        y = yc0 + 0.02 if rng.random() < 0.5 else yc1 - 0.42
        if r.free_disc(x + 0.2, y + 0.2, 0.5):
            r.rect(x, y, x + 0.4, y + 0.4, 100)
    return _Plan(r.g, rooms)


def doors_b() -> dict[str, tuple[tuple[float, float], tuple[float, float]]]:
    """Door corners (left, right seen from the corridor) of each elevator, building frame."""
    out = {}
    for eid, x0 in SHAFTS.items():
        c = x0 + SHAFT_W_M / 2
        out[eid] = ((c - DOOR_W_M / 2, DOOR_Y_M), (c + DOOR_W_M / 2, DOOR_Y_M))
    return out


def _resample(grid_b: np.ndarray, t_fb: SE2) -> FloorMap:
    """The building-frame raster seen in a floor frame where p_B = t_fb(p_floor).

    A floor cell is occupied if any of four sub-samples is, so thin walls stay closed."""
    hb, wb = grid_b.shape
    corners_b = np.array(
        [[-1.0, -1.0], [SIZE_M[0] + 1, -1.0], [SIZE_M[0] + 1, SIZE_M[1] + 1], [-1.0, SIZE_M[1] + 1]]
    )
    cf = t_fb.inverse().apply(corners_b)
    ox = math.floor(cf[:, 0].min() / RES_M) * RES_M
    oy = math.floor(cf[:, 1].min() / RES_M) * RES_M
    w = int(math.ceil((cf[:, 0].max() - ox) / RES_M))
    h = int(math.ceil((cf[:, 1].max() - oy) / RES_M))
    cols = ox + (np.arange(w) + 0.5) * RES_M
    rows = oy + (np.arange(h) + 0.5) * RES_M

    def sample(dx: float, dy: float) -> np.ndarray:
        px, py = np.meshgrid(cols + dx * RES_M, rows + dy * RES_M)
        q = t_fb.apply(np.stack([px, py], axis=-1))
        c = np.floor((q[..., 0] + 1.0) / RES_M).astype(np.int64)
        r = np.floor((q[..., 1] + 1.0) / RES_M).astype(np.int64)
        ok = (c >= 0) & (c < wb) & (r >= 0) & (r < hb)
        out = np.full((h, w), -1, np.int8)
        out[ok] = grid_b[r[ok], c[ok]]
        return out

    grid = sample(0.0, 0.0)
    for dx, dy in ((-0.3, -0.3), (0.3, -0.3), (-0.3, 0.3), (0.3, 0.3)):
        grid[sample(dx, dy) == 100] = 100
    return FloorMap(grid=grid, resolution_m=RES_M, origin=(float(ox), float(oy), 0.0))


def _reach_labels(fmap: FloorMap):
    """(x, y) in the floor frame -> the label of its region of cells ``REACH_CLEARANCE_M`` clear of
    everything not free (0 for none): two places with one label are joined for the robot."""
    k = int(math.ceil(REACH_CLEARANCE_M / fmap.resolution_m))
    yy, xx = np.mgrid[-k : k + 1, -k : k + 1]
    labels, _ = ndimage.label(
        ~ndimage.binary_dilation(fmap.grid != 0, structure=xx**2 + yy**2 <= k * k)
    )

    def at(x: float, y: float) -> int:
        r, c = (
            int((y - fmap.origin[1]) / fmap.resolution_m),
            int((x - fmap.origin[0]) / fmap.resolution_m),
        )
        return int(labels[r, c]) if 0 <= r < labels.shape[0] and 0 <= c < labels.shape[1] else 0

    return at


def generate_building(
    out_dir: str | Path,
    floors: int = 10,
    seed: int = 0,
    name: str = "office",
    max_yaw_deg: float = 30.0,
    max_shift_m: float = 12.0,
) -> Path:
    """Write ``out_dir/building.yaml``, ``maps/<id>/<id>.{yaml,pgm}`` and ``sim_truth.yaml``;
    return the building path."""
    if not 1 <= floors <= 99:
        raise ValueError(f"floors must be in 1..99, got {floors}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    ids = [str(i) for i in range(1, floors + 1)]
    to_b: dict[str, SE2] = {}
    floor_entries = []
    stops: dict[str, dict] = {eid: {} for eid in SHAFTS}
    for fid in ids:
        plan = _plan_floor(rng)
        t_fb = SE2(
            float(rng.uniform(-max_shift_m, max_shift_m)),
            float(rng.uniform(-max_shift_m, max_shift_m)),
            math.radians(float(rng.uniform(-max_yaw_deg, max_yaw_deg))),
        )
        to_b[fid] = t_fb
        fmap = _resample(plan.grid, t_fb)
        save_ros_map(fmap, out / "maps" / fid / f"{fid}.yaml")
        floor_entries.append(_floor_entry(fid, plan, fmap, t_fb.inverse(), stops))
    building = {
        "name": name,
        "floor_height_m": 4.0,
        "pressure_per_floor_pa": 48.0,
        "reference_floor": ids[0],
        "floors": floor_entries,
        "elevators": [
            {"id": eid, "car_width_m": CAR_W_M, "car_depth_m": CAR_D_M, "stops": stops[eid]}
            for eid in SHAFTS
        ],
    }
    path = out / "building.yaml"
    path.write_text(
        "# Synthetic office building: liftnav building generate "
        f"--floors {floors} --seed {seed}\n"
        + yaml.safe_dump(building, sort_keys=False, default_flow_style=None)
    )
    ref_inv = to_b[ids[0]].inverse()
    truth = {
        "building": name,
        "reference_floor": ids[0],
        "seed": seed,
        "floors": {fid: _se2_dict(ref_inv @ to_b[fid]) for fid in ids},
    }
    (out / "sim_truth.yaml").write_text(
        "# floor frame -> reference-floor frame, true transforms (not for the robot)\n"
        + yaml.safe_dump(truth, sort_keys=False)
    )
    return path


def _floor_entry(fid: str, plan: _Plan, fmap: FloorMap, inv: SE2, stops: dict) -> dict:
    """building.yaml's entry for floor ``fid`` (features and locations in its own frame, ``inv``
    taking building-frame points there); adds its elevator doors to ``stops``."""

    def pt(p: tuple[float, float]) -> list[float]:
        q = inv.apply(np.array(p, float))
        return [round(float(q[0]), 4), round(float(q[1]), 4)]

    def pose(p: tuple[float, float, float]) -> list[float]:
        x, y, yaw = inv.apply_pose(*p)
        return [round(x, 4), round(y, 4), round(yaw, 4)]

    reach = _reach_labels(fmap)
    lobby = reach(*pose(((LOBBY_X_M[0] + LOBBY_X_M[1]) / 2, sum(CORRIDOR_Y_M) / 2, 0.0))[:2])
    # Numbered before the reachability check, so an office keeps its number.
    offices = {f"office_{fid}{k + 1:02d}": pose(p) for k, p in enumerate(plan.rooms)}
    locations = {n: p for n, p in offices.items() if lobby and reach(p[0], p[1]) == lobby}
    for eid, (left, right) in doors_b().items():
        stops[eid][fid] = {"door": [pt(left), pt(right)]}
        c = ((left[0] + right[0]) / 2, (left[1] + right[1]) / 2)
        locations[f"elevator_{eid}_front"] = pose((c[0], c[1] - 1.0, math.pi / 2))
    locations["lobby"] = pose(((LOBBY_X_M[0] + LOBBY_X_M[1]) / 2, 6.0, math.pi / 2))
    locations["kitchen"] = pose(((LOBBY_X_M[0] + LOBBY_X_M[1]) / 2, 2.6, math.pi / 2))
    return {
        "id": fid,
        "level": int(fid),
        "map": f"maps/{fid}/{fid}.yaml",
        "features": {k: pt(v) for k, v in FEATURES_B.items()},
        "locations": locations,
    }


def _se2_dict(t: SE2) -> dict[str, float]:
    return {"x": round(t.x, 6), "y": round(t.y, 6), "yaw": round(t.yaw, 8)}


def load_truth(path: str | Path) -> dict[str, SE2]:
    """The true floor -> reference transforms of a generated building's ``sim_truth.yaml``."""
    raw = yaml.safe_load(Path(path).read_text())
    try:
        return {
            str(k): SE2(float(v["x"]), float(v["y"]), float(v["yaw"]))
            for k, v in raw["floors"].items()
        }
    except (TypeError, KeyError, ValueError) as exc:
        raise ValueError(f"{path}: floors must map floor ids to {{x, y, yaw}} ({exc})") from None
