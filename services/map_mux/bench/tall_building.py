"""Synthetic many-floor buildings made from a real one (for the switch bench and system tests).

``make_tall_building(src, out_dir, n_floors, shape)`` writes ``out_dir/building.yaml`` with
``n_floors`` floors, each a real floor of ``src`` cropped or padded to ``shape`` (rows, cols)
and shifted by a whole number of cells (so every floor's grid differs), with the source
floor's elevator stops shifted alike: every floor aligns to the reference by that shift.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from shared.building import Building, FloorMap, load_building, save_ros_map


def _fit(grid: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    out = np.full(shape, -1, np.int8)
    h, w = min(shape[0], grid.shape[0]), min(shape[1], grid.shape[1])
    out[:h, :w] = grid[:h, :w]
    return out


def make_tall_building(
    src: Building | str | Path,
    out_dir: str | Path,
    n_floors: int = 10,
    shape: tuple[int, int] = (1400, 1800),
    seed: int = 0,
    name: str = "tall",
) -> Path:
    """Write the building; returns the path of its building.yaml."""
    b = src if isinstance(src, Building) else load_building(src)
    out = Path(out_dir)
    rng = np.random.default_rng(seed)
    srcs = b.floor_ids_by_level()
    floors, stops = [], {}
    for i in range(n_floors):
        fid = str(i + 1)
        sf = srcs[i % len(srcs)]
        fm = b.load_map(sf)
        shift = (
            (0, 0) if i == 0 else (int(rng.integers(-40, 41)), int(rng.integers(-40, 41)))
        )  # (rows, cols)
        grid = np.roll(_fit(fm.grid, shape), shift, axis=(0, 1))
        save_ros_map(FloorMap(grid, fm.resolution_m, fm.origin), out / "maps" / fid / f"{fid}.yaml")
        dx, dy = shift[1] * fm.resolution_m, shift[0] * fm.resolution_m
        floors.append({"id": fid, "level": i + 1, "map": f"maps/{fid}/{fid}.yaml"})
        for e in b.elevators.values():
            door = e.stops.get(sf)
            if door is not None:
                stops.setdefault(e.id, {})[fid] = {
                    "door": [
                        [door.left[0] + dx, door.left[1] + dy],
                        [door.right[0] + dx, door.right[1] + dy],
                    ]
                }
    doc = {
        "name": name,
        "floor_height_m": b.floor_height_m,
        "reference_floor": "1",
        "floors": floors,
        "elevators": [
            {"id": eid, "car_width_m": 2.0, "car_depth_m": 2.0, "stops": s}
            for eid, s in stops.items()
        ],
    }
    path = out / "building.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path
