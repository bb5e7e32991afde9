"""Inflation and people layers of the layered costmap.

- ``InflationLayer`` (Nav2 ``InflationLayer``): every lethal cell spreads cost with distance d:
  254 at the obstacle, 253 within the inscribed radius, then ``252 exp(-k (d - r_inscribed))``
  out to the inflation radius. Distances come from one Euclidean distance transform of the
  updated window padded by the inflation radius (scipy), not from Nav2's cell-by-cell queue.
- ``PeopleLayer`` (the proxemic layer of Kirby's social costs and Lu's
  ``social_navigation_layers``): an asymmetric Gaussian around each tracked person, stretched
  ahead along their velocity, with an optional lethal core of the person's radius.
Pure: no clock, no bus.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from services.nav.core_costmap import INSCRIBED, LETHAL, NO_INFORMATION, Bounds, Costmap2D


def inflation_cost(
    distance_m: np.ndarray,
    inscribed_radius_m: float,
    inflation_radius_m: float,
    cost_scaling_factor: float,
) -> np.ndarray:
    """Nav2's ``computeCost``: uint8 cost of a cell ``distance_m`` from the nearest lethal cell."""
    d = (
        np.asarray(distance_m, float) - 1e-9
    )  # cell distances are multiples of the resolution: 3 * 0.1 must count as 0.3
    cost = np.where(
        d <= inflation_radius_m,
        252.0 * np.exp(-cost_scaling_factor * (d - inscribed_radius_m)),
        0.0,
    )
    cost = np.where(d <= inscribed_radius_m, INSCRIBED, cost)
    cost = np.where(d <= 0.0, LETHAL, cost)
    return np.clip(cost, 0, 254).astype(np.uint8)


class InflationLayer:
    def __init__(
        self,
        name: str = "inflation",
        inscribed_radius_m: float = 0.25,
        circumscribed_radius_m: float = 0.3,
        inflation_radius_m: float = 0.8,
        cost_scaling_factor: float = 5.0,
        inflate_unknown: bool = False,
    ) -> None:
        if not 0 < inscribed_radius_m <= circumscribed_radius_m <= inflation_radius_m:
            raise ValueError(
                f"need 0 < inscribed ({inscribed_radius_m}) <= circumscribed "
                f"({circumscribed_radius_m}) <= inflation radius ({inflation_radius_m})"
            )
        self.name = name
        self.inscribed_radius_m = inscribed_radius_m
        self.circumscribed_radius_m = circumscribed_radius_m
        self.inflation_radius_m = inflation_radius_m
        self.cost_scaling_factor = cost_scaling_factor
        self.inflate_unknown = inflate_unknown

    @property
    def circumscribed_cost(self) -> int:
        """Cost at the circumscribed radius: a centre cost at or above it may put the footprint in
        collision."""
        return int(
            inflation_cost(
                np.array([self.circumscribed_radius_m]),
                self.inscribed_radius_m,
                self.inflation_radius_m,
                self.cost_scaling_factor,
            )[0]
        )

    def match_size(self, master: Costmap2D) -> None:
        pass

    def on_shift(self, master: Costmap2D, dr: int, dc: int) -> None:
        pass

    def _cells(self, master: Costmap2D) -> int:
        return int(math.ceil(self.inflation_radius_m / master.resolution_m)) + 1

    def update_bounds(self, robot_xyyaw, master: Costmap2D, bounds: Bounds) -> Bounds:
        return bounds.expand(self._cells(master))

    def update_costs(self, master: Costmap2D, bounds: Bounds) -> None:
        if bounds.is_empty():
            return
        pad = self._cells(master)
        win = bounds.expand(pad).clip(master.height, master.width)
        lethal = master.data[win.slices()] == LETHAL
        if not lethal.any():
            return
        dist_m = ndimage.distance_transform_edt(~lethal) * master.resolution_m
        cost = inflation_cost(
            dist_m, self.inscribed_radius_m, self.inflation_radius_m, self.cost_scaling_factor
        )
        rs = slice(bounds.r0 - win.r0, bounds.r1 - win.r0)
        cs = slice(bounds.c0 - win.c0, bounds.c1 - win.c0)
        cost = cost[rs, cs]
        old = master.data[bounds.slices()]
        unknown = old == NO_INFORMATION
        over_unknown = cost > 0 if self.inflate_unknown else cost >= INSCRIBED
        take = np.where(unknown, over_unknown, cost > old)
        old[take] = cost[take]

    def reset(self) -> None:
        pass


