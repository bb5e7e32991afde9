"""The mission's floor pictures: time marks, arrows and the drawing from a collector fed real
truth and track messages on the GDC building (floor 2 -> east car -> floor 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from missions.floor_pictures import arrow_points, time_mark_step_s, time_marks
from missions.report import TruthCollector, draw_floors
from shared import keys
from shared.building import load_building
from shared.bus import InMemoryBus
from shared.msgs import Header, PeopleTracks, Pose2D, RobotTruth, Track
from tests.conftest import GDC_BUILDING

T0 = 28_800 * 10**9


def test_time_marks_fall_where_the_path_reaches_each_step():
    path = [(0.1 * i, 0.0, 0.0, 1.0 * i) for i in range(71)]  # 7 m in 70 s
    assert (
        time_mark_step_s(70.0) == 10.0
        and time_mark_step_s(300.0) == 30.0
        and time_mark_step_s(20.0) == 5.0
    )
    marks = time_marks(path, 10.0)
    assert [t for _, _, t in marks] == [10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0]
    assert marks[0][:2] == pytest.approx((1.0, 0.0))


def test_arrows_point_along_the_path_every_few_metres():
    path = [(0.0, 0.0, 0, 0), (5.0, 0.0, 0, 1), (5.0, 5.0, 0, 2)]
    arrows = arrow_points(path, every_m=2.5)
    assert [(round(x, 2), round(y, 2)) for x, y, _ in arrows] == [
        (1.25, 0.0),
        (3.75, 0.0),
        (5.0, 1.25),
        (5.0, 3.75),
    ]
    assert [round(h, 3) for _, _, h in arrows] == [
        0.0,
        0.0,
        round(math.pi / 2, 3),
        round(math.pi / 2, 3),
    ]


def test_demo_floor_pictures(tmp_path):
    b = load_building(GDC_BUILDING)
    bus = InMemoryBus()
    col = TruthCollector(bus, "r1")
    col.start()
    col.measuring = True
    start, goal = b.floors["2"].locations["200"], b.floors["3"].locations["414a"]
    for i in range(60):  # floor 2: from office 200 towards the east car, then riding, then floor 3
        floor, rode = ("2", "") if i < 30 else ("", "east") if i < 35 else ("3", "")
        f = i / 29 if i < 30 else (i - 35) / 24
        a, z = (start, (-4.8, -3.9)) if i < 30 else ((-4.75, -3.6), goal)
        x, y = a[0] + f * (z[0] - a[0]), a[1] + f * (z[1] - a[1])
        stamp = T0 + i * 2 * 10**9
        bus.publish(
            keys.truth_robot("r1"),
            RobotTruth(
                header=Header(stamp, "sim", "r1"),
                floor_id=floor,
                pose=Pose2D(x, y, 0.0),
                in_elevator=rode,
            ),
        )
        if floor:
            bus.publish(
                keys.people("r1"),
                PeopleTracks(
                    header=Header(stamp, f"{floor}/map", "r1"),
                    floor_id=floor,
                    tracks=[Track(id=4, x=x + 1.0, y=y + 1.0)],
                ),
            )
    col.close()
    assert col.rode == {"east"} and set(col.trajectory) == {"2", "3"}
    assert col.trajectory["2"][0][3] == 0.0 and col.trajectory["3"][-1][3] == pytest.approx(118.0)
    pngs = draw_floors(
        b, col, tmp_path, "gdc: 2:200 -> 3:414a, succeeded in 118 s", start="2:200", goal="3:414a"
    )
    assert [p.rsplit("/", 1)[1] for p in pngs] == ["floor_2.png", "floor_3.png"]
    for p in pngs:
        img = np.asarray(Image.open(p).convert("RGB"))
        assert img.shape[1] >= 1000
        path_blue = np.all(np.abs(img.astype(int) - (11, 92, 213)) < 30, axis=-1)
        assert path_blue.sum() > 500  # the bold path is there
