"""Hall-lantern reader: which arrow above each elevator door in view is lit, from one RGBD frame.

The lantern's place is known (``Door.lantern_xyz``), so nothing is detected: each arrow glyph (a
0.13 x 0.11 m triangle 0.10 m left (UP) or right (DOWN) of the face centre, as seen from the
hallway) is projected through the pinhole model into the image, checked against the depth image
(something nearer than the lantern by more than ``occlusion_margin_m`` hides it), and scored by
its colour: the chromatic excess (UP: green - max(red, blue); DOWN: red - max(green, blue)) above
a grey floor, summed over the glyph grown by 2 px and divided by its area. The lens blur and
JPEG's halved chroma resolution spread a 6-pixel glyph's colour over the face around it but keep
its sum: a lit glyph scores 45-200, an unlit one, the face and the plaster about 0. The glyph is
slid over the pose tolerance (``cv2.matchTemplate``) and its best position kept: the localizer's
pose is a few cm and ~1 degree off, which at 6 m moves a glyph by its own width. Pixels of
nearer things are zeroed first, so a green shirt in front is no arrow.

Pure: arrays and poses in, readings out; no clock, no bus.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from shared.building import Building, Door
from shared.geometry import SE2
from shared.msgs import RGBDFrame

FACE_W_M, FACE_H_M = 0.40, 0.18  # the lantern's face (hw_bridge README, "Hall lanterns")
ARROW_W_M, ARROW_H_M = 0.13, 0.11  # each glyph's base and height
ARROW_OFFSET_M = 0.10  # each glyph's centre from the face centre, along the wall
CHROMA_FLOOR = 15.0  # excess [0..255] below this is grey: plaster's tint, JPEG ringing
SPREAD_PX = 2  # how far the blur and JPEG's 2x2 chroma spread a glyph's colour [px]
LIT_CHANNEL = {"up": 1, "down": 0}  # the glowing channel: UP green, DOWN red


@dataclass(frozen=True)
class LanternParams:
    enabled: bool = True
    max_range_m: float = 7.0  # farther, a glyph is under ~6 px and JPEG smears its colour
    min_arrow_px: float = 4.0  # a glyph projected smaller than this (height) is not read
    max_view_angle_rad: float = 1.2  # off the face's normal; beyond, the glyph is a sliver
    lit_threshold: float = 20.0  # the glyph's chromatic excess [0..255] (unlit ~0): lit above
    occlusion_margin_m: float = 0.25  # a depth this much nearer than the lantern hides it
    max_occluded_fraction: float = 0.25  # of a glyph's pixels; more and the glyph is unread
    pose_tolerance_m: float = 0.05  # the glyph is searched this far around its projection ...
    pose_tolerance_rad: float = 0.02  # ... plus this much heading error times the range
    max_rate_hz: float = 5.0  # frames read per second at most (0: every frame)


@dataclass(frozen=True)
class LanternReading:
    """One lantern in view: ``direction`` up / down / none, ``confidence`` 0..1, and why."""

    elevator_id: str
    direction: str
    confidence: float
    range_m: float
    up_score: float  # mean excess over the glyph (nan where the glyph was hidden)
    down_score: float


def floor_doors(building: Building | None, floor_id: str) -> list[tuple[str, Door]]:
    """(elevator id, door) of every car stop on ``floor_id``."""
    if building is None:
        return []
    return [(e.id, e.stops[floor_id]) for e in building.elevators.values() if floor_id in e.stops]


def decode_rgb(jpeg: bytes) -> np.ndarray:
    """RGB uint8 (H, W, 3) of a JPEG; ValueError when it does not decode."""
    bgr = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR) if jpeg else None
    if bgr is None:
        raise ValueError("RGBDFrame: rgb_jpeg is not a decodable JPEG")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


@dataclass(frozen=True)
class Camera:
    """Pinhole camera in the floor frame: ``pose`` (x, y, yaw of the optical axis), height."""

    pose: SE2
    height_m: float
    fx: float
    fy: float
    cx: float
    cy: float

    def project(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) floor-frame points -> ((N, 2) pixel u, v; (N,) optical depth [m])."""
        c, s = math.cos(self.pose.yaw), math.sin(self.pose.yaw)
        dx, dy = pts[:, 0] - self.pose.x, pts[:, 1] - self.pose.y
        z = c * dx + s * dy
        left = -s * dx + c * dy
        zs = np.maximum(z, 1e-6)
        uv = np.stack(
            [self.cx - self.fx * left / zs, self.cy - self.fy * (pts[:, 2] - self.height_m) / zs], 1
        )
        return uv, z


