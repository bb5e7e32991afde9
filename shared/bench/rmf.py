"""Open-RMF import and export: door placement, level alignment, round trip (clinic, synthetic).

Per building: ``import_s`` (convert + write); ``door_vs_lift_model_cm`` (the worst corner against
the landing door computed here from the file's raw lift numbers: cabin centre, yaw, depth/2 + 5 cm,
door x and width); ``door_vs_wall_ends_cm`` (the worst distance from a corner to the nearest end of
a wall drawn on that level, where one ends within 0.5 m: where the drawing leaves the opening);
``drawn_door_offset_cm`` (the landing door's centre against the door's own x, y in the file,
which building_map_tools snaps onto the shaft edge); ``align`` per level: the fiducial closed form
computed here from the raw fiducials and measurements, and how far the imported ``to_reference``
and ``liftnav align --all`` (map_mux: ``closed`` on features and door corners, ``refine`` ICP on
the walls) are from it (``dx_cm``, ``dy_cm``, ``dyaw_deg``; for the synthetic building also from
the truth); ``round_trip_door_cm`` (import -> export -> import, the worst corner);
``check_errors``; ``warnings``. Targets: doors within 5 cm, alignment within 5 cm / 0.2 deg,
round trip within 1 cm.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CLINIC = Path(__file__).resolve().parents[2] / "data" / "rmf" / "clinic" / "clinic.building.yaml"


def add_arguments(p) -> None:
    p.add_argument(
        "--file",
        action="append",
        help="RMF building file(s) (default: the clinic and the synthetic building)",
    )


def _log(msg: str) -> None:
    print(f"[bench rmf] {msg}", file=sys.stderr, flush=True)


def _raw_scale(level: dict) -> float:
    v = level["vertices"]
    ratios = [
        m[2]["distance"][1] / math.dist(v[m[0]][:2], v[m[1]][:2])
        for m in level.get("measurements") or []
    ]
    return sum(ratios) / len(ratios)


def _raw_lift_doors(raw: dict) -> dict[str, dict[str, list]]:
    """Landing-door corners [left, right] of every lift on every level it serves, in the metric
    frame of the lift's reference level, from the raw numbers (front/back doors, as in the files
    measured here)."""
    out: dict[str, dict[str, list]] = {}
    for name, lift in (raw.get("lifts") or {}).items():
        s = _raw_scale(raw["levels"][lift["reference_floor_name"]])
        cx, cy, yaw = lift["x"] * s, -lift["y"] * s, lift["yaw"]
        c, sn = math.cos(yaw), math.sin(yaw)
        for level, names in lift["level_doors"].items():
            d = lift["doors"][names[0]]
            sign = 1.0 if d["y"] > 0 else -1.0
            v = sign * (lift["depth"] / 2 + 0.05)
            corners = [(d["x"] + sign * d["width"] / 2, v), (d["x"] - sign * d["width"] / 2, v)]
            out.setdefault(name, {})[level] = [
                (cx + c * u - sn * w, cy + sn * u + c * w) for u, w in corners
            ]
    return out


def _closed_form(raw: dict, level: str, ref: str):
    from shared.geometry import SE2, fit_rigid_2d

    if level == ref:
        return SE2()

    pts = {}
    for lv in (level, ref):
        s = _raw_scale(raw["levels"][lv])
        pts[lv] = {
            str(f[2]): (f[0] * s, -f[1] * s) for f in raw["levels"][lv].get("fiducials") or []
        }
    names = sorted(set(pts[level]) & set(pts[ref]))
    return fit_rigid_2d(
        np.array([pts[level][n] for n in names]), np.array([pts[ref][n] for n in names])
    )


def _diff(a, b) -> dict:
    from shared.geometry import wrap_angle

    return {
        "dx_cm": round(100 * (a.x - b.x), 2),
        "dy_cm": round(100 * (a.y - b.y), 2),
        "dyaw_deg": round(math.degrees(float(wrap_angle(a.yaw - b.yaw))), 4),
    }


def _one(src: Path, tmp: Path, truth=None) -> dict:
    from shared.building import load_building
    from shared.building_check import check_building
    from shared.rmf.importer import convert, write
    from shared.rmf.model import load_rmf, read_yaml

    raw = read_yaml(src.read_text())
    t0 = time.perf_counter()
    res = convert(load_rmf(src))
    path = write(res, tmp / "a")
    out: dict = {"import_s": round(time.perf_counter() - t0, 2), "warnings": len(res.warnings)}
    out["check_errors"] = sum(p.severity == "error" for p in check_building(path))
    b = load_building(path)
    out.update(_door_errors(raw, b))
    _log(
        f"{src.name}: imported in {out['import_s']} s, doors {out['door_vs_lift_model_cm']} cm "
        "from the lift model; aligning"
    )
    out["align"] = _alignment(raw, b, truth)
    out["round_trip_door_cm"] = _round_trip_door_cm(b, tmp)
    return out


def _door_errors(raw: dict, b) -> dict:
    """The imported doors against the file's lift model, its wall ends and its drawn doors."""
    want = _raw_lift_doors(raw)
    door_err, wall_err, drawn = 0.0, None, 0.0
    for eid, stops in want.items():
        for level, corners in stops.items():
            home = raw["lifts"][eid]["reference_floor_name"]
            if level != home:  # into the level's frame through the fiducial closed forms
                t = _closed_form(raw, level, b.reference_floor).inverse() @ _closed_form(
                    raw, home, b.reference_floor
                )
                corners = [tuple(t.apply(np.array(c))) for c in corners]
            got = b.elevators[eid].stops[level]
            door_err = max(
                door_err, math.dist(got.left, corners[0]), math.dist(got.right, corners[1])
            )
            lv = raw["levels"][level]
            s = _raw_scale(lv)
            ends = np.array(
                [
                    (lv["vertices"][i][0] * s, -lv["vertices"][i][1] * s)
                    for w in lv.get("walls") or []
                    for i in w[:2]
                ]
            )
            for c in (got.left, got.right) if len(ends) else ():
                near = float(np.hypot(*(ends - np.array(c)).T).min())
                # a wall ends at the opening (the synthetic building draws none there)
                if near < 0.5:
                    wall_err = max(wall_err or 0.0, near)
            lift = raw["lifts"][eid]
            d = lift["doors"][lift["level_doors"][level][0]]
            if level == lift["reference_floor_name"]:
                cx, cy, yaw = lift["x"] * s, -lift["y"] * s, lift["yaw"]
                dx, dy = (
                    cx + math.cos(yaw) * d["x"] - math.sin(yaw) * d["y"],
                    cy + math.sin(yaw) * d["x"] + math.cos(yaw) * d["y"],
                )
                drawn = max(drawn, math.dist(got.center, (dx, dy)))
    return {
        "door_vs_lift_model_cm": round(100 * door_err, 2),
        "door_vs_wall_ends_cm": None if wall_err is None else round(100 * wall_err, 2),
        "drawn_door_offset_cm": round(100 * drawn, 2),
    }


