"""``liftnav log info|cat|replay|diff|export`` over recorder MCAP files (a file or a folder of
rotated files)."""

from __future__ import annotations

import argparse
import json
import signal
import sys

from shared import keys
from shared.bus import DEFAULT_ENDPOINT, ZenohBus
from shared.mcaplog import LogError, read_log


def register(cli) -> None:
    g = "log"
    p = cli.group_command(g, "info", _info)
    p.add_argument("log", nargs="+", help="MCAP file(s) or folder(s) of rotated files")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _filters(p)
    p = cli.group_command(g, "cat", _cat)
    p.add_argument("log", nargs="+")
    p.add_argument("--limit", type=int, default=0, help="stop after N messages")
    _filters(p)
    _replay_args(cli.group_command(g, "replay", _replay))
    p = cli.group_command(g, "diff", _diff)
    p.add_argument("a")
    p.add_argument("b")
    p.add_argument(
        "--ignore-header",
        action="store_true",
        help="compare messages without their header (stamps)",
    )
    p.add_argument("--json", action="store_true")
    _filters(p)
    p = cli.group_command(g, "plot", _plot)
    p.add_argument("log", nargs="+")
    p.add_argument("--out", required=True, help="the PNG to write, e.g. timeline.png")
    p.add_argument("--robot", default="r1", help="robot id (default r1)")
    _export_args(cli.group_command(g, "export", _export))


def _filters(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--keys",
        nargs="+",
        metavar="EXPR",
        help="only keys matching these key expressions (liftnav/r1/sensor/*)",
    )
    p.add_argument(
        "--exclude",
        nargs="+",
        metavar="EXPR",
        help="leave out keys matching these key expressions",
    )


def _replay_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", nargs="+")
    p.add_argument(
        "--endpoint", default=DEFAULT_ENDPOINT, help=f"router endpoint (default {DEFAULT_ENDPOINT})"
    )
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="time scale (2 = twice as fast; 0 = as fast as possible)",
    )
    p.add_argument(
        "--remap",
        nargs="+",
        default=[],
        metavar="FROM=TO",
        help="key prefix remaps, e.g. liftnav/r1=liftnav/r2",
    )
    p.add_argument(
        "--clock",
        choices=["auto", "on", "off"],
        default="auto",
        help="publish the log's clock on liftnav/sim/clock (auto: unless the log has one)",
    )
    p.add_argument("--clock-hz", type=float, default=50.0, help="rate of the published clock")
    p.add_argument(
        "--realtime",
        action="store_true",
        help="ask for real-time scheduling (SCHED_FIFO, else nice -10) for steadier timing "
        "on a busy machine; needs the privilege",
    )
    p.add_argument(
        "--wait-subscribers-s",
        type=float,
        default=1.0,
        help="pause after connecting so subscribers are matched",
    )
    _filters(p)


def _export_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", nargs="+")
    p.add_argument(
        "--out", required=True, help="output folder (jsonl, csv) or .mcap file (foxglove)"
    )
    p.add_argument(
        "--format",
        choices=["jsonl", "csv", "foxglove"],
        default="jsonl",
        help="foxglove: every key as json plus Foxglove's scan, map, transform, pose, scene, "
        "image and log channels",
    )
    p.add_argument(
        "--building",
        help="building.yaml for the elevator cars and doors "
        "(foxglove; default: the run folder's deployment.yaml)",
    )
    p.add_argument(
        "--no-json",
        action="store_true",
        help="foxglove: only the derived channels, not every key as json",
    )
    p.add_argument(
        "--depth",
        action="store_true",
        help="foxglove: also the camera's depth as /<robot>/camera/depth (foxglove.RawImage)",
    )
    _filters(p)


def _guard(func):
    def run(args: argparse.Namespace) -> int:
        from shared.cli import CliError

        try:
            return func(args)
        except LogError as exc:
            raise CliError(str(exc)) from None
        except BrokenPipeError:  # `liftnav log cat ... | head`
            sys.stderr.close()
            return 0
        except OSError as exc:  # an --out folder that cannot be made or written, a full disk
            where = f"{exc.filename}: " if exc.filename else ""
            raise CliError(
                f"{where}{exc.strerror or exc} (fix: give a writable place with room)"
            ) from None

    return run


@_guard
def _info(args: argparse.Namespace) -> int:
    from shared.logtools import format_summary, summarize

    info = summarize(args.log, args.keys, args.exclude)
    print(json.dumps(info) if args.json else format_summary(info))
    return 0


@_guard
def _cat(args: argparse.Namespace) -> int:
    from shared.logtools import cat_lines
    from shared.mcaplog import LogContents

    contents = LogContents()
    for n, line in enumerate(cat_lines(args.log, args.keys, args.exclude, contents), 1):
        sys.stdout.write(json.dumps(line) + "\n")
        if args.limit and n >= args.limit:
            break
    if contents.corrupt:
        print(
            f"liftnav log cat: {contents.unreadable} message(s) could not be read: "
            f"{'; '.join(contents.corrupt[:3])}",
            file=sys.stderr,
        )
    return 0


