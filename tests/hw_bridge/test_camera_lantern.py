"""Hall lanterns in the rendered camera frames: the lit arrow's colour, side and shape, the wall
above an open door, and occlusion by people."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.hw_bridge.camera import (
    CameraModel,
    CameraScene,
    HumanFigure,
    LanternBox,
    render_rgbd,
)
from services.hw_bridge.camera_lantern import DOWN_RGB, UP_RGB

RES = 0.05
DOOR = np.array([[[7.0, 3.5], [7.0, 2.5]]])  # left, right as seen from the hall (x < 7)


def _scene() -> CameraScene:
    """A 10 x 6 m room; a wall at x = 7.0-7.2 with a 1 m doorway (y 2.5-3.5) into a 'car' beyond."""
    h, w = int(6.0 / RES), int(10.0 / RES)
    b = np.zeros((h, w), bool)
    b[:4], b[-4:], b[:, :4], b[:, -4:] = True, True, True, True
    b[:, int(7.0 / RES) : int(7.2 / RES)] = True
    b[int(2.5 / RES) : int(3.5 / RES), int(7.0 / RES) : int(7.2 / RES)] = False
    return CameraScene(b, RES, (0.0, 0.0))


def _lantern(lit: int) -> LanternBox:
    return LanternBox(6.97, 3.0, 2.25, (0.0, -1.0), (-1.0, 0.0), lit)


def _glow(rgb: np.ndarray, colour) -> np.ndarray:
    """Pixels close to a lit arrow's colour."""
    return np.linalg.norm(rgb.astype(float) - np.array(colour, float), axis=2) < 70


def _render(x: float, lit: int, people=(), door=DOOR, seed: int = 1):
    return render_rgbd(
        _scene(),
        (x, 3.0, 0.0),
        list(people),
        door,
        CameraModel(),
        np.random.default_rng(seed),
        lanterns=[_lantern(lit)],
        door_lines=DOOR,
    )


@pytest.mark.parametrize("distance_m", [3.5, 6.0])
def test_the_lit_arrow_shows_the_direction_in_its_colour_on_its_side(distance_m):
    fx, fy, cx, cy = CameraModel().intrinsics()
    v_centre = cy - fy * (2.25 - 1.0) / distance_m
    up, _ = _render(7.0 - distance_m, +1)
    down, _ = _render(7.0 - distance_m, -1)
    off, _ = _render(7.0 - distance_m, 0)
    g_up, r_down = _glow(up, UP_RGB), _glow(down, DOWN_RGB)
    min_px = 8 if distance_m > 5 else 25
    assert g_up.sum() >= min_px and r_down.sum() >= min_px
    assert not _glow(up, DOWN_RGB).any() and not _glow(down, UP_RGB).any()
    assert not _glow(off, UP_RGB).any() and not _glow(off, DOWN_RGB).any()  # unlit: neither colour
    vu, uu = np.nonzero(g_up)
    vd, ud = np.nonzero(r_down)
    assert (
        uu.mean() < cx < ud.mean()
    )  # up on the left half, down on the right, as seen from the hall
    assert abs(vu.mean() - v_centre) < 3 and abs(vd.mean() - v_centre) < 3
    assert ud.mean() - uu.mean() == pytest.approx(
        0.20 * fx / distance_m, rel=0.25
    )  # the glyphs 0.2 m apart


def test_an_up_arrow_is_wide_at_its_base_and_a_down_arrow_at_its_top():
    up, _ = _render(3.5, +1)
    down, _ = _render(3.5, -1)
    for rgb, colour, wide_at_bottom in ((up, UP_RGB, True), (down, DOWN_RGB, False)):
        m = _glow(rgb, colour)
        rows = np.nonzero(m.any(axis=1))[0]
        top, bottom = m[rows[1]].sum(), m[rows[-2]].sum()
        assert (bottom > top) == wide_at_bottom, (top, bottom)


def test_a_person_in_front_hides_the_lantern_and_a_wall_seen_from_behind_shows_none():
    visible, _ = _render(3.0, +1)
    person = HumanFigure(
        1, 4.5, 3.0, math.pi, 1.8, (40, 60, 150), (30, 30, 40), (220, 180, 150), 0.5
    )
    hidden, _ = _render(3.0, +1, people=[person])
    assert _glow(visible, UP_RGB).sum() > 20 and _glow(hidden, UP_RGB).sum() == 0
    inside = render_rgbd(
        _scene(),
        (9.0, 3.0, math.pi),
        [],
        None,
        CameraModel(),
        np.random.default_rng(1),
        lanterns=[_lantern(+1)],
        door_lines=DOOR,
    )[0]
    assert _glow(inside, UP_RGB).sum() == 0  # from inside the car: the back of the wall


def test_the_wall_above_an_open_door_is_the_lintel_at_the_door_line():
    fx, fy, cx, cy = CameraModel().intrinsics()
    _, depth_open = _render(3.0, 0, door=None)  # door open: no panels, the camera sees into the car
    v = int(
        cy - fy * (2.4 - 1.0) / 4.0
    )  # 2.4 m up, above the 2.1 m door, on the door line 4 m away
    assert np.median(depth_open[v, 150:170]) == pytest.approx(4000, abs=60)
    assert np.median(depth_open[int(cy), 155:165]) == pytest.approx(
        6800, abs=80
    )  # through the door: the far wall
