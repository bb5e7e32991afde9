"""The social-force step of the simulated crowd (Helbing & Molnar 1995, "Social force model
for pedestrian dynamics"): relaxation to the desired velocity plus exponential repulsion from
other people, robots and walls (wall distance from the floor's ray-casting clearance field). A
step into a robot keeps its part along the body; a step into a wall or through a closed door's
panels keeps its part along that wall or door, else it is refused. One vectorised step serves
the people of every floor."""

from __future__ import annotations

import math

import numpy as np

from services.hw_bridge.core_people import (
    ROBOT_SOCIAL_MARGIN_M,
    SQUEEZE_CLEAR_M,
    STRIDE_M,
    BuildingGrids,
    Person,
    RobotBody,
)

_A_PEOPLE, _B_PEOPLE = 2.0, 0.3  # social force strength [m/s^2] and range [m]
_A_WALL, _B_WALL = 3.0, 0.15
_TAU_S = 0.5


def _crosses(
    a: np.ndarray, b: np.ndarray, fa: np.ndarray, segs: np.ndarray, fs: np.ndarray
) -> np.ndarray:
    """(N,) moves a -> b (on floors ``fa``) that cross any of ``segs`` (M, 2, 2) on floors ``fs``
    (rows of NaN never cross: a door standing open)."""
    out = np.zeros(len(a), bool)
    if len(segs) == 0 or len(a) == 0:
        return out
    mid = segs.mean(axis=1)
    near = (fa[:, None] == fs[None, :]) & (
        np.hypot(a[:, None, 0] - mid[None, :, 0], a[:, None, 1] - mid[None, :, 1]) < 1.5
    )
    rows = np.flatnonzero(near.any(axis=1))  # (only people close to a door: a step is a few cm)
    if rows.size == 0:
        return out
    out[rows] = _crossing(a[rows], b[rows], fa[rows], segs, fs)
    return out


def _crossing(
    a: np.ndarray, b: np.ndarray, fa: np.ndarray, segs: np.ndarray, fs: np.ndarray
) -> np.ndarray:
    p, r = a[:, None, :], (b - a)[:, None, :]
    q, s = segs[None, :, 0, :], (segs[:, 1] - segs[:, 0])[None, :, :]
    den = r[..., 0] * s[..., 1] - r[..., 1] * s[..., 0]
    qp = q - p
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[..., 0] * s[..., 1] - qp[..., 1] * s[..., 0]) / den
        u = (qp[..., 0] * r[..., 1] - qp[..., 1] * r[..., 0]) / den
    hit = (
        (np.abs(den) > 1e-12)
        & (t >= 0)
        & (t <= 1)
        & (u >= 0)
        & (u <= 1)
        & (fa[:, None] == fs[None, :])
    )
    return hit.any(axis=1)


