"""Open-RMF export: the round trip import -> export -> import keeps door corners (within 1 cm),
transforms, maps and locations; the exported file carries levels with their drawings,
fiducials, lifts with doors per level and lanes clear of walls; lanes.py on a small map."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from shared.building import load_building
from shared.rmf import synth
from shared.rmf.exporter import export_building
from shared.rmf.importer import convert, write
from shared.rmf.lanes import CLEARANCE_M, clearance_m, components, lane_graph
from shared.rmf.model import load_rmf
from shared.rosmap import FloorMap
from tests.conftest import GDC_BUILDING, REPO

CLINIC = REPO / "data" / "rmf" / "clinic" / "clinic.building.yaml"


def _import(src, out):
    return load_building(write(convert(load_rmf(src)), out))


def _round_trip(src, tmp_path):
    first = _import(src, tmp_path / "a")
    exported, warns = export_building(first, tmp_path / "rmf")
    second = _import(exported, tmp_path / "b")
    return first, second, exported, warns


def _door_error_m(a, b) -> float:
    return max(
        max(math.dist(da.left, db.left), math.dist(da.right, db.right))
        for e in a.elevators.values()
        for da, db in ((d, b.elevators[e.id].stops[f]) for f, d in e.stops.items())
    )


@pytest.mark.parametrize("src", ["synthetic", pytest.param("clinic", marks=pytest.mark.slow)])
def test_round_trip_keeps_doors_frames_maps_and_locations(tmp_path, src):
    path = synth.write_synthetic(tmp_path / "s.building.yaml") if src == "synthetic" else CLINIC
    first, second, _, warns = _round_trip(path, tmp_path)
    assert list(warns) == []
    assert _door_error_m(first, second) < 0.01
    for fid, f in first.floors.items():
        g = second.floors[fid]
        assert g.level == f.level and g.height_m == pytest.approx(f.height_m)
        if f.to_reference is not None:
            t, u = g.to_reference, f.to_reference  # equal up to the 0.1 mm rounding of the files
            assert (t.x, t.y, t.yaw) == pytest.approx((u.x, u.y, u.yaw), abs=1e-3)
        ma, mb = first.load_map(fid), second.load_map(fid)
        assert ma.origin == pytest.approx(mb.origin) and np.array_equal(ma.grid, mb.grid)
        for name, pose in f.locations.items():
            assert g.locations[name] == pytest.approx(pose, abs=1e-3)
    for e in first.elevators.values():
        assert (second.elevators[e.id].car_width_m, second.elevators[e.id].car_depth_m) == (
            e.car_width_m,
            e.car_depth_m,
        )


def test_exported_file_has_drawings_fiducials_lifts_and_clear_lanes(tmp_path):
    b = _import(synth.write_synthetic(tmp_path / "s.building.yaml"), tmp_path / "a")
    path, _ = export_building(b, tmp_path / "rmf")
    doc = yaml.safe_load(path.read_text())
    assert doc["coordinate_system"] == "reference_image" and doc["reference_level_name"] == "L1"
    (lift,) = doc["lifts"].values()
    assert lift["level_doors"] == {"L1": ["lift1_door"], "L2": ["lift1_door"]}
    assert (lift["width"], lift["depth"], math.cos(lift["yaw"])) == pytest.approx(
        (2.0, 1.6, -1.0)
    )  # yaw pi
    assert lift["doors"]["lift1_door"]["y"] == pytest.approx(
        0.85
    )  # the landing door: depth/2 + gap
    for fid, lv in doc["levels"].items():
        fmap = b.load_map(fid)
        assert (tmp_path / "rmf" / lv["drawing"]["filename"]).is_file()
        (m,) = lv["measurements"]
        assert m[2]["distance"][1] == pytest.approx(fmap.width * fmap.resolution_m)
        names = {f[2] for f in lv["fiducials"]}
        assert {"f1", "f2", "f3", "elevator:lift1:left", "elevator:lift1:right"} <= names
        verts = lv["vertices"]
        named = {v[3] for v in verts if len(v) > 3 and v[3]}
        assert set(b.floors[fid].locations) | {"elevator_lift1_front"} == named
        cabins = [i for i, v in enumerate(verts) if len(v) > 4 and "lift_cabin" in v[4]]
        assert len(cabins) == 1
        lanes = [(a, c) for a, c, _ in lv["lanes"]]
        assert (
            len(components(len(verts) - 2, [(a - 2, c - 2) for a, c in lanes])) == 1
        )  # all joined
        clear = clearance_m(fmap)
        x0, y0 = fmap.origin[0], fmap.origin[1] + fmap.height * fmap.resolution_m
        for a, c in lanes:
            if cabins[0] in (a, c):
                continue  # the lane through the lift door into the car
            pa, pc = (
                np.array(
                    [x0 + verts[i][0] * fmap.resolution_m, y0 - verts[i][1] * fmap.resolution_m]
                )
                for i in (a, c)
            )
            pts = pa + np.linspace(0, 1, 50)[:, None] * (pc - pa)
            rc = fmap.world_to_cell(pts)
            assert clear[rc[:, 0], rc[:, 1]].min() > CLEARANCE_M / 2  # never through a wall


@pytest.mark.slow
def test_gdc_exports_with_a_rigid_cabin_and_reimports_in_a_shifted_frame(tmp_path):
    """GDC's maps do not start at the drawing's corner: RMF's frame of each floor is the map's
    shifted by its top-left corner. An RMF lift is rigid: its doors on floor 3 follow the cabin
    placed on floor 2, off GDC's hand-labelled floor-3 corners by their alignment residual."""
    gdc = load_building(GDC_BUILDING)
    path, warns = export_building(gdc, tmp_path / "rmf")
    again = load_building(write(convert(load_rmf(path)), tmp_path / "b"))
    off = {w.field for w in warns if "off the cabin" in w.message}
    assert off == {"elevators[east].stops.3", "elevators[west].stops.3"}  # 0.18, 0.23 m
    for e in gdc.elevators.values():
        for fid, door in e.stops.items():
            fmap = gdc.load_map(fid)
            shift = np.array([fmap.origin[0], fmap.origin[1] + fmap.height * fmap.resolution_m])
            d2 = again.elevators[e.id].stops[fid]
            err = max(
                math.dist(np.array(door.left) - shift, d2.left),
                math.dist(np.array(door.right) - shift, d2.right),
            )
            assert err < (0.01 if fid == gdc.reference_floor else 0.3)


def test_lane_graph_joins_rooms_through_a_doorway():
    grid = np.full((80, 160), 100, np.int8)  # 4 m x 8 m at 0.05 m: two rooms, one 1 m doorway
    grid[2:78, 2:78] = 0
    grid[2:78, 82:158] = 0
    grid[30:50, 78:82] = 0
    fmap = FloorMap(grid, 0.05, (0.0, 0.0, 0.0))
    verts, lanes = lane_graph(fmap, np.array([[1.0, 3.5], [7.0, 3.5]]))  # no straight line
    assert np.allclose(verts[:2], [[1.0, 3.5], [7.0, 3.5]])
    assert len(components(len(verts), lanes)) == 1 and len(verts) > 2  # a corner at the doorway
    clear = clearance_m(fmap)
    for a, c in lanes:
        pts = verts[a] + np.linspace(0, 1, 40)[:, None] * (verts[c] - verts[a])
        rc = fmap.world_to_cell(pts)
        assert clear[rc[:, 0], rc[:, 1]].min() > 0.1
