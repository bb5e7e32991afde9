"""``liftnav log plot LOG --out timeline.png``: a mission at a glance, from its log.

One figure, six panels on a shared time axis (seconds since the log's start, on the deployment's
clock, see ``shared.foxglove.timebase``):

1. mission phase (TaskStatus.phase) as coloured spans, the outcome in the title;
2. floor: the barometric estimate (FloorState.level; moving shown as a gap) and, where the
   simulator's truth was recorded, the true floor (RobotTruth.floor_id as its level);
3. door state per elevator as the robot's monitor saw it (DoorState: open / closed / unknown),
   with the simulator's door opening (ElevatorTruth) drawn over it;
4. robot speed: odometry (and the truth's, where recorded);
5. nearest person: from the robot's pose to the nearest tracked person (PeopleTracks) and to the
   nearest true person on its floor (PeopleTruth);
6. CPU by service (Health.cpu_fraction, share of one core).

``collect`` reads a log into a ``Timeline`` (plain lists, no plotting); ``draw`` makes the figure.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from shared import keys
from shared.codec import DecodeError, decode
from shared.foxglove.timebase import ClockMap
from shared.mcaplog import read_log
from shared.msgs import (
    Clock,
    DoorState,
    ElevatorTruth,
    FloorState,
    Health,
    Odometry,
    PeopleTracks,
    PeopleTruth,
    PoseEstimate,
    RobotTruth,
    TaskStatus,
)

PANELS = (
    "mission phase",
    "floor",
    "doors",
    "robot speed [m/s]",
    "nearest person [m]",
    "CPU by service [cores]",
)
DOOR_CODE = {"closed": 0.0, "unknown": 0.5, "open": 1.0}
_TYPES = (
    Clock,
    TaskStatus,
    FloorState,
    RobotTruth,
    DoorState,
    ElevatorTruth,
    Odometry,
    PoseEstimate,
    PeopleTracks,
    PeopleTruth,
    Health,
)
Series = tuple[list[float], list[float]]


def _series() -> Series:
    return ([], [])


@dataclass
class Timeline:
    """What the panels show; times [s] since the first record."""

    phases: list[tuple[float, str]] = field(default_factory=list)  # phase changes
    outcome: str = ""
    goal_id: str = ""
    floor_est: Series = field(default_factory=_series)  # level, NaN while moving / unknown
    floor_truth: Series = field(default_factory=_series)
    doors: dict[str, Series] = field(
        default_factory=lambda: defaultdict(_series)
    )  # elevator -> DOOR_CODE
    door_truth: dict[str, Series] = field(
        default_factory=lambda: defaultdict(_series)
    )  # opening 0..1
    speed: Series = field(default_factory=_series)
    speed_truth: Series = field(default_factory=_series)
    nearest_track: Series = field(default_factory=_series)
    nearest_truth: Series = field(default_factory=_series)
    cpu: dict[str, Series] = field(default_factory=lambda: defaultdict(_series))
    end_s: float = 0.0


def _add(s: Series, t: float, v: float) -> None:
    s[0].append(t)
    s[1].append(v)


class _Collector:
    def __init__(self, robot: str) -> None:
        self.robot = robot
        self.tl = Timeline()
        self.levels: dict[str, int] = {}  # floor id -> level, learnt from FloorState
        self.pose: PoseEstimate | None = None
        self.truth: RobotTruth | None = None
        self.cpu: dict[str, dict[str, float]] = defaultdict(dict)  # service -> instance -> cpu

    def level(self, floor_id: str) -> float:
        if floor_id in self.levels:
            return float(self.levels[floor_id])
        try:
            return float(int(floor_id))
        except ValueError:
            return math.nan

    def feed(self, key: str, msg, t: float) -> None:
        tl, robot = self.tl, msg.header.robot or keys.robot_from_key(key)
        if isinstance(msg, Health):
            self.cpu[msg.service][msg.instance] = msg.cpu_fraction
            _add(tl.cpu[msg.service], t, sum(self.cpu[msg.service].values()))
            return
        if isinstance(msg, ElevatorTruth):
            _add(tl.door_truth[msg.elevator_id], t, msg.door_opening)
            return
        if isinstance(msg, PeopleTruth):
            self._nearest_truth(msg, t)
            return
        if robot != self.robot:
            return
        if isinstance(msg, TaskStatus):
            if not tl.phases or tl.phases[-1][1] != msg.phase:
                tl.phases.append((t, msg.phase))
            tl.outcome, tl.goal_id = msg.outcome, msg.goal_id or tl.goal_id
        elif isinstance(msg, FloorState):
            if msg.floor_id and msg.level is not None:
                self.levels[msg.floor_id] = msg.level
            _add(
                tl.floor_est,
                t,
                float(msg.level) if (msg.level is not None and not msg.moving) else math.nan,
            )
        elif isinstance(msg, RobotTruth):
            self.truth = msg
            _add(tl.floor_truth, t, self.level(msg.floor_id) if msg.floor_id else math.nan)
            _add(tl.speed_truth, t, abs(msg.linear_mps))
        elif isinstance(msg, DoorState) and msg.elevator_id:
            _add(tl.doors[msg.elevator_id], t, DOOR_CODE.get(msg.state, 0.5))
        elif isinstance(msg, Odometry):
            _add(tl.speed, t, abs(msg.linear_mps))
        elif isinstance(msg, PoseEstimate):
            self.pose = msg
        elif (
            isinstance(msg, PeopleTracks)
            and self.pose is not None
            and self.pose.floor_id == msg.floor_id
        ):
            p = self.pose.pose
            d = min((math.hypot(tr.x - p.x, tr.y - p.y) for tr in msg.tracks), default=math.nan)
            _add(tl.nearest_track, t, d)

    def _nearest_truth(self, msg: PeopleTruth, t: float) -> None:
        r = self.truth
        if r is None or not r.floor_id:
            return
        d = min(
            (
                math.hypot(p.x - r.pose.x, p.y - r.pose.y)
                for p in msg.people
                if p.floor_id == r.floor_id
            ),
            default=math.nan,
        )
        _add(self.tl.nearest_truth, t, d)


def collect(paths, robot: str = "r1") -> Timeline:
    """Read the log(s) into a Timeline for ``robot``."""
    wanted = {t.__struct_config__.tag: t for t in _TYPES}
    clock, col = ClockMap(), _Collector(robot)
    t0 = None
    held = []  # records before the first Clock message, mapped once it comes
    for m in read_log(paths):
        typ = wanted.get(m.tag)
        if typ is None:
            continue
        try:
            msg = decode(m.data, typ, m.key)
        except DecodeError:
            continue
        if isinstance(msg, Clock):
            clock.on_clock(m.log_time_ns, msg.header.stamp_ns, msg.real_time_factor)
        if not clock.seen and len(held) < 50_000:
            held.append((m, msg))
            continue
        for hm, hmsg in [*held, (m, msg)]:
            t_ns = clock.map(hm.log_time_ns)
            t0 = t_ns if t0 is None else t0
            col.feed(hm.key, hmsg, (t_ns - t0) / 1e9)
            col.tl.end_s = max(col.tl.end_s, (t_ns - t0) / 1e9)
        held.clear()
    for hm, hmsg in held:  # a log without any clock
        t0 = hm.log_time_ns if t0 is None else t0
        col.feed(hm.key, hmsg, (hm.log_time_ns - t0) / 1e9)
        col.tl.end_s = max(col.tl.end_s, (hm.log_time_ns - t0) / 1e9)
    return col.tl


def draw(tl: Timeline, out: str | Path, title: str = "") -> list[str]:
    """Write the figure; returns the panels' titles, top to bottom."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        len(PANELS),
        1,
        figsize=(13, 15),
        sharex=True,
        gridspec_kw={"height_ratios": [0.7, 1, 1, 1, 1, 1.2]},
    )
    _phases(axes[0], tl)
    _floor(axes[1], tl)
    _doors(axes[2], tl)
    _lines(axes[3], [(tl.speed, "odometry", "tab:blue"), (tl.speed_truth, "truth", "tab:gray")])
    _lines(
        axes[4],
        [
            (tl.nearest_track, "tracked person", "tab:red"),
            (tl.nearest_truth, "true person", "tab:gray"),
        ],
    )
    for svc, s in sorted(tl.cpu.items()):
        axes[5].plot(s[0], s[1], label=svc, lw=1.2)
    for ax, name in zip(axes, PANELS, strict=True):
        ax.set_title(name, loc="left", fontsize=10)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=8, ncol=4)
    axes[-1].set_xlabel("time since the log's start [s] (deployment clock)")
    axes[-1].set_xlim(0, max(tl.end_s, 1.0))
    mission = f"mission {tl.goal_id}: {tl.outcome}" if tl.goal_id else "no mission in this log"
    fig.suptitle(f"{title}  {mission}".strip(), fontsize=13)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return [ax.get_title(loc="left") for ax in axes]