def social_step_building(
    grids: BuildingGrids,
    people: list[Person],
    goals: np.ndarray,
    robots: dict[str, list[RobotBody]],
    radius_m: float,
    dt_s: float,
    squeeze: np.ndarray | None = None,
    walls: tuple[np.ndarray, np.ndarray] | None = None,
    keep_out: np.ndarray | None = None,
) -> None:
    """One social-force step for the walking people of every floor (in place). ``goals``: (N, 2)
    steering points; ``robots``: robot bodies per floor to avoid; ``squeeze``: (N,) people in a
    tight place (getting into or out of a car, or walking on after a stall) who pass a robot as
    close as its body allows;
    ``walls``: (segments (M, 2, 2), their floors' indices (M,)) a step may not cross (closed
    door panels); ``keep_out``: (N,) people a step may not take into a car (all but those
    boarding or getting out). People interact only with people and robots of their own floor."""
    n = len(people)
    if n == 0:
        return
    fi = np.array([grids.index[p.floor_id] for p in people])
    pos = np.array([[p.x, p.y] for p in people])
    vel = np.array([[p.vx, p.vy] for p in people])
    v0 = np.array([p.speed_mps for p in people])
    bodies = [(grids.index[f], r) for f, rs in robots.items() for r in rs if f in grids.index]
    to_goal = goals - pos
    dist_goal = np.linalg.norm(to_goal, axis=1)
    desired = np.where(
        dist_goal[:, None] > 1e-6, to_goal / np.maximum(dist_goal, 1e-6)[:, None], 0.0
    )
    speed_des = np.minimum(v0, dist_goal / 0.6)  # slow down on arrival
    force = (desired * speed_des[:, None] - vel) / _TAU_S
    d = pos[:, None, :] - pos[None, :, :]
    dn = np.sqrt(np.einsum("ijk,ijk->ij", d, d))
    dn[fi[:, None] != fi[None, :]] = np.inf
    np.fill_diagonal(dn, np.inf)
    mag = _A_PEOPLE * np.exp((2 * radius_m - dn) / _B_PEOPLE)
    force += np.einsum("ij,ijk->ik", mag / np.maximum(dn, 1e-6), d)
    # robots: by the distance to the footprint (the circle a turning one sweeps), along its
    # normal; a squeezer as close as the body allows (a centre distance pushed a walker between
    # a robot and a wall into the door's recess there)
    for f, r in bodies:
        on = np.flatnonzero(fi == f)
        gap = r.gap(pos[on, 0], pos[on, 1])
        tight = np.zeros(len(on), bool) if squeeze is None else squeeze[on]
        a = np.where(tight, _A_PEOPLE, 2.5 * _A_PEOPLE)
        margin = np.where(tight, 0.0, ROBOT_SOCIAL_MARGIN_M)
        mag = a * np.exp((radius_m + margin - gap) / _B_PEOPLE)
        force[on] += mag[:, None] * r.outward(pos[on, 0], pos[on, 1])
    # walls: clearance and its gradient from the casters' step fields
    h = 0.1
    probe = np.concatenate([pos, pos + [h, 0], pos - [h, 0], pos + [0, h], pos - [0, h]])
    c = grids.clearance(np.tile(fi, 5), probe).reshape(5, n)
    g = np.stack([(c[1] - c[2]) / (2 * h), (c[3] - c[4]) / (2 * h)], axis=1)
    gnorm = np.maximum(np.linalg.norm(g, axis=1), 1e-6)
    force += (_A_WALL * np.exp((radius_m - c[0]) / _B_WALL))[:, None] * g / gnorm[:, None]
    vel = vel + force * dt_s
    sp = np.linalg.norm(vel, axis=1)
    vmax = 1.3 * v0
    vel = np.where((sp > vmax)[:, None], vel * (vmax / np.maximum(sp, 1e-9))[:, None], vel)
    new = pos + vel * dt_s
    _slide_past_robots(pos, new, fi, bodies, squeeze, radius_m)

    _keep_out_of_walls(grids, fi, pos, new, g, radius_m, walls, keep_out)
    vel = (new - pos) / dt_s
    for i, p in enumerate(people):
        p.x, p.y = float(new[i, 0]), float(new[i, 1])
        p.vx, p.vy = float(vel[i, 0]), float(vel[i, 1])
        s = math.hypot(p.vx, p.vy)
        if s > 0.05:
            p.yaw = math.atan2(p.vy, p.vx)
        p.gait_phase = (p.gait_phase + 2 * math.pi * s * dt_s / STRIDE_M) % (2 * math.pi)


