"""Humanoid figures for the simulated camera.

Each person is an articulated stick-and-volume model with anthropometric proportions (segment
lengths as fractions of stature after Drillis & Contini 1966, "Body segment parameters"): head,
neck, torso as an elliptical cylinder, upper arms, forearms and hands, thighs, shins and shoes.
The legs swing with ``gait_phase`` (thigh +-0.35 rad, knee flexing in swing) and the arms swing
in counter-phase. Joints are placed in 3D, projected through the pinhole model, and each segment
is drawn as a few shaded OpenCV primitives (a dark silhouette stroke, a body stroke and a
highlight, so limbs read as cylinders). Segments are painted far to near inside a figure, figures
far to near, and a depth test against the rendered scene hides what walls, doors or nearer
people occlude.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

_SHIFT = 4  # OpenCV sub-pixel bits
_ONE = 1 << _SHIFT
_HAIR = ((28, 22, 18), (58, 38, 24), (105, 75, 45), (18, 18, 20), (150, 118, 76), (95, 92, 90))
_SHOE = (38, 34, 32)
_MAX_DRAW_M = 15.0  # figures farther than this are not drawn (a few pixels tall)
# (width fraction, brightness): cylinder shading
_LIMB_SHADES = ((1.0, 0.66), (0.72, 0.86), (0.38, 1.0))


@dataclass(frozen=True)
class HumanFigure:
    """A person as the camera sees them: position [m] and heading [rad] in the floor frame,
    stature [m], clothing and skin colours (RGB 0-255) and the gait phase [rad]."""

    id: int
    x: float
    y: float
    yaw: float
    height_m: float
    shirt_rgb: tuple
    pants_rgb: tuple
    skin_rgb: tuple
    gait_phase: float


def _joints(p: HumanFigure) -> np.ndarray:
    """(19, 3) joint positions (forward, left, up) [m] in the person's frame."""
    h = p.height_m
    s = h / 1.75
    ph = p.gait_phase
    th_l = 0.5 * math.sin(ph)
    th_r = -th_l
    out = np.zeros((19, 3))
    out[0] = (0, 0, h - 0.115 * s)  # head centre
    out[1] = (0, 0, h - 0.27 * s)  # neck base
    for side, sgn, th in ((0, 1.0, th_l), (1, -1.0, th_r)):
        shoulder = np.array([0.0, sgn * 0.18 * s, 0.79 * h])  # upper-arm head, below the acromion
        arm = -0.7 * th
        elbow = shoulder + 0.186 * h * np.array([math.sin(arm), 0.02 * sgn, -math.cos(arm)])
        fore = arm + 0.25
        hand = elbow + 0.146 * h * np.array([math.sin(fore), 0.0, -math.cos(fore)])
        hip = np.array([0.0, sgn * 0.085 * s, 0.52 * h])
        # Knee flexes during swing (thigh moving forward): bend peaks mid-swing.
        bend = 0.08 + 0.35 * max(0.0, math.cos(ph + (0.0 if side == 0 else math.pi)))
        knee = hip + 0.245 * h * np.array([math.sin(th), 0.0, -math.cos(th)])
        ankle = knee + 0.246 * h * np.array([math.sin(th - bend), 0.0, -math.cos(th - bend)])
        ankle[2] = max(ankle[2], 0.035 * h)
        toe = ankle + np.array([0.15 * s, 0.0, -0.025 * h])
        out[2 + side] = shoulder
        out[4 + side] = elbow
        out[6 + side] = hand
        out[8 + side] = hip
        out[10 + side] = knee
        out[12 + side] = ankle
        out[14 + side] = toe
        out[17 + side] = hip + 0.3 * (knee - hip)  # where the trouser leg's capsule starts
    out[16] = (0, 0, 0.47 * h)  # crotch
    return out


_SHADE_CACHE: dict[tuple, list] = {}


def _shades(rgb: tuple, coarse: bool) -> list:
    """The cylinder-shading colours of ``rgb`` (every other level when ``coarse``), memoised."""
    key = (tuple(rgb[:3]), coarse)
    out = _SHADE_CACHE.get(key)
    if out is None:
        if len(_SHADE_CACHE) > 4096:
            _SHADE_CACHE.clear()
        levels = _LIMB_SHADES[::2] if coarse else _LIMB_SHADES
        out = _SHADE_CACHE[key] = [_scale(rgb, k) for _, k in levels]
    return out


def _scale(rgb: tuple, k: float) -> tuple[int, int, int]:
    return tuple(int(min(255, max(0, c * k))) for c in rgb[:3])  # type: ignore[return-value]