def _alignment(raw: dict, b, truth) -> dict:
    """Per floor: the fiducials' closed form, and the imported and aligned frames against it."""
    from services.map_mux.alignment import align_all

    align: dict = {}
    aligned = {
        m: align_all(b, m, np.random.default_rng(0))[0].to_reference for m in ("closed", "refine")
    }
    for fid in b.floors:
        if fid == b.reference_floor:
            continue
        cf = _closed_form(raw, fid, b.reference_floor)
        entry = {
            "closed_form": {
                "x_m": round(cf.x, 4),
                "y_m": round(cf.y, 4),
                "yaw_deg": round(math.degrees(cf.yaw), 4),
            },
            "to_reference": _diff(b.floors[fid].to_reference, cf),
        }
        for m, frames in aligned.items():
            entry[f"align_{m}"] = _diff(frames[fid].transform, cf)
            if truth is not None:
                entry[f"align_{m}_vs_truth"] = _diff(frames[fid].transform, truth)
        align[fid] = entry
    return align


def _round_trip_door_cm(b, tmp: Path) -> float:
    """How far the doors move through an export to RMF and an import back."""
    from shared.building import load_building
    from shared.rmf.exporter import export_building
    from shared.rmf.importer import convert, write
    from shared.rmf.model import load_rmf

    exported, _ = export_building(b, tmp / "rmf")
    again = load_building(write(convert(load_rmf(exported)), tmp / "b"))
    rt = max(
        max(
            math.dist(d.left, again.elevators[e.id].stops[f].left),
            math.dist(d.right, again.elevators[e.id].stops[f].right),
        )
        for e in b.elevators.values()
        for f, d in e.stops.items()
    )
    return round(100 * rt, 3)


def run(args) -> dict:
    from shared.rmf import synth

    out: dict = {}
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        files = [Path(f) for f in args.file] if args.file else [CLINIC]
        for f in files:
            out[f.name.split(".")[0]] = _one(f, tmp / f.name)
        if not args.file:
            src = synth.write_synthetic(tmp / "synth.building.yaml")
            out["synthetic"] = _one(src, tmp / "synth", truth=synth.L2_TO_L1)
    return out