class PeopleLayer:
    """Proxemic costs: ``amplitude exp(-(a^2 / 2 s_a^2 + l^2 / 2 s_l^2))`` with a (along the
    person's velocity) and l (across); s_a = sigma (1 + velocity_factor * speed) ahead of the
    person and sigma behind; l uses ``sigma_side_m``. Cells within ``person_radius_m`` are
    lethal."""

    def __init__(
        self,
        name: str = "people",
        amplitude: float = 200.0,
        sigma_m: float = 0.45,
        sigma_side_m: float = 0.4,
        velocity_factor: float = 1.0,
        person_radius_m: float = 0.25,
        cutoff_cost: float = 5.0,
        max_speed_mps: float = 2.5,
    ) -> None:
        if not 0 < amplitude <= 252 or sigma_m <= 0 or sigma_side_m <= 0:
            raise ValueError("people layer: amplitude must be in (0, 252] and sigmas positive")
        self.name = name
        self.amplitude = amplitude
        self.sigma_m = sigma_m
        self.sigma_side_m = sigma_side_m
        self.velocity_factor = velocity_factor
        self.person_radius_m = person_radius_m
        self.cutoff_cost = cutoff_cost
        self.max_speed_mps = max_speed_mps
        self.people = np.zeros((0, 4))
        self._last = Bounds.empty()
        self._changed = False

    def set_people(self, people_xyvxvy: np.ndarray) -> None:
        """(N, 4) people [x, y, vx, vy] in the costmap's frame."""
        p = np.asarray(people_xyvxvy, float).reshape(-1, 4)
        self.people = p[np.all(np.isfinite(p), axis=1)]
        self._changed = True

    def reach_m(self, speed_mps: float) -> float:
        """Distance at which a person's cost falls below the cutoff (along the stretched axis)."""
        s = self.sigma_m * (1 + self.velocity_factor * min(speed_mps, self.max_speed_mps))
        return (
            max(s, self.sigma_side_m)
            * math.sqrt(2 * math.log(max(self.amplitude / self.cutoff_cost, 1.0 + 1e-9)))
            + self.person_radius_m
        )

    def _boxes(self, master: Costmap2D) -> list[Bounds]:
        out = []
        for x, y, vx, vy in self.people:
            r = self.reach_m(math.hypot(vx, vy))
            out.append(master.world_bounds(x - r, y - r, x + r, y + r))
        return out

    def match_size(self, master: Costmap2D) -> None:
        self._last = Bounds.empty()

    def on_shift(self, master: Costmap2D, dr: int, dc: int) -> None:
        self._last = Bounds.empty()

    def update_bounds(self, robot_xyyaw, master: Costmap2D, bounds: Bounds) -> Bounds:
        if not self._changed:
            return bounds
        self._changed = False
        now = Bounds.empty()
        for b in self._boxes(master):
            now = now.union(b)
        out = bounds.union(self._last).union(now)
        self._last = now
        return out

    def update_costs(self, master: Costmap2D, bounds: Bounds) -> None:
        if bounds.is_empty() or not len(self.people):
            return
        res = master.resolution_m
        for (x, y, vx, vy), box in zip(self.people, self._boxes(master), strict=True):
            b = Bounds(
                max(box.r0, bounds.r0),
                max(box.c0, bounds.c0),
                min(box.r1, bounds.r1),
                min(box.c1, bounds.c1),
            )
            if b.is_empty():
                continue
            xs = master.origin_xy[0] + (np.arange(b.c0, b.c1) + 0.5) * res - x
            ys = master.origin_xy[1] + (np.arange(b.r0, b.r1) + 0.5) * res - y
            dx, dy = np.meshgrid(xs, ys)
            speed = min(math.hypot(vx, vy), self.max_speed_mps)
            heading = math.atan2(vy, vx) if speed > 1e-3 else 0.0
            c, s = math.cos(heading), math.sin(heading)
            a = c * dx + s * dy
            lat = -s * dx + c * dy
            sa = np.where(a > 0, self.sigma_m * (1 + self.velocity_factor * speed), self.sigma_m)
            cost = self.amplitude * np.exp(
                -(a * a / (2 * sa * sa) + lat * lat / (2 * self.sigma_side_m**2))
            )
            cost = np.where(cost < self.cutoff_cost, 0.0, cost)
            cost = cost.astype(np.uint8)
            if self.person_radius_m > 0:
                cost[dx * dx + dy * dy <= self.person_radius_m**2] = LETHAL
            old = master.data[b.slices()]
            take = (cost > 0) & ((old == NO_INFORMATION) | (cost > old))
            old[take] = cost[take]

    def reset(self) -> None:
        self._changed = True
