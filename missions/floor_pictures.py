"""The mission's floor pictures (``runs/demo/floors/floor_N.png``), made to be read at a glance.

One picture per floor the robot drove on: the floor's map (unknown grey, free white, walls black),
the robot's path bold with arrows along it and a mark every few tens of seconds labelled with the
mission time, start and goal marked, every elevator's car and door (the car the robot rode drawn
strong and named), the people tracks faint underneath (their ids only when asked), a legend and a
title naming the mission and its outcome. Drawn with matplotlib in the floor's own frame [m].
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shared.rosmap import FloorMap

PATH_COLOUR = "#0b5cd5"
TRACK_COLOUR = "#c03a2b"
CAR_COLOUR = "#3c78e6"
DOOR_COLOUR = "#e69500"
ARROW_EVERY_M = 2.5
CONTEXT_M = 6.0  # map shown around what the mission touched


@dataclass(frozen=True)
class CarView:
    """One elevator stop on this floor: car polygon (4, 2), door corners, whether it was ridden."""

    elevator_id: str
    car_polygon: np.ndarray
    door_left: tuple[float, float]
    door_right: tuple[float, float]
    used: bool = False


@dataclass(frozen=True)
class FloorPicture:
    """What one floor's picture shows, all in the floor's frame."""

    floor_id: str
    fmap: FloorMap
    path: Sequence[tuple[float, float, float, float]]  # (x, y, yaw, t [s since the mission start])
    tracks: Mapping[int, np.ndarray]  # track id -> (K, 2)
    cars: Sequence[CarView] = ()
    start: tuple[float, float, float] | None = None
    goal: tuple[float, float, float] | None = None
    title: str = ""
    mark_step_s: float = 0.0  # time marks' spacing; 0: from this floor's own span


def time_mark_step_s(duration_s: float) -> float:
    """A round spacing that puts about six to ten time marks on the path."""
    for step in (5.0, 10.0, 15.0, 30.0, 60.0, 120.0, 300.0, 600.0):
        if duration_s / step <= 10:
            return step
    return 1200.0


def time_marks(path: Sequence[Sequence[float]], step_s: float) -> list[tuple[float, float, float]]:
    """(x, y, t) where the path first reaches each multiple of ``step_s`` (the start excluded)."""
    out = []
    next_t = None
    for x, y, _, t in path:
        if next_t is None:
            next_t = (math.floor(t / step_s) + 1) * step_s
        if t >= next_t:
            out.append((x, y, next_t))
            next_t = (math.floor(t / step_s) + 1) * step_s
    return out


def arrow_points(
    path: Sequence[Sequence[float]], every_m: float = ARROW_EVERY_M
) -> list[tuple[float, float, float]]:
    """(x, y, heading) every ``every_m`` of path length, heading along the path."""
    pts = np.asarray([(p[0], p[1]) for p in path], float)
    if len(pts) < 2:
        return []
    seg = np.diff(pts, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    s = np.concatenate([[0.0], np.cumsum(lengths)])
    out = []
    for target in np.arange(every_m / 2, s[-1], every_m):
        i = min(int(np.searchsorted(s, target)) - 1, len(seg) - 1)
        i = max(i, 0)
        if lengths[i] <= 1e-9:
            continue
        f = (target - s[i]) / lengths[i]
        x, y = pts[i] + f * seg[i]
        out.append((float(x), float(y), math.atan2(seg[i, 1], seg[i, 0])))
    return out


def _map_rgb(fmap: FloorMap) -> np.ndarray:
    g = fmap.grid
    img = np.full(g.shape + (3,), 0.78)
    img[(g >= 0) & (g < 20)] = 1.0
    img[(g >= 20) & (g < 65)] = 0.6
    img[g >= 65] = 0.1
    return img


def _extent(pic: FloorPicture) -> tuple[float, float, float, float]:
    """What the mission touched on this floor (path, start, goal, the ridden car), grown by a
    quarter and at least ``CONTEXT_M`` each way for context, within the map."""
    f = pic.fmap
    ox, oy = f.origin[0], f.origin[1]
    mx0, mx1 = ox, ox + f.width * f.resolution_m
    my0, my1 = oy, oy + f.height * f.resolution_m
    pts = [(p[0], p[1]) for p in pic.path] + [m[:2] for m in (pic.start, pic.goal) if m]
    pts += [tuple(c) for car in pic.cars if car.used for c in np.asarray(car.car_polygon)]
    if not pts:
        return mx0, mx1, my0, my1
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    gx = max(CONTEXT_M, 0.25 * (max(xs) - min(xs)))
    gy = max(CONTEXT_M, 0.25 * (max(ys) - min(ys)))
    return (
        max(mx0, min(xs) - gx),
        min(mx1, max(xs) + gx),
        max(my0, min(ys) - gy),
        min(my1, max(ys) + gy),
    )


def draw(pic: FloorPicture, out: str | Path, track_ids: bool = False) -> list[str]:
    """Write the picture; returns the legend's labels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = pic.fmap
    ox, oy = f.origin[0], f.origin[1]
    x0, x1, y0, y1 = _extent(pic)
    aspect = (y1 - y0) / max(x1 - x0, 1e-6)
    fig, ax = plt.subplots(figsize=(12, max(4.0, min(12.0, 12 * aspect)) + 0.8))
    ax.imshow(
        _map_rgb(f),
        origin="lower",
        interpolation="nearest",
        extent=(ox, ox + f.width * f.resolution_m, oy, oy + f.height * f.resolution_m),
    )
    for tid, pts in sorted(pic.tracks.items()):
        pts = np.asarray(pts, float).reshape(-1, 2)
        ax.plot(pts[:, 0], pts[:, 1], color=TRACK_COLOUR, lw=0.8, alpha=0.25, zorder=2)
        if track_ids and len(pts):
            ax.annotate(str(tid), pts[-1], fontsize=6, color=TRACK_COLOUR, alpha=0.7, zorder=2)
    _cars(ax, pic)
    _path(ax, pic)
    if pic.start:
        ax.plot(
            pic.start[0],
            pic.start[1],
            marker="o",
            ms=13,
            mfc="#2a9d3a",
            mec="black",
            zorder=8,
            ls="",
        )
    if pic.goal:
        ax.plot(
            pic.goal[0], pic.goal[1], marker="*", ms=20, mfc="#e63946", mec="black", zorder=8, ls=""
        )
    handles = _legend_handles(pic)
    ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.85).set_zorder(10)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel(f"x [m] (floor {pic.floor_id} map frame)")
    ax.set_ylabel("y [m]")
    ax.set_title(pic.title, fontsize=11)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return [h.get_label() for h in handles]


