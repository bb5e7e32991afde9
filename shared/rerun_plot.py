"""The PNG timeline of ``liftnav log rerun --diff``: per output key (and per elevator for door
states) the recorded value and the rerun's over log time, the moments they differ marked below,
the first difference as a red line.

What is drawn per message type is one field (``PLOT_FIELDS``): a state as a category (door
state, nav state, mission phase, floor), else a number; ``len:tracks`` is a list's length.
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dc_field
from pathlib import Path
from typing import Any

from shared.rerun_compare import Sample

# type name -> (field drawn, the field that splits one key into panels)
PLOT_FIELDS: dict[str, tuple[str, str]] = {
    "DoorState": ("state", "elevator_id"),
    "FloorState": ("floor_id", ""),
    "NavStatus": ("state", ""),
    "TaskStatus": ("phase", ""),
    "PoseEstimate": ("pose.x", ""),
    "Path": ("len:poses", ""),
    "Twist": ("linear_mps", ""),
    "PeopleTracks": ("len:tracks", ""),
    "OccupancyGrid": ("floor_id", ""),
    "HelpRequest": ("action", ""),
    "ElevatorClaim": ("action", "elevator_id"),
}


def value_of(msg: Any, path: str) -> Any:
    """A message's field by dotted path (``len:NAME``: a list field's length); None if absent."""
    length = path.startswith("len:")
    obj = msg
    for part in path.removeprefix("len:").split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            return None
    return len(obj) if length else obj


def _plot_field(samples: list[Sample]) -> tuple[str, str]:
    for s in samples:
        name = type(s.msg).__name__
        if name in PLOT_FIELDS:
            return PLOT_FIELDS[name]
        fields = getattr(s.msg, "__struct_fields__", ())
        num = next(
            (f for f in fields if isinstance(getattr(s.msg, f), (int, float)) and f != "header"), ""
        )
        return num, ""
    return "", ""


@dataclass
class Panel:
    title: str
    key: str
    field: str
    recorded: list = dc_field(default_factory=list)  # (log ns, value)
    rerun: list = dc_field(default_factory=list)
    differ_ns: list = dc_field(default_factory=list)  # recorded messages not reproduced
    first_ns: int | None = None


def panels(
    recorded: dict[str, list[Sample]], rerun: dict[str, list[Sample]], comparison: dict
) -> list[Panel]:
    """One panel per key (per elevator for door states), with its own differences."""
    out = []
    for key in sorted(set(recorded) | set(rerun)):
        rec, new = recorded.get(key, []), rerun.get(key, [])
        fld, split = _plot_field(rec or new)
        if not fld:
            continue
        groups: dict[str, Panel] = {}

        def panel(s: Sample, key=key, fld=fld, split=split, groups=groups) -> Panel:
            group = str(value_of(s.msg, split)) if split else ""
            title = key + (f"  {split}={group}" if split else "")
            return groups.setdefault(group, Panel(title, key, fld))

        for s in rec:
            panel(s).recorded.append((s.t_ns, value_of(s.msg, fld)))
        for s in new:
            panel(s).rerun.append((s.t_ns, value_of(s.msg, fld)))
        info = comparison["keys"].get(key, {})
        for s in info.get("differing_samples", []):
            p = panel(s)
            p.differ_ns.append(s.t_ns)
            p.first_ns = s.t_ns if p.first_ns is None else min(p.first_ns, s.t_ns)
        out.extend(groups[g] for g in sorted(groups))
    return out


def draw_timeline(
    recorded: dict[str, list[Sample]],
    rerun: dict[str, list[Sample]],
    comparison: dict,
    t0_ns: int,
    path: str | Path,
    title: str,
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = panels(recorded, rerun, comparison)
    fig, axes = plt.subplots(
        max(len(rows), 1),
        1,
        figsize=(12, 1.9 * max(len(rows), 1) + 0.8),
        sharex=True,
        squeeze=False,
    )
    for ax, p in zip(axes[:, 0], rows, strict=False):
        _draw_panel(ax, p.field, p.recorded, p.rerun, t0_ns)
        ax.set_title(p.title, fontsize=9, loc="left")
        for t in p.differ_ns:
            ax.axvline((t - t0_ns) / 1e9, ymin=0, ymax=0.06, color="crimson", lw=0.6)
        if p.first_ns is not None:
            ax.axvline((p.first_ns - t0_ns) / 1e9, color="crimson", lw=1.2, ls=":")
        n = len(p.recorded)
        ax.text(
            1.0,
            1.02,
            f"{n - len(p.differ_ns)}/{n} recorded reproduced",
            transform=ax.transAxes,
            ha="right",
            va="bottom",
            fontsize=8,
        )
    axes[0, 0].legend(loc="upper left", fontsize=8, ncols=3)
    axes[-1, 0].set_xlabel("log time [s]")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _draw_panel(ax, fld: str, rec: list, new: list, t0_ns: int) -> None:
    values = [v for _, v in (*rec, *new) if v is not None]
    categorical = any(isinstance(v, (str, bool)) for v in values)
    cats = sorted({str(v) for v in values}) if categorical else []

    def ys(points):
        return [cats.index(str(v)) if categorical else v for _, v in points if v is not None]

    def xs(points):
        return [(t - t0_ns) / 1e9 for t, v in points if v is not None]

    ax.step(xs(rec), ys(rec), where="post", lw=2.2, color="tab:blue", alpha=0.55, label="recorded")
    ax.step(xs(new), ys(new), where="post", lw=1.0, color="tab:orange", ls="--", label="rerun")
    ax.plot([], [], color="crimson", lw=1.2, ls=":", label="first difference")
    if categorical:
        ax.set_yticks(range(len(cats)), cats, fontsize=8)
        ax.set_ylim(-0.5, len(cats) - 0.5)
    ax.set_ylabel(fld, fontsize=8)
    ax.grid(alpha=0.3)
