"""``liftnav bench cli``: how long liftnav commands take to start.

Each command is run ``--repeats`` times as a fresh process (``python -m shared.cli ...``);
reported per command: the median wall time [s] of the whole run, and the median cumulative
import time [s] of its slowest top-level imports from ``python -X importtime`` (what a lazy
command line is for: a command imports only its own module). A baseline of ``python -c pass``
in the same run says how much of it is the interpreter.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
COMMANDS = {
    "help": ["--help"],
    "status": ["status", "--no-bus"],
    "building_check": ["building", "check", "data/gdc/building.yaml"],
    "bench_help": ["bench", "--help"],
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--repeats", type=int, default=5, help="runs per command (default 5)")


def _wall(argv: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, cwd=REPO, capture_output=True, timeout=120)
    return time.perf_counter() - t0


def _top_imports(argv: list[str], n: int = 3) -> dict[str, float]:
    """The ``n`` slowest top-level imports [s] of one run (``-X importtime`` lines are
    ``import time: self_us | cumulative_us | <indent>module``, nested imports indented more)."""
    r = subprocess.run(
        [sys.executable, "-X", "importtime", *argv[1:]],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    top: dict[str, float] = {}
    for line in r.stderr.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        _self_us, cum_us, name = line.split(":", 1)[1].split("|")
        if len(name) - len(name.lstrip()) == 1:
            top[name.strip()] = int(cum_us) / 1e6
    return dict(sorted(top.items(), key=lambda kv: -kv[1])[:n])


def run(args: argparse.Namespace) -> dict:
    base = [sys.executable, "-m", "shared.cli"]
    out: dict = {"repeats": args.repeats}
    out["python_pass_s"] = round(
        statistics.median(_wall([sys.executable, "-c", "pass"]) for _ in range(args.repeats)), 3
    )
    for name, argv in COMMANDS.items():
        print(f"[bench cli] {name}", file=sys.stderr, flush=True)
        walls = [_wall(base + argv) for _ in range(args.repeats)]
        out[f"{name}_wall_s"] = round(statistics.median(walls), 3)
        out[f"{name}_top_imports_s"] = {
            k: round(v, 3) for k, v in _top_imports(base + argv).items()
        }
    return out