@_guard
def _diff(args: argparse.Namespace) -> int:
    from shared.logtools import diff_logs

    d = diff_logs(args.a, args.b, args.keys, args.exclude, args.ignore_header)
    if args.json:
        print(json.dumps(d))
    else:
        for e in d["keys"]:
            mark = "same" if e["first_diff"] is None else f"differs at #{e['first_diff']['index']}"
            print(f"{e['key']}: {e['count_a']} vs {e['count_b']}: {mark}")
            if e["first_diff"] is not None:
                for side in ("a", "b"):
                    if side in e["first_diff"]:
                        print(f"  {side}: {json.dumps(e['first_diff'][side])[:400]}")
        print("logs are the same" if d["same"] else "logs differ")
    return 0 if d["same"] else 1


@_guard
def _export(args: argparse.Namespace) -> int:
    if args.format == "foxglove":
        return _export_foxglove(args)
    from shared.logtools import export

    counts = export(args.log, args.out, args.format, args.keys, args.exclude)
    for k, n in sorted(counts.items()):
        print(f"{k}: {n}")
    print(f"{sum(counts.values())} messages in {len(counts)} files under {args.out}")
    return 0


@_guard
def _plot(args: argparse.Namespace) -> int:
    from shared.cli import CliError
    from shared.logplot import collect, draw

    if not str(args.out).lower().endswith(".png"):
        raise CliError(f"--out {args.out}: name the .png file to write, e.g. --out timeline.png")
    tl = collect(args.log, args.robot)
    if not (tl.phases or tl.speed[0] or tl.floor_est[0]):
        raise CliError(
            f"no data of robot {args.robot} in {' '.join(args.log)} "
            "(task status, odometry, floor); try --robot"
        )
    draw(tl, args.out, title=" ".join(args.log)[-80:])
    print(f"wrote {args.out}: {len(tl.phases)} phase changes, {tl.end_s:.0f} s")
    return 0


def _export_foxglove(args: argparse.Namespace) -> int:
    from shared.cli import CliError
    from shared.foxglove.export import ExportError, export_foxglove

    if not str(args.out).endswith(".mcap"):
        raise CliError(
            f"--out {args.out}: name the .mcap file to write, e.g. --out runs/demo/foxglove.mcap"
        )
    try:
        res = export_foxglove(
            args.log,
            args.out,
            building=args.building,
            keys_=args.keys,
            exclude=args.exclude,
            mirror=not args.no_json,
            depth=args.depth,
            progress=lambda n: print(f"exported {n} messages", file=sys.stderr, flush=True),
        )
    except ExportError as exc:
        raise CliError(str(exc)) from None
    for topic, n in res["topics"].items():
        print(f"{topic}: {n}")
    print(
        f"{res['messages']} messages in, {sum(res['topics'].values())} out "
        f"on {len(res['topics'])} channels, "
        f"{res['bytes'] / 1e6:.1f} MB in {res['seconds']:.1f} s -> {res['out']}"
        + ("" if res["building"] else " (no building file: no elevator scene; pass --building)")
    )
    return 0


@_guard
def _replay(args: argparse.Namespace) -> int:
    from shared.cli import CliError
    from shared.logtools import replay

    remaps = []
    for r in args.remap:
        src, sep, dst = r.partition("=")
        if not sep or not src or not dst:
            raise CliError(f"--remap {r!r}: write FROM=TO, e.g. liftnav/r1=liftnav/r2")
        remaps.append((src, dst))
    has_clock = False
    if args.clock == "auto":
        has_clock = (
            next(iter(read_log(args.log, keys=[keys.sim_clock()], exclude=args.exclude)), None)
            is not None
        )
    if args.realtime:
        _realtime()
    bus = ZenohBus.connect(args.endpoint, wait_s=10)
    stopping = {"now": False}

    def on_signal(*_):
        stopping["now"] = True

    signal.signal(signal.SIGTERM, on_signal)
    try:
        import time

        time.sleep(max(args.wait_subscribers_s, 0.0))

        def messages():
            for m in read_log(args.log, keys=args.keys, exclude=args.exclude):
                if stopping["now"]:
                    return
                yield m

        stats = replay(
            messages(),
            lambda k, d: bus.publish(k, d),
            speed=args.speed,
            remaps=remaps,
            clock=args.clock,
            clock_hz=args.clock_hz,
            has_own_clock=has_clock,
            progress=lambda n: print(f"replayed {n} messages", file=sys.stderr) if n else None,
        )
    finally:
        bus.close()
    total = sum(stats.published.values())
    print(
        f"replayed {total} messages on {len(stats.published)} keys in {stats.duration_s:.2f} s "
        f"({stats.clock_msgs} clock messages, worst lateness {stats.late_s_max * 1e3:.1f} ms)"
    )
    return 0


def _realtime() -> None:
    """SCHED_FIFO priority 10 for this process, else nice -10; say so when neither is allowed."""
    import os

    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        return
    except (AttributeError, PermissionError, OSError):
        pass
    try:
        os.nice(-10)
    except (PermissionError, OSError):
        print(
            "liftnav log replay: no privilege for real-time scheduling; "
            "timing may jitter on a busy machine",
            file=sys.stderr,
        )
