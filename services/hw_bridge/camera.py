"""Simulated RGBD camera: a 2.5D column renderer ("ray casting" in the Wolfenstein-3D sense,
Permadi 1996, "Ray-casting tutorial for game development and other purposes").

One ray per image column is cast through the floor's occupancy grid (``raycast.GridCaster``,
sphere tracing) and against the dynamic segments (doors, car walls). Because every wall is a
vertical plane from floor to ceiling and the camera looks horizontally, a pixel (u, v) shows the
wall of its column when the wall's optical depth is nearer than the floor (below the horizon) or
ceiling (above it) plane at that row; the plane depths depend on the row only, so the whole frame
is a few (H, W) numpy comparisons. Walls are shaded by their orientation (normals estimated from
neighbouring hit points) and distance, with a paint texture, panel seams and a skirting board;
floor and ceiling are textured in world coordinates (carpet tiles, ceiling light panels); cells
of the elevator car (``car_mask``) render as brushed steel with a dark floor. People are drawn by
``camera_figures`` as shaded humanoid primitives with a per-part depth test.

Depth is the optical (z) depth of each pixel, with the axial noise model of a structured-light
sensor, sigma(z) = 1.2 mm + 1.9 mm * (z - 0.4 m)^2 (Nguyen, Izadi, Lovell 2012, "Modeling Kinect
sensor noise for improved 3D reconstruction and tracking"), invalid (0) outside 0.3-8 m, at depth
discontinuities, on grazing surfaces and for a small random fraction of pixels.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from services.hw_bridge.camera_figures import HumanFigure, draw_figures
from services.hw_bridge.camera_lantern import LanternBox, draw_lanterns
from services.hw_bridge.raycast import GridCaster, cast_segments

__all__ = ["CameraModel", "CameraScene", "LanternBox", "HumanFigure", "render_rgbd"]

CEILING_HEIGHT_M = 2.7
DOOR_HEIGHT_M = 2.1
SKIRTING_HEIGHT_M = 0.1
RENDER_RANGE_M = 40.0  # colour is rendered this far; depth only to max_depth_m
_WALL_RGB = np.array([206, 199, 183], np.float32)  # painted plaster
_CAR_RGB = np.array([168, 176, 184], np.float32)  # brushed steel
_DOOR_RGB = np.array([142, 150, 160], np.float32)  # steel door leaves
_SKIRT_RGB = np.array([70, 62, 55], np.float32)
_FLOOR_RGB = np.array([118, 112, 104], np.float32)  # grey-brown carpet tiles
_CAR_FLOOR_RGB = np.array([72, 72, 78], np.float32)
_CEIL_RGB = np.array([214, 214, 208], np.float32)
_LIGHT_RGB = np.array([250, 250, 242], np.float32)
_LIGHT_DIR = (math.cos(0.9), math.sin(0.9))  # a fixed "window" direction in the floor frame


@dataclass(frozen=True)
class CameraModel:
    """Pinhole RGBD camera looking horizontally along the robot's heading."""

    width: int = 320
    height: int = 240
    hfov_deg: float = 60.0
    min_depth_m: float = 0.3
    max_depth_m: float = 8.0
    mount_height_m: float = 1.0

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise ValueError(
                f"camera width/height must be >= 8 pixels, got {self.width}x{self.height}"
            )
        if not 1.0 <= self.hfov_deg <= 170.0:
            raise ValueError(f"camera hfov_deg must be in [1, 170], got {self.hfov_deg}")
        if not 0.0 < self.min_depth_m < self.max_depth_m:
            raise ValueError(
                "camera needs 0 < min_depth_m < max_depth_m, "
                f"got {self.min_depth_m}, {self.max_depth_m}"
            )
        if not 0.05 < self.mount_height_m < CEILING_HEIGHT_M:
            raise ValueError(
                f"camera mount_height_m must be in (0.05, {CEILING_HEIGHT_M}), "
                f"got {self.mount_height_m}"
            )

    def intrinsics(self) -> tuple[float, float, float, float]:
        """(fx, fy, cx, cy) in pixels; square pixels, principal point at the image centre."""
        fx = (self.width / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)
        return fx, fx, (self.width - 1) / 2.0, (self.height - 1) / 2.0


@dataclass(frozen=True)
class _Tables:
    """Per-camera geometry computed once: column directions, row plane depths, vignetting."""

    tan_u: np.ndarray  # (W,) lateral slope of each column ray, + to the right
    cos_u: np.ndarray  # (W,) cosine of the column angle: optical depth = range * cos
    v_rows: np.ndarray  # (H,) row index as float32
    z_plane: np.ndarray  # (H,) depth of the floor (below the horizon) or ceiling (above)
    floor_rows: slice
    ceil_rows: slice
    vignette: np.ndarray  # (H, W) float32


