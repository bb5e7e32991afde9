"""Tracker core: crossing people keep their ids, an occluded person is kept, wall hits dropped."""

from __future__ import annotations

import numpy as np

from services.people_tracker.core_tracker import (
    Detection,
    PeopleTracker,
    TrackerParams,
    cv_matrices,
    fuse_detections,
)

DT_NS = 100_000_000  # 10 Hz


def det(
    x: float, y: float, std: float = 0.08, sensors=("legs",), conf: float = 0.9, t: int = 0
) -> Detection:
    return Detection(x, y, np.eye(2) * std * std, sensors, conf, t)


def nearest_id(tracks, x, y):
    d = [np.hypot(t.kf.x[0] - x, t.kf.x[1] - y) for t in tracks]
    return tracks[int(np.argmin(d))].id, min(d)


def test_two_people_crossing_keep_their_ids():
    rng = np.random.default_rng(3)
    tr = PeopleTracker(TrackerParams())
    ids_a, ids_b = [], []
    for k in range(60):  # 6 s; paths cross at t = 3 s at (3, 0)
        t = k * DT_NS
        s = k * 0.1
        a = (s * 1.0, -3.0 + s * 1.0)  # walking up-right
        b = (s * 1.0, 3.0 - s * 1.0)  # walking down-right
        dets = [
            det(a[0] + rng.normal(0, 0.05), a[1] + rng.normal(0, 0.05), t=t),
            det(b[0] + rng.normal(0, 0.05), b[1] + rng.normal(0, 0.05), t=t),
        ]
        tracks = tr.update(dets, t)
        if k >= 5:
            assert len(tracks) == 2
            if abs(a[1] - b[1]) < 0.5:  # too close to tell who is nearest; ids checked around it
                continue
            ia, da = nearest_id(tracks, *a)
            ib, db = nearest_id(tracks, *b)
            assert da < 0.3 and db < 0.3
            ids_a.append(ia)
            ids_b.append(ib)
    assert len(set(ids_a)) == 1 and len(set(ids_b)) == 1
    assert ids_a[0] != ids_b[0]
    # Velocity estimated: about (1, +-1) m/s.
    v = {t.id: t.kf.x[2:] for t in tr.confirmed()}
    np.testing.assert_allclose(v[ids_a[0]], [1.0, 1.0], atol=0.25)
    np.testing.assert_allclose(v[ids_b[0]], [1.0, -1.0], atol=0.25)


def test_person_hidden_for_one_second_is_kept_with_same_id():
    tr = PeopleTracker()
    for k in range(20):
        tr.update([det(0.5 * k * 0.1, 1.0, t=k * DT_NS)], k * DT_NS)
    (before,) = tr.confirmed()
    for k in range(20, 30):  # 1 s with no detection
        tracks = tr.update([], k * DT_NS)
        assert [t.id for t in tracks] == [before.id]
    # Coasted along its velocity: predicted near x = 1.5.
    assert abs(tracks[0].kf.x[0] - 1.5) < 0.2
    tracks = tr.update([det(1.5, 1.0, t=30 * DT_NS)], 30 * DT_NS)
    assert [t.id for t in tracks] == [before.id]


def test_track_deleted_after_max_coast():
    p = TrackerParams(max_coast_s=1.5)
    tr = PeopleTracker(p)
    for k in range(10):
        tr.update([det(0.0, 0.0, t=k * DT_NS)], k * DT_NS)
    assert len(tr.confirmed()) == 1
    for k in range(10, 10 + 14):
        tr.update([], k * DT_NS)
    assert len(tr.confirmed()) == 1
    for k in range(24, 30):
        tr.update([], k * DT_NS)
    assert tr.confirmed() == []


def test_false_detection_in_wall_is_dropped():
    # Wall: the strip 4.9 <= x <= 5.1.
    def in_wall(xy):
        return (xy[:, 0] >= 4.9) & (xy[:, 0] <= 5.1)

    tr = PeopleTracker(in_wall=in_wall)
    for k in range(20):
        tr.update([det(5.0, 2.0, t=k * DT_NS), det(2.0, 2.0, t=k * DT_NS)], k * DT_NS)
    xs = sorted(round(float(t.kf.x[0]), 1) for t in tr.confirmed())
    assert xs == [2.0]
    assert tr.dropped_in_wall == 20
    assert all(abs(t.kf.x[0] - 5.0) > 1 for t in tr.tracks)  # not even tentative