def _keep_out_of_walls(
    grids: BuildingGrids,
    fi: np.ndarray,
    pos: np.ndarray,
    new: np.ndarray,
    wall_grad: np.ndarray,
    radius_m: float,
    walls: tuple[np.ndarray, np.ndarray] | None,
    keep_out: np.ndarray | None,
) -> None:
    """Steps into a wall, a car (``keep_out``) or through a closed door keep their part along
    it, else stay (``new`` in place): a walker pressed into a door's recess by a robot in front
    of it, its whole step refused, stood there for ever, holding the car's door open."""

    def refused(rows: np.ndarray, to: np.ndarray) -> np.ndarray:
        f = fi[rows]
        out = grids.is_blocked(f, to, None if keep_out is None else keep_out[rows])
        out |= grids.clearance(f, to) < 0.5 * radius_m
        if walls is not None:
            out |= _crosses(pos[rows], to, f, walls[0], walls[1])
        return out

    bad = refused(np.arange(len(pos)), new)
    if bad.any():
        rows = np.flatnonzero(bad)
        along = _along_obstacles(pos[rows], new[rows] - pos[rows], fi[rows], wall_grad[rows], walls)
        ok = ~refused(rows, pos[rows] + along)
        new[rows[ok]] = pos[rows[ok]] + along[ok]
        bad[rows[ok]] = False
    new[bad] = pos[bad]


def _along_obstacles(
    pos: np.ndarray,
    step: np.ndarray,
    fi: np.ndarray,
    wall_grad: np.ndarray,
    walls: tuple[np.ndarray, np.ndarray] | None,
) -> np.ndarray:
    """The refused steps' parts along what refused them: the nearest closed door's panel line
    within 1 m on the person's floor, else the wall (normal to the clearance gradient)."""
    out = step.copy()
    gn = wall_grad / np.maximum(np.linalg.norm(wall_grad, axis=1), 1e-9)[:, None]
    into = np.minimum(np.einsum("ij,ij->i", out, gn), 0.0)
    out -= into[:, None] * gn
    if walls is None or len(walls[0]) == 0:
        return out
    segs, fs = walls
    mid = segs.mean(axis=1)
    dist = np.hypot(pos[:, None, 0] - mid[None, :, 0], pos[:, None, 1] - mid[None, :, 1])
    dist[(fi[:, None] != fs[None, :]) | np.isnan(dist)] = np.inf
    j = np.argmin(dist, axis=1) if dist.size else np.zeros(len(pos), int)
    door = np.isfinite(dist[np.arange(len(pos)), j]) & (dist[np.arange(len(pos)), j] < 1.0)
    if door.any():
        t = segs[j[door], 1] - segs[j[door], 0]
        t /= np.maximum(np.linalg.norm(t, axis=1), 1e-9)[:, None]
        out[door] = np.einsum("ij,ij->i", step[door], t)[:, None] * t
    return out


def _slide_past_robots(
    pos: np.ndarray,
    new: np.ndarray,
    fi: np.ndarray,
    bodies: list[tuple[int, RobotBody]],
    squeeze: np.ndarray | None,
    radius_m: float,
) -> None:
    """Nobody walks into a robot: a step that would take a person's centre closer than their
    radius (a squeezer: SQUEEZE_CLEAR_M; anyone: radius_m from a turning robot's swept circle)
    keeps only its part along the body (``new`` in place); one that still presses in stays."""
    n = len(pos)
    near = np.full(n, radius_m) if squeeze is None else np.where(squeeze, SQUEEZE_CLEAR_M, radius_m)
    for f, r in bodies:
        on = np.flatnonzero(fi == f)
        keep = np.full(len(on), radius_m) if r.turning else near[on]
        g_old = r.gap(pos[on, 0], pos[on, 1])
        g_new = r.gap(new[on, 0], new[on, 1])
        hit = (g_new < keep) & (g_new < g_old)
        if not hit.any():
            continue
        i = on[hit]
        out = r.outward(pos[i, 0], pos[i, 1])
        step = new[i] - pos[i]
        step -= np.minimum(np.einsum("ij,ij->i", step, out), 0.0)[:, None] * out
        slid = pos[i] + step
        g = r.gap(slid[:, 0], slid[:, 1])
        still = (g < keep[hit]) & (g < g_old[hit] - 1e-6)
        slid[still] = pos[i[still]]
        new[i] = slid
