"""map_mux serving a fleet: the switch latency with ``--robots`` (default 50) simulated robots on
``--floors`` (default 20) floors of 1400 x 1800 cells, over real processes (a router and
``python -m services.map_mux``). Each fake robot is its own zenoh session publishing FloorState
at 10 Hz, as its elevator monitor would; robots picked at random change to a random other floor,
one at a time, then every robot at once (the burst). A switch is timed from the FloorState to
the robot holding its new floor's map, decoded. Target: switch_p99_ms <= 50.
"""

from __future__ import annotations

import sys
from pathlib import Path

from services.map_mux.bench.switch import run_switch_bench

REPO = Path(__file__).resolve().parents[3]


def add_arguments(p) -> None:
    p.add_argument("--robots", type=int, default=50)
    p.add_argument("--floors", type=int, default=20)
    p.add_argument("--switches", type=int, default=300, help="switches timed one at a time")
    p.add_argument(
        "--building",
        default=str(REPO / "data" / "gdc" / "building.yaml"),
        help="the floors' source",
    )
    p.add_argument("--seed", type=int, default=0)


def run(args) -> dict:
    out = run_switch_bench(
        Path(args.building),
        args.robots,
        args.floors,
        args.switches,
        seed=args.seed,
        progress=lambda m: print(f"[bench map_fleet] {m}", file=sys.stderr, flush=True),
    )
    out["targets"] = {"switch_p99_ms<=50": out["switch_p99_ms"] <= 50}
    return out