_PHASE_COLOURS = {
    "idle": "#dddddd",
    "go_to_elevator": "#8ecae6",
    "wait_car": "#ffb703",
    "enter": "#fb8500",
    "ride": "#d62828",
    "exit": "#e76f51",
    "go_to_destination": "#219ebc",
    "done": "#90be6d",
}


def _phases(ax, tl: Timeline) -> None:
    spans = list(zip(tl.phases, [*tl.phases[1:], (tl.end_s, "")], strict=False))
    seen = set()
    for (t, phase), (t_next, _) in spans:
        colour = _PHASE_COLOURS.get(phase, "#bbbbbb")
        ax.axvspan(t, t_next, color=colour, label=None if phase in seen else phase)
        seen.add(phase)
        if t_next - t > 0.04 * max(tl.end_s, 1.0):
            ax.text((t + t_next) / 2, 0.5, phase, ha="center", va="center", fontsize=8)
    ax.set_yticks([])


def _floor(ax, tl: Timeline) -> None:
    ax.step(*tl.floor_est, where="post", label="barometric estimate", color="tab:green", lw=2)
    if tl.floor_truth[0]:
        ax.step(*tl.floor_truth, where="post", label="truth", color="black", lw=1, ls="--")
    ax.yaxis.get_major_locator().set_params(integer=True)
    ax.set_ylabel("level")


def _doors(ax, tl: Timeline) -> None:
    """One row per elevator: the monitor's state as a step line, the true opening as a thin line."""
    for i, eid in enumerate(sorted(set(tl.doors) | set(tl.door_truth))):
        ts, vs = tl.doors.get(eid, ([], []))
        ax.step(ts, [i + 0.8 * v for v in vs], where="post", lw=2, label=f"{eid}: monitor")
        tt, tv = tl.door_truth.get(eid, ([], []))
        if tt:
            ax.plot(
                tt,
                [i + 0.8 * v for v in tv],
                lw=0.8,
                color="black",
                alpha=0.6,
                label="truth opening" if i == 0 else None,
            )
    n = max(1, len(set(tl.doors) | set(tl.door_truth)))
    ax.set_yticks(
        [i + f for i in range(n) for f in (0.0, 0.4, 0.8)],
        ["closed", "unknown", "open"] * n,
        fontsize=7,
    )


def _lines(ax, series) -> None:
    for s, label, colour in series:
        if s[0]:
            ax.plot(s[0], s[1], label=label, color=colour, lw=1.2)
