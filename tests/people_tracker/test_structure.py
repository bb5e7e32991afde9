"""False people from structure: scan-to-map alignment, cars cut into the filter's map, leg
candidates on mapped structure, lidar-only births near structure (core tests, no processes)."""

from __future__ import annotations

import math

import numpy as np

from services.hw_bridge.raycast import GridCaster, cast_circles
from services.people_tracker.core_legs import LegParams, detect_legs
from services.people_tracker.core_scan_align import AlignParams, align_scan
from services.people_tracker.core_static import carve_cars
from services.people_tracker.core_tracker import Detection, PeopleTracker, TrackerParams
from shared.distance_field import DistanceField
from shared.geometry import SE2

RES = 0.05
ANGLES = np.linspace(-0.75 * math.pi, 0.75 * math.pi, 1081)


def office_grid() -> np.ndarray:
    """A 12 x 8 m room (walls 0.2 m) with a desk, a cabinet and a pillar; rows bottom-first."""
    g = np.zeros((160, 240), np.int8)
    g[:4], g[-4:], g[:, :4], g[:, -4:] = 100, 100, 100, 100

    def box(x0, y0, x1, y1):
        g[int(y0 / RES) : int(y1 / RES), int(x0 / RES) : int(x1 / RES)] = 100

    box(2.0, 5.0, 3.2, 5.6)  # desk
    box(8.0, 1.0, 8.5, 1.45)  # cabinet
    box(6.0, 4.0, 6.3, 4.3)  # pillar
    return g


def room_scan(grid, pose, legs=()):
    walls = grid >= 65
    caster = GridCaster.build(walls, RES, (0.0, 0.0))
    x, y, yaw = pose
    r = caster.cast(x, y, ANGLES + yaw, 12.0)
    if legs:
        c = np.array(legs, float)
        r = np.minimum(r, cast_circles(c, np.full(len(c), 0.06), x, y, ANGLES + yaw, 12.0)[0])
    return r


def to_map(r, pose):
    ok = np.isfinite(r)
    a = ANGLES[ok] + pose[2]
    return np.stack([pose[0] + r[ok] * np.cos(a), pose[1] + r[ok] * np.sin(a)], 1)


def test_alignment_recovers_a_localizer_error():
    g = office_grid()
    field = DistanceField.from_mask(g >= 65, RES, (0.0, 0.0), cap_m=1.0, outside="cap")
    true = (5.0, 3.0, 0.3)
    r = room_scan(g, true, legs=[(7.0, 3.0), (7.2, 3.1)])  # a person in view: an outlier
    est = (5.06, 2.95, 0.3 + math.radians(1.5))
    pts = to_map(r, est)  # the scan placed with the wrong pose
    delta, n = align_scan(field, pts, est[:2])
    assert n > 100
    fixed = delta.apply(pts)
    want = to_map(r, true)
    err_before = np.median(np.hypot(*(pts - want).T))
    err_after = np.median(np.hypot(*(fixed - want).T))
    assert err_before > 0.08 and err_after < 0.02


def test_alignment_refuses_without_walls_and_starts_from_the_last_correction():
    field = DistanceField.from_mask(office_grid() >= 65, RES, (0.0, 0.0), cap_m=1.0, outside="cap")
    delta, n = align_scan(field, np.array([[5.0, 3.0], [5.1, 3.0]]), (4.0, 3.0))
    assert n == 0 and delta.as_tuple() == (0.0, 0.0, 0.0)
    g = office_grid()
    true = (5.0, 3.0, 0.0)
    r = room_scan(g, true)
    est = (5.0, 3.0, math.radians(4.0))
    pts = to_map(r, est)
    p = AlignParams(
        iterations=1
    )  # one Gauss-Newton step: how far the search gets depends on where it starts
    cold, _ = align_scan(field, pts, est[:2], p)
    warm, _ = align_scan(field, pts, est[:2], p, init=SE2(*_rot_about(est[:2], -math.radians(3.8))))
    assert abs(warm.yaw + math.radians(4.0)) < math.radians(0.3)
    assert abs(cold.yaw + math.radians(4.0)) > abs(warm.yaw + math.radians(4.0))
    full, n = align_scan(field, pts, est[:2])  # the full search from zero gets there too
    assert n > 100 and abs(full.yaw + math.radians(4.0)) < math.radians(0.3)