def read_frame(
    frame: RGBDFrame,
    robot_pose: SE2,
    doors: Sequence[tuple[str, Door]],
    params: LanternParams,
) -> list[LanternReading]:
    """``read_lanterns`` on an RGBDFrame taken at ``robot_pose`` (floor frame); the camera is
    where the frame's ``mount`` puts it. ValueError names what makes a frame unusable."""
    if not doors:
        return []
    rgb = decode_rgb(frame.rgb_jpeg)
    depth = np.asarray(frame.depth_mm)
    if depth.shape != rgb.shape[:2]:
        raise ValueError(
            f"RGBDFrame: depth {depth.shape} and colour {rgb.shape[:2]} differ in size"
        )
    if not (frame.fx > 0 and frame.fy > 0):
        raise ValueError("RGBDFrame: intrinsics fx, fy must be positive")
    cam = Camera(
        robot_pose @ SE2(*frame.mount.as_tuple()),
        frame.mount_height_m,
        frame.fx,
        frame.fy,
        frame.cx,
        frame.cy,
    )
    return read_lanterns(rgb, depth, cam, doors, params)


def read_lanterns(
    rgb: np.ndarray,
    depth_mm: np.ndarray,
    cam: Camera,
    doors: Sequence[tuple[str, Door]],
    params: LanternParams,
) -> list[LanternReading]:
    """Every lantern of ``doors`` in view in this frame, read; lanterns not in view are left out."""
    out = []
    for eid, door in doors:
        r = _read_one(rgb, depth_mm, cam, eid, door, params)
        if r is not None:
            out.append(r)
    return out


def _glyph(door: Door, which: str) -> np.ndarray:
    """(3, 3) floor-frame corners of a glyph: UP apex up, left of centre; DOWN apex down, right."""
    lx, ly, lz = door.lantern_xyz
    ax, ay = door.along
    off = -ARROW_OFFSET_M if which == "up" else ARROW_OFFSET_M
    s = 1.0 if which == "up" else -1.0  # apex up for UP
    local = [(0.0, s * ARROW_H_M / 2), (-ARROW_W_M / 2, -s * ARROW_H_M / 2),
             (ARROW_W_M / 2, -s * ARROW_H_M / 2)]  # fmt: skip
    return np.array([(lx + ax * (off + a), ly + ay * (off + a), lz + b) for a, b in local])


def _read_one(
    rgb: np.ndarray,
    depth_mm: np.ndarray,
    cam: Camera,
    eid: str,
    door: Door,
    p: LanternParams,
) -> LanternReading | None:
    lx, ly, _ = door.lantern_xyz
    nx, ny = door.inward_normal  # into the car: the camera must be on the other side
    vx, vy = cam.pose.x - lx, cam.pose.y - ly
    rng_m = math.hypot(vx, vy)
    if rng_m > p.max_range_m or rng_m < 0.3 or -(vx * nx + vy * ny) <= 0.0:
        return None  # too far, or seen from behind its wall
    if math.acos(min(1.0, -(vx * nx + vy * ny) / rng_m)) > p.max_view_angle_rad:
        return None
    h, w = depth_mm.shape
    scores: dict[str, float] = {}
    for which in ("up", "down"):
        uv, z = cam.project(_glyph(door, which))
        if z.min() < 0.3:
            return None  # behind (or at) the camera
        (u0, v0), (u1, v1) = uv.min(0), uv.max(0)
        if u0 < 1 or v0 < 1 or u1 > w - 2 or v1 > h - 2 or v1 - v0 < p.min_arrow_px:
            return None  # not wholly in frame, or too small to read
        scores[which] = _glyph_score(rgb, depth_mm, uv, float(z.mean()), which, p)
    return _decide(eid, scores, rng_m, p)