def draw_figures(
    rgb: np.ndarray,
    depth: np.ndarray,
    people: Sequence[HumanFigure],
    pose_xyyaw: Sequence[float],
    camera,
    v_rows: np.ndarray | None = None,
) -> None:
    """Draw ``people`` into ``rgb`` (uint8 (H, W, 3)) and ``depth`` (float32 metres (H, W),
    optical z) in place, seen from a camera at ``pose_xyyaw`` with ``camera`` (a CameraModel)."""
    if not people:
        return
    fx, fy, cx, cy = camera.intrinsics()
    x, y, yaw = (float(v) for v in pose_xyyaw)
    cyaw, syaw = math.cos(yaw), math.sin(yaw)
    order = []
    for p in people:
        dx, dy = p.x - x, p.y - y
        z = dx * cyaw + dy * syaw
        lat = -dx * syaw + dy * cyaw
        if 0.25 < z < _MAX_DRAW_M and abs(lat) < z * (cx / fx) + 0.6:
            order.append((z, p))
    order.sort(key=lambda t: -t[0])
    for _, p in order:
        _draw_one(rgb, depth, p, x, y, cyaw, syaw, fx, fy, cx, cy, camera.mount_height_m)


def _draw_one(
    rgb: np.ndarray,
    depth: np.ndarray,
    p: HumanFigure,
    x: float,
    y: float,
    cyaw: float,
    syaw: float,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    mount_m: float,
) -> None:
    H, W = depth.shape
    s = p.height_m / 1.75
    cp, sp = math.cos(p.yaw), math.sin(p.yaw)
    j = _joints(p)
    wx = p.x + j[:, 0] * cp - j[:, 1] * sp - x
    wy = p.y + j[:, 0] * sp + j[:, 1] * cp - y
    zc = wx * cyaw + wy * syaw  # optical depth of each joint
    if zc.min() < 0.15:
        return
    lat = -wx * syaw + wy * cyaw
    u = cx - fx * lat / zc
    v = cy - fy * (j[:, 2] - mount_m) / zc
    z0 = float(zc[16])
    px_per_m = fx / z0
    pad = 0.25 * s * px_per_m + 3
    x0, x1 = int(max(0, math.floor(u.min() - pad))), int(min(W, math.ceil(u.max() + pad)))
    y0, y1 = (
        int(max(0, math.floor(v.min() - 0.2 * s * px_per_m - 3))),
        int(min(H, math.ceil(v.max() + pad))),
    )
    if x1 - x0 < 2 or y1 - y0 < 2:
        return
    # View geometry: how much of the person's lateral axis lies in the image plane.
    to_cam = math.atan2(-(p.y - y), -(p.x - x))
    rel = to_cam - p.yaw
    side_cos = abs(math.cos(rel))  # 1 seen from the front or back, 0 from the side
    facing = math.cos(rel) > -0.2  # face visible
    canvas = rgb[y0:y1, x0:x1].copy()
    dcan = np.full((y1 - y0, x1 - x0), np.inf, np.float32)
    pts = [
        tuple(q)
        for q in np.stack([(u - x0) * _ONE, (v - y0) * _ONE], axis=1)
        .round()
        .astype(np.int32)
        .tolist()
    ]
    u, v = u.tolist(), v.tolist()
    for zpart, kind, payload in _figure_parts(p, zc.tolist(), z0, s):
        k = px_per_m * z0 / max(zpart, 0.2)
        if kind == "limb":
            _draw_limb(canvas, dcan, pts, payload, k, zpart)
        elif kind == "torso":
            _draw_torso(canvas, dcan, p, u, v, x0, y0, k, s, side_cos, zpart)
        else:
            _draw_head(canvas, dcan, p, pts, u, v, x0, y0, k, s, side_cos, facing, float(zpart))
    vis = dcan < depth[y0:y1, x0:x1]
    np.copyto(rgb[y0:y1, x0:x1], canvas, where=vis[..., None])
    np.copyto(depth[y0:y1, x0:x1], dcan, where=vis)