def test_single_spurious_detection_never_confirmed():
    tr = PeopleTracker()
    tr.update([det(3.0, 3.0, t=0)], 0)
    for k in range(1, 15):
        tr.update([], k * DT_NS)
    assert tr.confirmed() == [] and tr.tracks == []


def test_fusion_merges_same_person_and_keeps_sensors():
    cam = [det(1.0, 1.0, std=0.2, sensors=("camera",)), det(4.0, 0.0, std=0.2, sensors=("camera",))]
    legs = [det(1.1, 0.95, std=0.08, sensors=("legs",))]
    fused = fuse_detections(cam, legs, 9.2)
    assert len(fused) == 2
    f = min(fused, key=lambda d: d.x)
    assert f.sensors == ("camera", "legs")
    # Information-weighted: closer to the precise leg detection, smaller covariance than both.
    assert 1.07 < f.x < 1.1 and f.cov[0, 0] < 0.08**2
    assert f.confidence > 0.9


def test_late_camera_measurement_is_compensated():
    tr = PeopleTracker()
    for k in range(20):  # walking +x at 1 m/s
        tr.update([det(k * 0.1, 0.0, t=k * DT_NS)], k * DT_NS)
    (t0,) = tr.confirmed()
    x_before = t0.kf.x[0]
    # A camera detection stamped 0.3 s ago at the position of then: consistent, must not pull back.
    late = det(x_before - 0.3, 0.0, std=0.1, sensors=("camera",), t=19 * DT_NS - 300_000_000)
    tr.update([late], late.stamp_ns)
    (t1,) = tr.confirmed()
    assert abs(t1.kf.x[0] - x_before) < 0.05
    assert "camera" in t1.sensors_seen and tr.late_updates == 1


def test_cv_model_matches_constant_velocity():
    Fm, Q = cv_matrices(0.5, 1.0)
    np.testing.assert_allclose(Fm @ [1, 2, 3, 4], [2.5, 4.0, 3, 4])
    assert Q.shape == (4, 4) and np.all(np.linalg.eigvalsh(Q) >= -1e-12)
    assert np.isclose(Q[0, 0], 0.5**4 / 4)


def test_second_detection_of_same_person_does_not_make_a_second_track():
    tr = PeopleTracker()
    for k in range(20):  # a leg pair and a lone leg 0.15 m apart, both every scan
        t = k * DT_NS
        tr.update([det(1.0, 1.0, t=t), det(1.15, 1.0, std=0.15, t=t)], t)
    assert len(tr.tracks) == 1


def test_duplicate_tracks_merge_keeping_the_older():
    tr = PeopleTracker(TrackerParams(birth_exclusion_m=0.0))
    for k in range(10):
        tr.update([det(1.0, 1.0, t=k * DT_NS)], k * DT_NS)
    first = tr.tracks[0].id
    for k in range(10, 25):  # a second detection 0.2 m away appears every scan for 1.5 s
        t = k * DT_NS
        tr.update([det(1.0, 1.0, t=t), det(1.2, 1.0, t=t)], t)
        assert first in [t.id for t in tr.tracks]
        assert len(tr.confirmed()) <= 2
    for k in range(25, 33):  # it stops; the duplicate does not coast on beside the person
        tr.update([det(1.0, 1.0, t=k * DT_NS)], k * DT_NS)
    assert [t.id for t in tr.tracks] == [first]


def test_no_birth_zone_feeds_but_never_starts_tracks():
    tr = PeopleTracker()
    tr.set_no_birth(lambda xy: np.abs(xy[:, 1]) < 0.15)  # a door line along y = 0
    for k in range(10):
        tr.update([det(0.0, 0.0, t=k * DT_NS)], k * DT_NS)
    assert tr.tracks == []
    for k in range(10, 30):  # someone walks across the line: born before it, tracked across it
        y = -1.0 + 0.1 * (k - 10)
        tr.update([det(0.0, y, t=k * DT_NS)], k * DT_NS)
    (t,) = tr.confirmed()
    assert abs(t.kf.x[1] - 0.9) < 0.2
