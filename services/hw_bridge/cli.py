"""hw_bridge commands: ``liftnav building generate`` and ``liftnav sim snapshot``."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def register(cli) -> None:
    p = cli.group_command("building", "generate", "write a synthetic office building (maps, elevators, locations) and its sim truth",
                          _generate, "building files: check, generate")
    p.add_argument("--floors", type=int, default=10, help="number of floors, ids '1'..'N' (default 10)")
    p.add_argument("--out", required=True, help="output directory (building.yaml, maps/, sim_truth.yaml)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--name", default="office", help="building id (default office)")
    p.add_argument("--max-yaw-deg", type=float, default=30.0, help="largest random rotation of a floor's map frame (default 30)")
    p = cli.group_command("sim", "snapshot", "run the simulator a few seconds and draw one floor top-down as a PNG", _snapshot,
                          "simulator tools: snapshot")
    p.add_argument("--building", required=True, help="building.yaml")
    p.add_argument("--floor", required=True, help="floor id to draw")
    p.add_argument("--out", required=True, help="output PNG")
    p.add_argument("--sim", default="deploy/sim/default.yaml", help="sim file (default deploy/sim/default.yaml)")
    p.add_argument("--seconds", type=float, default=5.0, help="simulated seconds before drawing (default 5)")
    p.add_argument("--seed", type=int, default=None, help="override the sim file's seed")


def _generate(args: argparse.Namespace) -> int:
    from services.hw_bridge.generator import generate_building
    from shared.building import check_building
    from shared.cli import CliError

    if not 1 <= args.floors <= 99:
        raise CliError(f"--floors must be in 1..99, got {args.floors}")
    if not 0.0 <= args.max_yaw_deg <= 180.0:
        raise CliError(f"--max-yaw-deg must be in [0, 180], got {args.max_yaw_deg}")
    t0 = time.monotonic()
    try:
        path = generate_building(args.out, args.floors, args.seed, args.name, args.max_yaw_deg)
    except OSError as exc:
        raise CliError(f"cannot write {args.out}: {exc.strerror or exc}") from None
    errors = [p for p in check_building(path) if p.severity == "error"]
    for p in errors:
        print(p, file=sys.stderr)
    print(f"wrote {path} ({args.floors} floors, truth in {Path(args.out) / 'sim_truth.yaml'}) in {time.monotonic() - t0:.1f} s")
    return 1 if errors else 0


def _snapshot(args: argparse.Namespace) -> int:
    from services.hw_bridge.snapshot import snapshot
    from shared.building import BuildingError
    from shared.cli import CliError

    if not args.seconds >= 0:
        raise CliError(f"--seconds must be >= 0, got {args.seconds}")
    sim = args.sim if args.sim and Path(args.sim).exists() else None
    if args.sim and sim is None and args.sim != "deploy/sim/default.yaml":
        raise CliError(f"sim file {args.sim} not found")
    out = Path(args.out)
    try:  # the place to write is checked before the (long) rendering
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliError(f"--out {out}: {exc.strerror or exc} (fix: give a writable place)") from None
    try:
        im = snapshot(args.building, str(args.floor), sim, args.seconds, args.seed)
    except BuildingError as exc:
        raise CliError(str(exc).splitlines()[0]) from None
    except KeyError as exc:
        raise CliError(str(exc.args[0])) from None
    except ValueError as exc:
        raise CliError(str(exc).splitlines()[0]) from None
    try:
        im.save(out)
    except (OSError, ValueError) as exc:  # unwritable, or a suffix PIL does not know
        raise CliError(f"--out {out}: {getattr(exc, 'strerror', None) or exc} (fix: a writable .png path)") from None
    print(f"wrote {out} ({im.width}x{im.height})")
    return 0
