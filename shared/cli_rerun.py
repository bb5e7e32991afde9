"""``liftnav log rerun SERVICE LOG...``: run one service again over what it heard in a log and
say where its outputs part from the recorded ones (``shared.rerun``, ``shared.rerun_drive``,
``shared.rerun_compare``, ``shared.rerun_plot``)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def register(cli) -> None:
    p = cli.group_command("log", "rerun", _rerun)
    p.add_argument(
        "service", help="elevator_monitor, map_mux, nav, people_tracker, recorder or task_planner"
    )
    p.add_argument("log", nargs="+", help="MCAP file(s) or folder(s) of rotated files")
    p.add_argument("--robot", default="r1", help="the robot whose service to rerun (default r1)")
    p.add_argument(
        "--building", help="building.yaml (default: the one in the run's supervisord.conf)"
    )
    p.add_argument(
        "--config", help="params YAML (default: the run's, else deploy/params/SERVICE.yaml)"
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a config field of the service, as its own --set (repeatable)",
    )
    p.add_argument(
        "--step",
        action="store_true",
        help="deterministic: the service in this process, one input at a time, as fast as it goes",
    )
    p.add_argument(
        "--diff",
        action="store_true",
        help="per output key where rerun and recording first part (time, field, both values) "
        "and a PNG timeline of both; exit status 1 when they part",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--until-s", type=float, help="rerun only the first this many seconds of the log"
    )
    p.add_argument(
        "--out",
        help="folder for the rerun's outputs (rerun.mcap), timeline.png, report.json "
        "and the service's log (default runs/rerun/SERVICE)",
    )
    p.add_argument(
        "--ignore",
        action="append",
        default=[],
        metavar="FIELD",
        help="leave a field out of the comparison (dotted, e.g. covariance, pose.yaw; repeatable)",
    )
    p.add_argument(
        "--tol",
        action="append",
        default=[],
        metavar="FIELD=ABS",
        help="absolute tolerance of a numeric field (e.g. pose=0.05; repeatable); clock readings "
        "agree within a quarter second unless given (elapsed_s=0.25, expires_ns=250000000)",
    )
    p.add_argument(
        "--abs-tol", type=float, default=1e-9, help="absolute tolerance of every other number"
    )
    p.add_argument("--rel-tol", type=float, default=1e-9, help="relative tolerance of every number")
    p.add_argument(
        "--window-s",
        type=float,
        help="pairing window of outputs stamped by the clock (default: half their recorded period)",
    )


def _tolerance(args: argparse.Namespace):
    from shared.cli import CliError
    from shared.rerun_compare import CLOCK_FIELDS, Tolerance

    per: dict[str, float] = dict(CLOCK_FIELDS)
    for item in args.tol:
        name, eq, value = item.partition("=")
        try:
            per[name.strip()] = float(value)
        except ValueError:
            raise CliError(f"--tol {item!r}: write FIELD=ABS, e.g. --tol pose=0.05") from None
        if not eq or not name.strip():
            raise CliError(f"--tol {item!r}: write FIELD=ABS, e.g. --tol pose=0.05")
    return Tolerance(args.abs_tol, args.rel_tol, per, tuple(args.ignore))


def run_rerun(args: argparse.Namespace, say=lambda msg: None) -> dict:
    """The rerun and its comparison as one report (JSON-friendly)."""
    from shared.rerun import LogFeed, check_flags, make_plan, read_recording, recording_into
    from shared.rerun_compare import compare
    from shared.rerun_drive import run_process, run_step

    tol = _tolerance(args)
    plan = make_plan(args.service, args.log, args.robot, args.building, args.config, args.set)
    out_dir = Path(args.out or f"runs/rerun/{args.service}")
    out_dir.mkdir(parents=True, exist_ok=True)
    plan = recording_into(plan, out_dir / "recordings")
    for name, argv in ((plan.service, plan.argv), *plan.providers):
        check_flags(name, argv)
    feed = LogFeed(plan, args.log, args.until_s)
    say(
        f"rerun {plan.service} ({'step' if args.step else 'recorded timing'}): "
        f"python -m services.{plan.service} {' '.join(plan.argv)}"
    )

    def progress(done_ns: int, n: int) -> None:
        say(f"  {done_ns / 1e9:7.1f} s of log, {n} inputs")

    outputs = (
        run_step(plan, feed, out_dir, progress)
        if args.step
        else run_process(plan, feed, out_dir, progress)
    )
    if plan.records:  # what it wrote, less its own Health (the original's is among its inputs)
        outputs.samples = read_recording(out_dir / "recordings", [plan.health_key])
        feed.recorded.pop(plan.health_key, None)
    else:
        outputs.write_mcap(out_dir / "rerun.mcap")
    after_end = _drop_after(outputs.samples, feed.end_ns)
    window = int(args.window_s * 1e9) if args.window_s else None
    cmp = compare(
        dict(feed.recorded), dict(outputs.samples), tol, t0_ns=feed.log_start_ns, window_ns=window
    )
    report = _report(args, plan, feed, outputs, cmp, after_end, out_dir)
    if args.diff:
        from shared.rerun_plot import draw_timeline

        sets = f" with {' '.join(args.set)}" if args.set else ""
        png = draw_timeline(
            dict(feed.recorded),
            dict(outputs.samples),
            cmp,
            feed.log_start_ns,
            out_dir / "timeline.png",
            f"{plan.service} rerun ({outputs.mode}){sets} vs recorded: {_pct(cmp['agreement'])}",
        )
        report["timeline_png"] = str(png)
    (out_dir / "report.json").write_text(json.dumps(report, indent=2))
    return report


def _report(
    args: argparse.Namespace, plan, feed, outputs, cmp: dict, after_end: int, out_dir: Path
) -> dict:
    """What the rerun ran on and what it made, against the recording (``liftnav log rerun``)."""
    report = {
        "service": plan.service,
        "robot": plan.robot,
        "mode": outputs.mode,
        "log": [str(p) for p in args.log],
        "command": ["python", "-m", f"services.{plan.service}", *plan.argv],
        "command_from": plan.command_from,
        "inputs": feed.inputs,
        "inputs_by_key": feed.heard(),
        "input_keys": list(plan.inputs),
        "output_keys": list(plan.outputs),
        "queries_from_log": list(plan.queries),
        "providers": [name for name, _ in plan.providers],
        "commands_sent": [req for req, _ in plan.commands],
        "replies_from_log": list(plan.replies),
        "unanswered_commands": len(feed.unanswered),
        "service_start_s": round((feed.start_ns - feed.log_start_ns) / 1e9, 3),
        "service_end_s": round((feed.end_ns - feed.log_start_ns) / 1e9, 3) if feed.end_ns else None,
        "inputs_before_start": feed.skipped_before_start,
        "outputs_after_end": after_end,
        "wall_s": round(outputs.wall_s, 2),
        "replay_late_ms_max": round(outputs.late_s_max * 1e3, 1),
        "tick_errors": outputs.tick_errors,
        "callback_errors": outputs.callback_errors,
        "agreement": cmp["agreement"],
        "recorded": cmp["recorded"],
        "reproduced": cmp["reproduced"],
        "first_difference": cmp["first_difference"],
        "keys": {
            k: {f: v for f, v in e.items() if f != "differing_samples"}
            for k, e in cmp["keys"].items()
        },
        "rerun_log": str(out_dir / ("recordings" if plan.records else "rerun.mcap")),
    }
    report["service_log"] = outputs.service_log
    return report


def _drop_after(samples: dict, end_ns: int | None) -> int:
    """Leave out rerun outputs from after the recorded service stopped (the log goes on while a
    deployment shuts down; nothing recorded can match them); how many."""
    if end_ns is None:
        return 0
    n = 0
    for key, seq in samples.items():
        kept = [s for s in seq if s.t_ns <= end_ns]
        n += len(seq) - len(kept)
        samples[key] = kept
    return n


def _pct(x: float | None) -> str:
    return "no recorded outputs" if x is None else f"{100 * x:.2f} % reproduced"


def format_report(r: dict, diff: bool) -> str:
    lines = [
        f"{r['service']} rerun ({r['mode']}) over {r['inputs']} inputs in {r['wall_s']:.1f} s: "
        f"{r['reproduced']}/{r['recorded']} recorded outputs reproduced ({_pct(r['agreement'])})"
    ]
    for key, e in r["keys"].items():
        lines.append(
            f"  {key}: recorded {e['recorded']}, rerun {e['rerun']}, {_pct(e['agreement'])} "
            f"(paired by {e['pairing']}, {e['missing']} missing, {e['extra']} extra)"
        )
        fd = e["first_difference"]
        if diff and fd is not None:
            lines.append(
                f"    first difference at {fd['t_s']:.3f} s (stamp {fd['stamp_ns']}): "
                f"{fd['field']}: recorded {json.dumps(fd['recorded'])[:120]}, "
                f"rerun {json.dumps(fd['rerun'])[:120]}"
            )
            parted = ", ".join(f"{n} {100 * a:.1f} %" for n, a in e["field_agreement"].items())
            if parted:
                lines.append(f"    fields that part (share agreeing): {parted}")
    if r.get("timeline_png"):
        lines.append(f"timeline: {r['timeline_png']}")
    lines.append(f"rerun outputs: {r['rerun_log']}")
    return "\n".join(lines)


def _rerun(args: argparse.Namespace) -> int:
    from shared.cli import CliError
    from shared.mcaplog import LogError
    from shared.rerun import RerunError

    def say(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    try:
        report = run_rerun(args, say)
    except (RerunError, LogError) as exc:
        raise CliError(str(exc)) from None
    print(json.dumps(report) if args.json else format_report(report, args.diff))
    return 1 if args.diff and report["agreement"] not in (None, 1.0) else 0