def _cars(ax, pic: FloorPicture) -> None:
    """The elevator cars (the ridden one stronger), their doors and names."""
    for car in pic.cars:
        poly = np.asarray(car.car_polygon, float)
        ax.fill(
            poly[:, 0],
            poly[:, 1],
            color=CAR_COLOUR,
            alpha=0.45 if car.used else 0.15,
            lw=0,
            zorder=3,
        )
        ax.plot(
            *np.vstack([poly, poly[:1]]).T, color=CAR_COLOUR, lw=2.5 if car.used else 0.8, zorder=3
        )
        ax.plot(
            [car.door_left[0], car.door_right[0]],
            [car.door_left[1], car.door_right[1]],
            color=DOOR_COLOUR,
            lw=3,
            zorder=4,
        )
        c = poly.mean(axis=0)
        ax.annotate(
            car.elevator_id + (" (ridden)" if car.used else ""),
            c,
            ha="center",
            va="center",
            fontsize=8,
            color="#0a2a80",
            fontweight="bold" if car.used else "normal",
            zorder=6,
            bbox={"boxstyle": "round,pad=0.2", "fc": "white", "alpha": 0.7, "lw": 0},
        )


def _legend_handles(pic: FloorPicture) -> list:
    """The legend: path, time marks and tracks, and start, goal and cars where drawn."""
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color=PATH_COLOUR, lw=3.5, label="robot path (arrows: direction)"),
        Line2D(
            [], [], color=PATH_COLOUR, marker="o", mfc="white", ls="", label="mission time mark"
        ),
        Line2D([], [], color=TRACK_COLOUR, lw=1, alpha=0.4, label="people tracks"),
    ]
    if pic.start:
        handles.append(
            Line2D([], [], marker="o", ms=10, mfc="#2a9d3a", mec="black", ls="", label="start")
        )
    if pic.goal:
        handles.append(
            Line2D([], [], marker="*", ms=14, mfc="#e63946", mec="black", ls="", label="goal")
        )
    if pic.cars:
        handles.append(Line2D([], [], color=CAR_COLOUR, lw=2.5, label="elevator car (door orange)"))
    return handles


def _path(ax, pic: FloorPicture) -> None:
    if not pic.path:
        return
    p = np.asarray([(q[0], q[1]) for q in pic.path], float)
    ax.plot(p[:, 0], p[:, 1], color="white", lw=6, solid_capstyle="round", zorder=5)
    ax.plot(p[:, 0], p[:, 1], color=PATH_COLOUR, lw=3.5, solid_capstyle="round", zorder=6)
    for x, y, h in arrow_points(pic.path):  # a triangle marker at angle 0 points up (+y)
        ax.plot(
            x,
            y,
            marker=(3, 0, math.degrees(h) - 90.0),
            ms=10,
            mfc="#062a66",
            mec="white",
            mew=0.8,
            zorder=7,
            ls="",
        )
    ts = [q[3] for q in pic.path]
    step = pic.mark_step_s or time_mark_step_s(max(ts) - min(ts) if ts else 0.0)
    for x, y, t in time_marks(pic.path, step):
        ax.plot(x, y, marker="o", ms=7, mfc="white", mec=PATH_COLOUR, mew=2, zorder=7)
        ax.annotate(
            f"{t:.0f} s",
            (x, y),
            xytext=(6, 6),
            textcoords="offset points",
            fontsize=8,
            color="#062a66",
            zorder=9,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "alpha": 0.8, "lw": 0},
        )