def _glyph_score(
    rgb: np.ndarray,
    depth_mm: np.ndarray,
    uv: np.ndarray,
    z_m: float,
    which: str,
    p: LanternParams,
) -> float:
    """The glyph's chromatic excess at its best position near ``uv``, summed over the glyph
    grown by ``SPREAD_PX`` and divided by its area: the lens blur and JPEG's halved chroma
    resolution spread a small glyph's colour over the dark face around it, but keep its sum.
    Nan when something nearer hides the glyph."""
    h, w = depth_mm.shape
    px_per_m = float(uv[:, 1].max() - uv[:, 1].min()) / ARROW_H_M  # at the glyph
    tol = int(math.ceil(px_per_m * (p.pose_tolerance_m + p.pose_tolerance_rad * z_m)))
    e = SPREAD_PX
    tu0, tv0 = int(math.floor(uv[:, 0].min())) - e, int(math.floor(uv[:, 1].min())) - e
    tu1, tv1 = int(math.ceil(uv[:, 0].max())) + 1 + e, int(math.ceil(uv[:, 1].max())) + 1 + e
    tmpl = np.zeros((tv1 - tv0, tu1 - tu0), np.uint8)
    cv2.fillConvexPoly(tmpl, np.rint((uv - (tu0, tv0)) * 16).astype(np.int32), 1, cv2.LINE_8, 4)
    glyph = tmpl > 0
    near_m = z_m - p.occlusion_margin_m
    d = depth_mm[max(tv0, 0) : tv1, max(tu0, 0) : tu1].astype(np.float32) * 1e-3
    if d.shape == glyph.shape and ((d > 0) & (d < near_m))[glyph].mean() > p.max_occluded_fraction:
        return math.nan  # something stands in front of the glyph where it should be
    (ax, ay), (bx, by) = uv[1] - uv[0], uv[2] - uv[0]
    area_px = 0.5 * abs(float(ax * by - ay * bx))
    grown = cv2.dilate(tmpl, np.ones((2 * e + 1, 2 * e + 1), np.uint8)).astype(np.float32)
    u0, v0 = max(tu0 - tol, 0), max(tv0 - tol, 0)
    u1, v1 = min(tu1 + tol, w), min(tv1 + tol, h)
    win = rgb[v0:v1, u0:u1].astype(np.float32)
    if win.shape[0] < grown.shape[0] or win.shape[1] < grown.shape[1]:
        return math.nan
    ch = LIT_CHANNEL[which]
    a, b = (c for c in (0, 1, 2) if c != ch)
    # Only clearly coloured pixels count: plaster and skin are a little red (+7, +40) and,
    # summed over a grown glyph, that would add up.
    excess = np.maximum(win[..., ch] - np.maximum(win[..., a], win[..., b]) - CHROMA_FLOOR, 0.0)
    dw = depth_mm[v0:v1, u0:u1].astype(np.float32) * 1e-3
    excess[(dw > 0) & (dw < near_m)] = 0.0  # nearer things (a green shirt) are no glyph
    fit = cv2.matchTemplate(excess, grown, cv2.TM_CCORR)
    return float(fit.max()) / max(area_px, 1.0)


def _decide(
    eid: str, scores: dict[str, float], rng_m: float, p: LanternParams
) -> LanternReading | None:
    """Direction and confidence from both glyphs' scores (at most one is lit)."""
    up, down = scores["up"], scores["down"]
    t = p.lit_threshold

    def sure(s: float) -> float:  # 0 at the threshold, 1 a threshold's width away
        return min(1.0, abs(s - t) / t)

    seen = {k: s for k, s in scores.items() if not math.isnan(s)}
    lit = [k for k, s in seen.items() if s > t]
    if len(seen) == 2:
        if not lit:
            return LanternReading(eid, "none", min(sure(up), sure(down)), rng_m, up, down)
        if len(lit) == 1:
            return LanternReading(eid, lit[0], min(sure(up), sure(down)), rng_m, up, down)
        best = "up" if up - t > down - t else "down"  # both glow: not a lantern state; doubt
        return LanternReading(eid, best, 0.5 * abs(up - down) / max(up, down), rng_m, up, down)
    if len(lit) == 1:  # the other glyph hidden: one lit glyph still tells the direction
        return LanternReading(eid, lit[0], 0.5 * sure(seen[lit[0]]), rng_m, up, down)
    return None  # hidden, or only an unlit glyph in view: nothing can be said
