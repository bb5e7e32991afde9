"""``liftnav align --plot``: both floors' walls overlaid in the target floor's frame after
alignment."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from services.map_mux.core_refine import occupied_points
from shared.geometry import SE2
from shared.rosmap import FloorMap


def plot_overlay(
    src_map: FloorMap,
    dst_map: FloorMap,
    t: SE2,
    path: str | Path,
    title: str = "",
    src_features: np.ndarray | None = None,
    dst_features: np.ndarray | None = None,
    max_points: int = 60000,
) -> None:
    """Write a PNG: target walls (black), source walls moved by ``t`` (red), features (circles /
    crosses)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dst = occupied_points(dst_map)
    src = t.apply(occupied_points(src_map))
    dst = dst[:: max(1, len(dst) // max_points)]
    src = src[:: max(1, len(src) // max_points)]
    fig, ax = plt.subplots(figsize=(10, 8), dpi=120)
    ax.scatter(dst[:, 0], dst[:, 1], s=0.2, c="black", label="target floor walls", rasterized=True)
    ax.scatter(
        src[:, 0],
        src[:, 1],
        s=0.2,
        c="tab:red",
        alpha=0.6,
        label="aligned floor walls",
        rasterized=True,
    )
    if dst_features is not None and len(dst_features):
        ax.scatter(
            dst_features[:, 0],
            dst_features[:, 1],
            s=60,
            facecolors="none",
            edgecolors="tab:blue",
            label="target features",
        )
    if src_features is not None and len(src_features):
        moved = t.apply(src_features)
        ax.scatter(
            moved[:, 0], moved[:, 1], s=40, marker="x", c="tab:green", label="aligned features"
        )
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    leg = ax.legend(loc="upper right", fontsize=8)
    for h in leg.legend_handles:
        h.set_sizes([30])
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
