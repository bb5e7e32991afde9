"""Hall lanterns for the simulated camera: the lit direction arrow above each elevator door.

A lantern is a dark box flat on the wall above the door, facing the hallway, holding two arrow
glyphs side by side as seen from the hallway: UP (a triangle pointing up) on the left half, DOWN
(pointing down) on the right half. The lit arrow glows (emissive: no shading, no vignette), the
unlit one is dark grey. Each pixel's ray is intersected with the lantern's plane, so the glyphs
keep their shape under perspective, and the hit is drawn only where it is nearer than what the
frame already shows there (walls, doors, the lintel), and it writes its depth, so people drawn
later in front of it hide it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

BOX_W_M, BOX_H_M = 0.40, 0.18  # the lantern's face
FRAME_M = 0.015  # brushed-steel rim
ARROW_W_M, ARROW_H_M = 0.13, 0.11  # each glyph's base and height
ARROW_OFFSET_M = 0.10  # each glyph's centre from the box centre, along the wall
BOX_RGB = (20, 20, 24)
FRAME_RGB = (150, 154, 160)
UNLIT_RGB = (52, 52, 56)
UP_RGB = (40, 230, 90)  # green
DOWN_RGB = (240, 40, 40)  # red
DEPTH_TOLERANCE_M = (
    0.06  # the lantern stands a few cm proud of its wall: drawn unless clearly hidden
)


@dataclass(frozen=True)
class LanternBox:
    """One door's lantern: centre (x, y, z) in the floor frame, the unit wall direction from the
    door's left to its right corner (seen from the hallway), the unit normal into the hallway,
    and what it shows: +1 up, -1 down, 0 unlit."""

    x: float
    y: float
    z: float
    along: tuple[float, float]
    normal: tuple[float, float]
    lit: int = 0


def _glyphs(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the up and down triangles at face coordinates (a along the wall, b up) [m]."""
    hb = ARROW_H_M / 2
    up_a = a + ARROW_OFFSET_M  # the up glyph sits on the left (towards the door's left corner)
    dn_a = a - ARROW_OFFSET_M
    rise = (b + hb) / ARROW_H_M  # 0 at the glyph's bottom, 1 at its top
    up = (np.abs(b) <= hb) & (np.abs(up_a) <= (1.0 - rise) * ARROW_W_M / 2)
    dn = (np.abs(b) <= hb) & (np.abs(dn_a) <= rise * ARROW_W_M / 2)
    return up, dn


def draw_lanterns(
    rgb: np.ndarray,
    depth: np.ndarray,
    lanterns: Sequence[LanternBox],
    pose_xyyaw: Sequence[float],
    camera,
) -> None:
    """Draw ``lanterns`` into ``rgb`` (uint8 (H, W, 3)) and ``depth`` (float32 optical metres) in
    place, seen from a camera at ``pose_xyyaw`` with ``camera`` (a CameraModel)."""
    if not lanterns:
        return
    fx, fy, cx, cy = camera.intrinsics()
    x, y, yaw = (float(v) for v in pose_xyyaw)
    f = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    left = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    h, w = depth.shape
    for lan in lanterns:
        p0 = np.array([lan.x - x, lan.y - y, lan.z - camera.mount_height_m])
        n = np.array([lan.normal[0], lan.normal[1], 0.0])
        if float(n @ p0) >= 0.0 or float(f @ p0) < 0.3:
            continue  # seen from behind its wall, or behind the camera
        al = np.array([lan.along[0], lan.along[1], 0.0])
        corners = [
            p0 + al * sa * BOX_W_M / 2 + np.array([0, 0, sb * BOX_H_M / 2])
            for sa in (-1, 1)
            for sb in (-1, 1)
        ]
        zs = [float(f @ c) for c in corners]
        if min(zs) < 0.1:
            continue
        us = [cx - fx * float(left @ c) / z for c, z in zip(corners, zs, strict=True)]
        vs = [cy - fy * float(c[2]) / z for c, z in zip(corners, zs, strict=True)]
        u0, u1 = max(int(math.floor(min(us))), 0), min(int(math.ceil(max(us))) + 1, w)
        v0, v1 = max(int(math.floor(min(vs))), 0), min(int(math.ceil(max(vs))) + 1, h)
        if u0 >= u1 or v0 >= v1:
            continue
        uu, vv = np.meshgrid(
            np.arange(u0, u1, dtype=np.float64), np.arange(v0, v1, dtype=np.float64)
        )
        ray = (
            f[None, None]
            + left[None, None] * ((cx - uu) / fx)[..., None]
            + np.array([0, 0, 1.0]) * ((cy - vv) / fy)[..., None]
        )
        t = float(n @ p0) / (
            ray @ n
        )  # optical depth of the plane hit (the ray's forward part is 1)
        hit = ray * t[..., None] - p0
        a, b = hit @ al, hit[..., 2]
        face = (np.abs(a) <= BOX_W_M / 2) & (np.abs(b) <= BOX_H_M / 2) & (t > 0)
        vis = face & (t <= depth[v0:v1, u0:u1] + DEPTH_TOLERANCE_M)
        if not vis.any():
            continue
        up, dn = _glyphs(a, b)
        rim = (np.abs(a) > BOX_W_M / 2 - FRAME_M) | (np.abs(b) > BOX_H_M / 2 - FRAME_M)
        out = np.empty(a.shape + (3,), np.uint8)
        out[:] = BOX_RGB
        out[rim] = FRAME_RGB
        out[up] = UP_RGB if lan.lit > 0 else UNLIT_RGB
        out[dn] = DOWN_RGB if lan.lit < 0 else UNLIT_RGB
        np.copyto(rgb[v0:v1, u0:u1], out, where=vis[..., None])
        np.copyto(depth[v0:v1, u0:u1], t.astype(np.float32), where=vis)