def _figure_parts(p: HumanFigure, zl: list, z0: float, s: float) -> list:
    """The figure's segments as (sort depth, kind, payload), far to near; a limb's payload is
    (joint a, joint b, radius [m], colour)."""
    parts = []
    shirt, pants, skin = p.shirt_rgb, p.pants_rgb, p.skin_rgb
    long_sleeves = p.id % 3 != 0
    for side in (0, 1):
        zs = zl[2 + side]
        parts.append((zs - 0.04 * s, "limb", (2 + side, 4 + side, 0.06 * s, shirt)))
        parts.append(
            (
                zl[4 + side] - 0.04 * s,
                "limb",
                (4 + side, 6 + side, 0.05 * s, shirt if long_sleeves else skin),
            )
        )
        parts.append((zl[6 + side] - 0.05 * s, "limb", (6 + side, 6 + side, 0.045 * s, skin)))
        parts.append((zl[10 + side] - 0.06 * s, "limb", (17 + side, 10 + side, 0.09 * s, pants)))
        parts.append((zl[12 + side] - 0.06 * s, "limb", (10 + side, 12 + side, 0.07 * s, pants)))
        parts.append((zl[12 + side] - 0.07 * s, "limb", (12 + side, 14 + side, 0.045 * s, _SHOE)))
    parts.append((z0 - 0.11 * s, "torso", None))
    parts.append((z0 - 0.16 * s, "head", None))
    parts.sort(key=lambda t: -t[0])
    return parts


def _draw_limb(canvas, dcan, pts, payload: tuple, k: float, zpart: float) -> None:
    """A limb segment as shaded strokes (a cylinder), and its depth."""
    a, b, rad_m, colour = payload
    t = max(1, int(round(2 * rad_m * k)))
    pa, pb = pts[a], pts[b]
    for (frac, _), c in zip(
        _LIMB_SHADES[::2] if t < 4 else _LIMB_SHADES, _shades(colour, t < 4), strict=True
    ):
        tt = max(1, int(round(t * frac)))
        off = int(-0.12 * (t - tt) * _ONE)
        cv2.line(canvas, (pa[0] + off, pa[1]), (pb[0] + off, pb[1]), c, tt, cv2.LINE_AA, _SHIFT)
    cv2.line(dcan, pa, pb, float(zpart), t + 2, cv2.LINE_8, _SHIFT)


def _half_width(a_m: float, b_m: float, side_cos: float) -> float:
    """Silhouette half-width [m] of an elliptical section with semi-axes ``a_m`` (lateral) and
    ``b_m`` (front-back), seen with ``side_cos`` of its lateral axis in the image plane."""
    return math.hypot(a_m * side_cos, b_m * (1.0 - side_cos * side_cos) ** 0.5)


def _draw_torso(canvas, dcan, p: HumanFigure, u, v, x0, y0, k, s, side_cos, zpart) -> None:
    """Shirt and trouser top as shaded polygons between neck, shoulders, hips and crotch."""
    ws = _half_width(0.20 * s, 0.12 * s, side_cos) * k
    wh = _half_width(0.17 * s, 0.11 * s, side_cos) * k
    top = (u[2] + u[3]) / 2 - x0, (v[2] + v[3]) / 2 - y0
    neck = u[1] - x0, v[1] - y0
    hip = (u[8] + u[9]) / 2 - x0, (v[8] + v[9]) / 2 - y0
    crotch = u[16] - x0, v[16] - y0
    waist = 0.45 * top[0] + 0.55 * hip[0], 0.45 * top[1] + 0.55 * hip[1]
    shirt_poly = np.array(
        [
            (neck[0] - 0.4 * ws, neck[1]),
            (top[0] - 0.8 * ws, top[1] - 0.07 * k),
            (top[0] - ws, top[1] - 0.01 * k),
            (waist[0] - 0.85 * ws, waist[1]),
            (hip[0] - wh, hip[1]),
            (hip[0] + wh, hip[1]),
            (waist[0] + 0.85 * ws, waist[1]),
            (top[0] + ws, top[1] - 0.01 * k),
            (top[0] + 0.8 * ws, top[1] - 0.07 * k),
            (neck[0] + 0.4 * ws, neck[1]),
        ]
    )
    pants_poly = np.array(
        [
            (hip[0] - wh, hip[1] - 0.02 * k),
            (hip[0] + wh, hip[1] - 0.02 * k),
            (crotch[0] + 0.8 * wh, crotch[1]),
            (crotch[0] - 0.8 * wh, crotch[1]),
        ]
    )
    for poly, colour in ((pants_poly, p.pants_rgb), (shirt_poly, p.shirt_rgb)):
        ip = (poly * _ONE).round().astype(np.int32)
        centre = poly.mean(axis=0)
        for (frac, _), c in zip(_LIMB_SHADES, _shades(colour, False), strict=True):
            q = (
                centre
                + (poly - centre) * np.array([frac, 0.75 + 0.25 * frac])
                + np.array([-0.1 * (1 - frac) * ws, 0])
            )
            cv2.fillPoly(canvas, [(q * _ONE).round().astype(np.int32)], c, cv2.LINE_AA, _SHIFT)
        cv2.fillPoly(dcan, [ip], float(zpart), cv2.LINE_8, _SHIFT)