def _rot_about(o, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return (o[0] - (c * o[0] - s * o[1]), o[1] - (s * o[0] + c * o[1]), yaw)


def test_carve_cars_frees_the_car_and_keeps_its_walls():
    g = np.zeros((100, 100), np.int8)
    g[50:, :] = 100  # door line at y = 2.5 m, solid shaft beyond (a map made with closed doors)
    out = carve_cars(g, RES, (0.0, 0.0), [((2.5, 2.5), (0.0, 1.0), (1.0, 0.0), 1.0, 1.6, 1.5)])

    def v(x, y):
        return out[int(y / RES), int(x / RES)]

    assert v(2.5, 3.2) == 0 and v(1.8, 3.9) == 0  # inside the car
    assert v(2.5, 2.49) == 0  # the doorway
    assert v(1.66, 3.2) == 100 and v(2.5, 4.04) == 100  # side and back car walls
    assert v(1.9, 2.46) == 100  # the front wall beside the opening
    assert (
        v(1.9, 2.3) == 0 and v(1.5, 2.6) == 100
    )  # hallway untouched, shaft beside the car still solid
    assert g[60, 50] == 100  # the input is not modified


def test_leg_candidate_on_mapped_furniture_is_dropped_a_leg_beside_it_is_not():
    g = office_grid()
    pose = (5.0, 3.0, 0.0)
    field = DistanceField.from_mask(g >= 65, RES, (0.0, 0.0), cap_m=1.0, outside="cap")
    r = room_scan(g, pose, legs=[(5.4, 4.45), (5.62, 4.47)])  # a person 0.5 m beside the pillar
    p = LegParams()

    def on_structure(base_pts):
        return field.at(SE2(*pose).apply(base_pts)) < 0.07

    plain = detect_legs(r, ANGLES, (0.0, 0.0, 0.0), p)
    kept = detect_legs(r, ANGLES, (0.0, 0.0, 0.0), p, on_structure=on_structure)
    plain_map = [SE2(*pose).apply(np.array([g_.x, g_.y])) for g_ in plain]
    kept_map = [SE2(*pose).apply(np.array([g_.x, g_.y])) for g_ in kept]

    def near(found, x, y, tol):
        return any(math.hypot(q[0] - x, q[1] - y) < tol for q in found)

    assert near(kept_map, 5.4, 4.45, 0.1) and near(kept_map, 5.62, 4.47, 0.1)  # the legs
    assert near(plain_map, 6.1, 4.1, 0.1)  # the pillar's corner is as round and small as a leg ...
    assert not near(kept_map, 6.1, 4.1, 0.3)  # ... but its returns are on the map
    assert not any(
        field.at(np.array([q]))[0] < 0.12 for q in kept_map
    )  # nothing kept on the furniture


def _det(x, y, sensors=("legs",), t=0):
    return Detection(x, y, np.eye(2) * 0.08**2, sensors, 0.9, t)


def test_lidar_only_track_near_structure_needs_more_hits_camera_confirms_at_once():
    tr = PeopleTracker(TrackerParams(confirm_hits=3, confirm_hits_near_structure=6))
    tr.set_near_structure(lambda xy: xy[:, 0] < 1.0)  # a wall along x = 0.6
    dt = 50_000_000
    for k in range(5):
        tr.update([_det(0.9, 2.0, t=k * dt), _det(3.0, 2.0, t=k * dt)], k * dt)
    xs = sorted(round(t.kf.x[0], 1) for t in tr.confirmed())
    assert xs == [3.0]  # the open-floor one after 3 hits, the one by the wall not yet
    tr.update([_det(0.9, 2.0, t=5 * dt), _det(3.0, 2.0, t=5 * dt)], 5 * dt)
    assert len(tr.confirmed()) == 2  # 6 hits
    tr2 = PeopleTracker(TrackerParams(confirm_hits=3, confirm_hits_near_structure=6))
    tr2.set_near_structure(lambda xy: xy[:, 0] < 1.0)
    for k in range(3):
        tr2.update([_det(0.9, 2.0, ("camera", "legs"), k * dt)], k * dt)
    assert len(tr2.confirmed()) == 1
