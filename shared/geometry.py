"""SE(2): planar rigid transforms. ``p_to = R(yaw) p_from + (x, y)``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def wrap_angle(a: float | np.ndarray) -> float | np.ndarray:
    """Wrap angle(s) to [-pi, pi)."""
    return (
        (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
        if isinstance(a, np.ndarray)
        else (a + math.pi) % (2 * math.pi) - math.pi
    )


@dataclass(frozen=True)
class SE2:
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    @staticmethod
    def identity() -> SE2:
        return SE2()

    @staticmethod
    def from_matrix(m: np.ndarray) -> SE2:
        return SE2(float(m[0, 2]), float(m[1, 2]), math.atan2(m[1, 0], m[0, 0]))

    def matrix(self) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, -s, self.x], [s, c, self.y], [0.0, 0.0, 1.0]])

    def __matmul__(self, other: SE2) -> SE2:
        """Composition: (self @ other)(p) = self(other(p))."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return SE2(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            float(wrap_angle(self.yaw + other.yaw)),
        )

    def inverse(self) -> SE2:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return SE2(
            -(c * self.x + s * self.y), -(-s * self.x + c * self.y), float(wrap_angle(-self.yaw))
        )

    def apply(self, pts: np.ndarray) -> np.ndarray:
        """Transform points of shape (..., 2)."""
        pts = np.asarray(pts, dtype=float)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        out = np.empty_like(pts)
        out[..., 0] = c * pts[..., 0] - s * pts[..., 1] + self.x
        out[..., 1] = s * pts[..., 0] + c * pts[..., 1] + self.y
        return out

    def apply_pose(self, x: float, y: float, yaw: float) -> tuple[float, float, float]:
        p = self @ SE2(x, y, yaw)
        return (p.x, p.y, p.yaw)

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.yaw)


def fit_rigid_2d(src: np.ndarray, dst: np.ndarray, weights: np.ndarray | None = None) -> SE2:
    """Closed-form least-squares rigid transform (Kabsch / Umeyama without scale).

    Returns T minimising sum w_i |T(src_i) - dst_i|^2. Needs >= 2 distinct points.
    """
    src = np.asarray(src, float)
    dst = np.asarray(dst, float)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 2 or len(src) < 2:
        raise ValueError(
            "fit_rigid_2d needs two (N>=2, 2) arrays of equal shape, "
            f"got {src.shape} and {dst.shape}"
        )
    w = np.ones(len(src)) if weights is None else np.asarray(weights, float)
    w = w / w.sum()
    mu_s = w @ src
    mu_d = w @ dst
    a = src - mu_s
    b = dst - mu_d
    # 2D Kabsch: yaw = atan2(sum w (a x b), sum w (a . b))
    sxy = np.sum(w * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]))
    sxx = np.sum(w * (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
    yaw = math.atan2(sxy, sxx)
    c, s = math.cos(yaw), math.sin(yaw)
    tx = mu_d[0] - (c * mu_s[0] - s * mu_s[1])
    ty = mu_d[1] - (s * mu_s[0] + c * mu_s[1])
    return SE2(float(tx), float(ty), yaw)


def segment_offsets(p: np.ndarray, path: np.ndarray) -> np.ndarray:
    """(N, 2) vectors from each point of ``p``'s nearest point on the polyline (M, 2) ``path``
    to the point."""
    if len(path) == 1:
        return p - path[0]
    a = path[:-1][None, :, :]
    ab = (path[1:] - path[:-1])[None, :, :]
    ap = p[:, None, :] - a
    t = np.clip(np.sum(ap * ab, axis=2) / np.maximum(np.sum(ab * ab, axis=2), 1e-12), 0.0, 1.0)
    d = ap - t[..., None] * ab
    return d[np.arange(len(p)), np.argmin(np.sum(d * d, axis=2), axis=1)]