_TABLES: dict[CameraModel, _Tables] = {}


def _tables(cam: CameraModel) -> _Tables:
    t = _TABLES.get(cam)
    if t is not None:
        return t
    fx, fy, cx, cy = cam.intrinsics()
    u = np.arange(cam.width, dtype=np.float64)
    tan_u = (u - cx) / fx
    v = np.arange(cam.height, dtype=np.float64)
    dv = v - cy
    with np.errstate(divide="ignore"):
        z_floor = np.where(dv > 0, cam.mount_height_m * fy / np.where(dv > 0, dv, 1), np.inf)
        z_ceil = np.where(
            dv < 0, (CEILING_HEIGHT_M - cam.mount_height_m) * fy / np.where(dv < 0, -dv, 1), np.inf
        )
    z_plane = np.minimum(z_floor, z_ceil).astype(np.float32)
    first_floor = int(np.ceil(cy + 1e-9))
    uu, vv = np.meshgrid((u - cx) / cam.width, (v - cy) / cam.height)
    vignette = (1.0 - 0.35 * (uu * uu + vv * vv)).astype(np.float32)
    t = _Tables(
        tan_u,
        1.0 / np.sqrt(1.0 + tan_u * tan_u),
        v.astype(np.float32),
        z_plane,
        slice(first_floor, cam.height),
        slice(0, first_floor),
        vignette,
    )
    _TABLES[cam] = t
    return t


class CameraScene:
    """One floor prepared for rendering: the grid caster, the car mask and fixed textures.

    ``blocked``: bool (H, W) occupancy, row 0 at the bottom (``FloorMap`` convention);
    ``car_mask``: optional bool (H, W), True on the cells of elevator cars (walls and interior).
    """

    def __init__(
        self,
        blocked: np.ndarray,
        resolution_m: float,
        origin_xy: tuple[float, float],
        car_mask: np.ndarray | None = None,
        texture_seed: int = 7,
    ) -> None:
        blocked = np.asarray(blocked, dtype=bool)
        self.caster = GridCaster.build(blocked, resolution_m, origin_xy)
        if car_mask is not None:
            car_mask = np.asarray(car_mask, dtype=bool)
            if car_mask.shape != blocked.shape:
                raise ValueError(
                    f"car_mask shape {car_mask.shape} differs from the grid's {blocked.shape}"
                )
        self.car_mask = car_mask
        self.resolution_m = float(resolution_m)
        self.origin_xy = (float(origin_xy[0]), float(origin_xy[1]))
        tex_rng = np.random.default_rng(texture_seed)  # a fixed texture, not simulation randomness
        self.noise2d = (tex_rng.standard_normal((64, 64)) * 0.5).astype(np.float32)
        self.noise1d = np.convolve(tex_rng.standard_normal(520), np.ones(8) / 8, "same")[
            4:516
        ].astype(np.float32)
        self.floor_tex, self.ceil_tex = _bake_textures(tex_rng)
        self.car_box: tuple[float, float, float, float] | None = None
        if car_mask is not None and car_mask.any():
            rr, cc = np.nonzero(car_mask)
            ox, oy = self.origin_xy
            self.car_box = (
                ox + cc.min() * resolution_m,
                ox + (cc.max() + 1) * resolution_m,
                oy + rr.min() * resolution_m,
                oy + (rr.max() + 1) * resolution_m,
            )
        self._noise: np.ndarray | None = None

    def noise_field(self, camera: CameraModel, rng: np.random.Generator) -> np.ndarray:
        """(H, W) standard-normal noise: a window at a random offset into a pool drawn once from
        ``rng`` (a fresh (H, W) draw each frame would cost a millisecond)."""
        h, w = camera.height, camera.width
        if self._noise is None or self._noise.shape[0] < h + 64 or self._noise.shape[1] < w + 64:
            self._noise = rng.standard_normal((h + 64, w + 64), dtype=np.float32)
        oy, ox = rng.integers(0, 64, 2)
        return self._noise[oy : oy + h, ox : ox + w]

    def car_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """True where world points fall on car cells (False outside the grid or without a mask)."""
        if self.car_mask is None:
            return np.zeros(np.shape(x), bool)
        h, w = self.car_mask.shape
        c = np.floor((x - self.origin_xy[0]) / self.resolution_m).astype(np.int64)
        r = np.floor((y - self.origin_xy[1]) / self.resolution_m).astype(np.int64)
        ok = (c >= 0) & (c < w) & (r >= 0) & (r < h)
        out = np.zeros(np.shape(x), bool)
        out[ok] = self.car_mask[r[ok], c[ok]]
        return out


