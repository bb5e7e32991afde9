"""The rerun's comparison without processes: field paths and tolerances, pairing by stamp and by
nearest stamp, agreement and the first difference of a key."""

from __future__ import annotations

import numpy as np
from msgspec.structs import replace

from shared.msgs import (
    DoorState,
    Header,
    LaserScan,
    NavStatus,
    PeopleTracks,
    Pose2D,
    PoseEstimate,
    Track,
)
from shared.rerun_compare import (
    Sample,
    Tolerance,
    choose_pairing,
    compare,
    compare_key,
    differences,
    field_name,
    pair_by_stamp,
    pair_nearest,
)


def door(stamp: int, state: str = "closed", eid: str = "A", gamma: float = 0.1) -> Sample:
    return Sample(
        stamp + 7,
        stamp,
        DoorState(
            header=Header(stamp, "1/map", "r1"),
            elevator_id=eid,
            state=state,
            gamma=gamma,
            sigma=0.5,
        ),
    )


def test_differences_name_the_leaf_and_respect_tolerances_and_ignores():
    a = PoseEstimate(
        header=Header(1, "1/map", "r1"),
        floor_id="1",
        pose=Pose2D(1.0, 2.0, 0.5),
        covariance=[0.1] * 9,
    )
    b = PoseEstimate(
        header=Header(2, "1/map", "r1"),
        floor_id="1",
        pose=Pose2D(1.0, 2.03, 0.5),
        covariance=[0.1] * 4 + [0.2] + [0.1] * 4,
    )
    assert list(differences(a, b, Tolerance())) == [
        ("pose.y", 2.0, 2.03),
        ("covariance[4]", 0.1, 0.2),
    ]
    assert (
        list(differences(a, b, Tolerance(per_field={"pose": 0.05}, ignore=("covariance",)))) == []
    )
    only_x = Tolerance(per_field={"pose.x": 0.05}, ignore=("covariance",))
    assert list(differences(a, b, only_x)) == [("pose.y", 2.0, 2.03)]
    restamped = replace(a, header=Header(9, "1/map", "r1"))
    assert list(differences(a, restamped, Tolerance())) == []  # stamps are never compared


def test_arrays_report_their_first_differing_element_within_tolerance():
    r = np.ones(5, np.float32)
    a, b = LaserScan(ranges=r), LaserScan(ranges=np.array([1, 1, 1.2, 1, 3], np.float32))
    assert [(p, round(x, 3), round(y, 3)) for p, x, y in differences(a, b, Tolerance())] == [
        ("ranges[2]", 1.0, 1.2)
    ]
    assert list(differences(a, b, Tolerance(per_field={"ranges": 2.5}))) == []
    assert list(differences(a, LaserScan(ranges=np.ones(4, np.float32)), Tolerance())) == [
        ("ranges.shape", "float32[5]", "float32[4]")
    ]


def test_lists_of_structs_fold_into_one_field_name_and_length_counts():
    t = [Track(id=1, x=1.0), Track(id=2, x=2.0)]
    a = PeopleTracks(tracks=t)
    b = PeopleTracks(tracks=[Track(id=1, x=1.0), Track(id=2, x=2.5), Track(id=3)])
    got = list(differences(a, b, Tolerance()))
    assert got == [("tracks[1].x", 2.0, 2.5), ("tracks.length", 2, 3)]
    assert field_name("tracks[1].x") == "tracks.x"


def test_stamp_pairing_matches_equal_messages_first_within_one_stamp():
    rec = [door(10, eid="A"), door(10, eid="B"), door(20, eid="A")]
    new = [door(10, eid="B"), door(10, eid="A"), door(30, eid="A")]  # doors swapped, 20 lost
    assert pair_by_stamp(rec, new, Tolerance()) == [1, 0, None]
    assert choose_pairing(rec, new) == "stamp"


def test_nearest_pairing_keeps_order_and_window():
    ms = 1_000_000
    rec = [
        Sample(t, t, NavStatus(header=Header(t))) for t in (100 * ms, 200 * ms, 300 * ms, 400 * ms)
    ]
    new = [
        Sample(t, t, NavStatus(header=Header(t))) for t in (104 * ms, 195 * ms, 199 * ms, 460 * ms)
    ]
    assert pair_nearest(rec, new, 50 * ms) == [0, 2, None, None]
    assert choose_pairing(rec, new) == "nearest"


def test_compare_key_agreement_and_first_difference_time_field_values():
    t0 = 1_000
    rec = [door(t0 + i * 100_000_000, "closed" if i < 5 else "open") for i in range(10)]
    new = [door(t0 + i * 100_000_000, "closed" if i < 7 else "open") for i in range(10)]
    k = compare_key(rec, new, t0_ns=t0)
    assert (k["recorded"], k["reproduced"], k["agreement"], k["pairing"]) == (10, 8, 0.8, "stamp")
    assert k["first_difference"] == {
        "index": 5,
        "t_s": 0.5,
        "stamp_ns": t0 + 500_000_000,
        "field": "state",
        "recorded": "open",
        "rerun": "closed",
    }
    assert k["field_agreement"] == {"state": 0.8}
    assert [d.stamp_ns for d in k["differing_samples"]] == [t0 + 500_000_000, t0 + 600_000_000]


def test_compare_counts_missing_messages_as_not_reproduced():
    rec = [door(i * 100_000_000) for i in range(1, 5)]
    new = rec[:2]
    c = compare({"liftnav/r1/elevator/door": rec}, {"liftnav/r1/elevator/door": new})
    k = c["keys"]["liftnav/r1/elevator/door"]
    assert (c["agreement"], k["missing"], k["extra"]) == (0.5, 2, 0)
    assert c["first_difference"]["liftnav/r1/elevator/door"]["field"] == "(no rerun message)"
    assert compare({}, {})["agreement"] is None