def _draw_head(
    canvas, dcan, p: HumanFigure, pts, u, v, x0, y0, k, s, side_cos, facing, zpart
) -> None:
    """Neck, head (skin) with hair, and a hint of a face when it is turned to the camera."""
    lw = cv2.LINE_AA
    skin = p.skin_rgb
    hair = _HAIR[p.id % len(_HAIR)]
    neck_t = max(1, int(round(0.11 * s * k)))
    cv2.line(canvas, pts[1], pts[0], _scale(skin, 0.8), neck_t, lw, _SHIFT)
    ax = max(1.0, (0.078 * side_cos + 0.098 * (1 - side_cos)) * s * k)
    ay = max(1.0, 0.118 * s * k)
    c = ((u[0] - x0) * _ONE, (v[0] - y0) * _ONE)
    ci = (int(round(c[0])), int(round(c[1])))
    axes = (int(round(ax * _ONE)), int(round(ay * _ONE)))
    cv2.ellipse(canvas, ci, axes, 0, 0, 360, _scale(skin, 0.75), -1, lw, _SHIFT)
    inner = (int(round(ax * 0.78 * _ONE)), int(round(ay * 0.85 * _ONE)))
    cv2.ellipse(
        canvas,
        (ci[0] - int(0.1 * ax * _ONE), ci[1]),
        inner,
        0,
        0,
        360,
        _scale(skin, 1.0),
        -1,
        lw,
        _SHIFT,
    )
    hair_axes = (int(round(ax * 1.06 * _ONE)), int(round(ay * 1.04 * _ONE)))
    hair_c = (ci[0], ci[1] - int(0.05 * ay * _ONE))
    if facing:
        cv2.ellipse(canvas, hair_c, hair_axes, 0, 180, 360, hair, -1, lw, _SHIFT)
        if ay > 7:  # eyes and mouth once the head is big enough to show them
            ex = int(0.38 * ax * side_cos * _ONE)
            ey = ci[1] + int(0.05 * ay * _ONE)
            r = max(1, int(0.1 * ax * _ONE))
            for sx in (-1, 1):
                cv2.circle(canvas, (ci[0] + sx * ex, ey), r, (35, 30, 30), -1, lw, _SHIFT)
            cv2.line(
                canvas,
                (ci[0] - ex // 2, ci[1] + int(0.5 * ay * _ONE)),
                (ci[0] + ex // 2, ci[1] + int(0.5 * ay * _ONE)),
                _scale(skin, 0.55),
                1,
                lw,
                _SHIFT,
            )
    else:
        cv2.ellipse(canvas, hair_c, hair_axes, 0, 0, 360, hair, -1, lw, _SHIFT)
    cv2.ellipse(
        dcan,
        ci,
        (int(round(ax * 1.1 * _ONE)), int(round(ay * 1.1 * _ONE))),
        0,
        0,
        360,
        float(zpart),
        -1,
        cv2.LINE_8,
        _SHIFT,
    )
    cv2.line(dcan, pts[1], pts[0], float(zpart), neck_t + 1, cv2.LINE_8, _SHIFT)


_SHIRTS = (
    (235, 235, 230),
    (30, 32, 38),
    (40, 60, 110),
    (120, 125, 130),
    (150, 30, 35),
    (70, 110, 160),
    (200, 180, 140),
    (60, 90, 60),
    (180, 90, 40),
    (110, 40, 90),
    (220, 200, 60),
    (90, 60, 45),
)
_PANTS = (
    (35, 50, 85),
    (25, 25, 28),
    (60, 65, 70),
    (150, 130, 100),
    (45, 55, 110),
    (90, 80, 65),
    (110, 110, 115),
)
_SKINS = (
    (241, 203, 175),
    (224, 172, 138),
    (198, 140, 100),
    (160, 105, 70),
    (115, 75, 50),
    (85, 55, 38),
)


def random_appearance(
    rng: np.random.Generator,
) -> tuple[tuple[int, int, int], tuple[int, int, int], tuple[int, int, int]]:
    """(shirt, pants, skin) RGB drawn from everyday clothing and skin-tone palettes, jittered."""

    def pick(pal: tuple, jitter: int) -> tuple[int, int, int]:
        base = np.array(pal[int(rng.integers(len(pal)))], float)
        jittered = np.clip(base + rng.integers(-jitter, jitter + 1, 3), 0, 255)
        return tuple(int(c) for c in jittered)  # type: ignore[return-value]

    return pick(_SHIRTS, 18), pick(_PANTS, 12), pick(_SKINS, 8)