def _bake_textures(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Floor texture (1 m period at 2 cm: 0.5 m carpet tiles with grain) and ceiling texture
    (2.4 m period at 4 cm: 0.6 m tiles with a 0.6 x 1.2 m light panel), RGB float32."""
    n = 50
    a = np.arange(n) / n
    checker = ((np.floor(a * 2)[:, None] + np.floor(a * 2)[None, :]) % 2) * 0.07
    grain = rng.standard_normal((n, n)) * 0.05
    floor = (_FLOOR_RGB[None, None] * (0.93 + checker + grain)[..., None]).astype(np.float32)
    m = 60
    b = np.arange(m) * 2.4 / m
    grid = np.mod(b, 0.6) < 0.04
    ceil = np.where((grid[:, None] | grid[None, :])[..., None], _CEIL_RGB * 0.86, _CEIL_RGB)
    panel = (b < 0.6)[:, None] & (b < 1.2)[None, :]
    ceil = np.where(panel[..., None], _LIGHT_RGB, ceil).astype(np.float32)
    return np.ascontiguousarray(floor), np.ascontiguousarray(ceil)


def _column_normals(
    hx: np.ndarray, hy: np.ndarray, rng_m: np.ndarray, dx: np.ndarray, dy: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Unit wall normals per column from neighbouring hit points (central differences over
    +-2 columns, one-sided at depth discontinuities), oriented towards the camera."""
    n = hx.size
    i = np.arange(n)
    a = np.clip(i - 2, 0, n - 1)
    b = np.clip(i + 2, 0, n - 1)
    jump_a = np.abs(rng_m[a] - rng_m) > 0.15 * rng_m + 0.1
    jump_b = np.abs(rng_m[b] - rng_m) > 0.15 * rng_m + 0.1
    a = np.where(jump_a, i, a)
    b = np.where(jump_b, i, b)
    tx = hx[b] - hx[a]
    ty = hy[b] - hy[a]
    norm = np.hypot(tx, ty)
    degenerate = norm < 1e-6
    tx = np.where(degenerate, -dy, tx)  # isolated column: assume a wall facing the camera
    ty = np.where(degenerate, dx, ty)
    norm = np.where(degenerate, 1.0, norm)
    nx, ny = -ty / norm, tx / norm
    flip = nx * dx + ny * dy > 0
    return np.where(flip, -nx, nx), np.where(flip, -ny, ny)


def render_rgbd(
    scene: CameraScene,
    pose_xyyaw: Sequence[float],
    people: Sequence[HumanFigure],
    segments: np.ndarray | None,
    camera: CameraModel,
    rng: np.random.Generator,
    lanterns: Sequence[LanternBox] = (),
    door_lines: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Render one frame from the camera at ``pose_xyyaw`` (floor frame). ``segments``: door panels
    (walls where closed); ``door_lines``: (M, 2, 2) every car door's line, open or not (the wall
    above an open door, up to the ceiling, is the lintel); ``lanterns``: hall lanterns. Returns
    (rgb uint8 (H, W, 3), depth_mm uint16 (H, W), 0 = no depth)."""
    tb = _tables(camera)
    fx, fy, cx, cy = camera.intrinsics()
    x, y, yaw = (float(v) for v in pose_xyyaw)
    cyaw, syaw = math.cos(yaw), math.sin(yaw)
    # Column rays: direction with unit forward component d_u = f - tan_u * l.
    dxu = cyaw + tb.tan_u * syaw
    dyu = syaw - tb.tan_u * cyaw
    angles = np.arctan2(dyu, dxu)
    r, door, nohit = _cast_columns(scene, segments, x, y, angles)
    ux, uy = np.cos(angles), np.sin(angles)
    hx, hy = x + r * ux, y + r * uy
    z_col = (r * tb.cos_u).astype(np.float32)
    nx, ny = _column_normals(hx, hy, r, ux, uy)
    facing = np.abs(nx * ux + ny * uy)
    res = scene.resolution_m
    car_col = scene.car_at(hx + 0.5 * res * ux, hy + 0.5 * res * uy) & ~door
    shade = _wall_shade(scene, hx, hy, nx, ny, facing, z_col, car_col | door, nohit)
    base = np.where(car_col[:, None], _CAR_RGB, _WALL_RGB)
    base = np.where(door[:, None], _DOOR_RGB, base)
    col_rgb = (base * shade[:, None]).astype(np.float32)  # (W, 3)
    lintel_rgb = (_WALL_RGB * shade[:, None]).astype(np.float32)

    # Per-pixel wall/plane selection; skirting and door-top rows from per-column thresholds.
    wall = z_col[None, :] < tb.z_plane[:, None]  # (H, W)
    img = np.empty((camera.height, camera.width, 3), np.float32)
    _planes(img, scene, tb, x, y, dxu, dyu)
    np.copyto(img, col_rgb[None], where=wall[..., None])
    v = tb.v_rows[:, None]
    v_skirt = cy + (camera.mount_height_m - SKIRTING_HEIGHT_M) * fy / z_col
    v_skirt = np.where(car_col | door, np.inf, v_skirt)
    np.copyto(
        img,
        (_SKIRT_RGB * (shade[:, None] * 0.9 + 0.1))[None],
        where=(wall & (v > v_skirt[None, :]))[..., None],
    )
    if door.any():
        v_lintel = np.where(
            door, cy - (DOOR_HEIGHT_M - camera.mount_height_m) * fy / z_col, -np.inf
        )
        np.copyto(img, lintel_rgb[None], where=(wall & (v < v_lintel[None, :]))[..., None])
    above_open, z_line = _lintel_over_open_doors(door_lines, x, y, angles, r, door, tb, camera)
    if above_open is not None:
        np.copyto(img, lintel_rgb[None], where=above_open[..., None])
    noise = scene.noise_field(camera, rng)
    img *= tb.vignette[..., None]
    img += noise[..., None] * 2.5
    np.clip(img, 0, 255, out=img)
    rgb = img.astype(np.uint8)

    depth = np.where(wall, z_col[None, :], tb.z_plane[:, None]).astype(np.float32)
    if nohit.any():
        depth[wall & nohit[None, :]] = np.inf
    if above_open is not None:
        np.copyto(depth, np.broadcast_to(z_line[None, :], depth.shape), where=above_open)
    draw_lanterns(rgb, depth, lanterns, (x, y, yaw), camera)
    draw_figures(rgb, depth, people, (x, y, yaw), camera)
    rgb = cv2.GaussianBlur(rgb, (3, 3), 0.8)  # lens blur: no pixel-sharp edges
    return rgb, _depth_mm(depth, z_col, facing, wall, camera, scene, rng)


def _cast_columns(
    scene: CameraScene, segments: np.ndarray | None, x: float, y: float, angles: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(range [m], door, nohit) per column ray: the nearer of the grid's walls and the door
    panels ``segments``; a ray that hits nothing gets RENDER_RANGE_M."""
    r = scene.caster.cast(x, y, angles, RENDER_RANGE_M)
    seg = np.zeros((0, 2, 2)) if segments is None else np.asarray(segments, float).reshape(-1, 2, 2)
    r_seg = (
        cast_segments(seg, x, y, angles, RENDER_RANGE_M) if len(seg) else np.full_like(r, np.inf)
    )
    door = r_seg < r
    r = np.minimum(r, r_seg)
    nohit = ~np.isfinite(r)
    return np.where(nohit, RENDER_RANGE_M, r), door, nohit


def _wall_shade(
    scene: CameraScene,
    hx: np.ndarray,
    hy: np.ndarray,
    nx: np.ndarray,
    ny: np.ndarray,
    facing: np.ndarray,
    z_col: np.ndarray,
    steel: np.ndarray,
    nohit: np.ndarray,
) -> np.ndarray:
    """Per-column wall brightness: orientation/distance shading, paint texture, panel seams and
    (on ``steel`` columns: car walls and doors) a brushed finish."""
    along = hx * -ny + hy * nx
    tex = scene.noise1d[(np.floor(along / 0.04).astype(np.int64)) % scene.noise1d.size] * 0.10
    seam = (np.mod(along, 1.2) < 0.035) & (z_col < 6.0)
    brushed = np.where(
        steel,
        scene.noise1d[(np.floor(along / 0.01).astype(np.int64)) % scene.noise1d.size] * 0.25,
        0.0,
    )
    light = 0.62 + 0.22 * facing + 0.16 * np.abs(nx * _LIGHT_DIR[0] + ny * _LIGHT_DIR[1])
    shade = light * (1.0 + tex + brushed) * np.where(seam, 0.82, 1.0) / (1.0 + 0.035 * z_col)
    return np.where(nohit, 0.35, shade)


def _lintel_over_open_doors(
    door_lines: np.ndarray | None,
    x: float,
    y: float,
    angles: np.ndarray,
    r: np.ndarray,
    door: np.ndarray,
    tb: _Tables,
    camera: CameraModel,
) -> tuple[np.ndarray | None, np.ndarray]:
    """(H, W) pixels showing the wall above an open (or opening) car door, and each column's
    optical depth of that door line: a column looking through a doorway sees the lintel above
    the door's height up to the ceiling, not the car's back wall."""
    if door_lines is None or len(door_lines) == 0:
        return None, np.zeros(0)
    r_line = cast_segments(
        np.asarray(door_lines, float).reshape(-1, 2, 2), x, y, angles, RENDER_RANGE_M
    )
    thru = (r_line < r - 0.02) & ~door
    if not thru.any():
        return None, np.zeros(0)
    fx, fy, cx, cy = camera.intrinsics()
    z_line = np.where(thru, r_line * tb.cos_u, np.inf).astype(np.float32)
    v_top = cy - (DOOR_HEIGHT_M - camera.mount_height_m) * fy / z_line
    mask = (
        thru[None, :]
        & (tb.v_rows[:, None] < v_top[None, :])
        & (z_line[None, :] < tb.z_plane[:, None])
    )
    return (mask if mask.any() else None), z_line


def _planes(
    img: np.ndarray,
    scene: CameraScene,
    tb: _Tables,
    x: float,
    y: float,
    dxu: np.ndarray,
    dyu: np.ndarray,
) -> None:
    """Floor (carpet tiles, dark car floor) and ceiling (tiles with light panels) into ``img``,
    sampled from textures baked in world coordinates (one gather per pixel)."""
    dxf = dxu.astype(np.float32)[None, :]
    dyf = dyu.astype(np.float32)[None, :]
    for rows, tex, period_m in (
        (tb.floor_rows, scene.floor_tex, 1.0),
        (tb.ceil_rows, scene.ceil_tex, 2.4),
    ):
        z = tb.z_plane[rows][:, None]
        if z.size == 0:
            continue
        gx = x + z * dxf
        gy = y + z * dyf
        n = tex.shape[0]
        k = n / period_m
        i = ((gx + 1000.0 * period_m) * k).astype(np.int32) % n
        j = ((gy + 1000.0 * period_m) * k).astype(np.int32) % n
        out = np.take(tex.reshape(-1, 3), i * n + j, axis=0)
        out *= (1.0 / (1.0 + 0.03 * z))[..., None]
        if tex is scene.floor_tex and scene.car_box is not None:
            x0, x1, y0, y1 = scene.car_box
            near = (gx >= x0) & (gx <= x1) & (gy >= y0) & (gy <= y1)
            if near.any():
                car = np.zeros_like(near)
                car[near] = scene.car_at(gx[near], gy[near])
                if car.any():
                    out[car] = (
                        _CAR_FLOOR_RGB / (1.0 + 0.03 * np.broadcast_to(z, car.shape)[car])[:, None]
                    )
        img[rows] = out


def _depth_mm(
    depth: np.ndarray,
    z_col: np.ndarray,
    facing: np.ndarray,
    wall: np.ndarray,
    camera: CameraModel,
    scene: CameraScene,
    rng: np.random.Generator,
) -> np.ndarray:
    """Noisy depth [mm]: axial noise sigma(z), dropouts at discontinuities, grazing angles and
    at random."""
    h, w = depth.shape
    sigma = 0.0012 + 0.0019 * np.square(np.minimum(depth, 20.0) - 0.4)
    gauss = scene.noise_field(camera, rng)
    z = depth + sigma * gauss
    bad = (z < camera.min_depth_m) | (z > camera.max_depth_m)
    # Columns at a depth step lose a pixel on each side (the projector's shadow, mixed pixels).
    step = np.abs(np.diff(z_col)) > 0.1 + 0.05 * z_col[1:]
    edge = np.zeros(w, bool)
    edge[1:] |= step
    edge[:-1] |= step
    grazing = facing < 0.2
    col_bad = edge | (grazing & (rng.random(w) < 0.6))
    if col_bad.any():
        bad |= wall & col_bad[None, :] & (depth == z_col[None, :])
    bad |= np.abs(scene.noise_field(camera, rng)) > 2.97  # about 0.3 % random holes
    z[bad] = 0.0
    return np.rint(z * 1000.0).astype(np.uint16)
