"""hw_bridge commands: ``liftnav building generate``, ``liftnav sim snapshot`` and
``liftnav sim unplug`` / ``plug`` (pull an emulated device of a running simulated robot)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def register(cli) -> None:
    p = cli.group_command("building", "generate", _generate)
    p.add_argument(
        "--floors", type=int, default=10, help="number of floors, ids '1'..'N' (default 10)"
    )
    p.add_argument(
        "--out", required=True, help="output directory (building.yaml, maps/, sim_truth.yaml)"
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--name", default="office", help="building id (default office)")
    p.add_argument(
        "--max-yaw-deg",
        type=float,
        default=30.0,
        help="largest random rotation of a floor's map frame (default 30)",
    )
    p = cli.group_command("sim", "snapshot", _snapshot)
    p.add_argument("--building", required=True, help="building.yaml")
    p.add_argument("--floor", required=True, help="floor id to draw")
    p.add_argument("--out", required=True, help="output PNG")
    p.add_argument(
        "--sim",
        default="deploy/sim/default.yaml",
        help="sim file (default deploy/sim/default.yaml)",
    )
    p.add_argument(
        "--seconds", type=float, default=5.0, help="simulated seconds before drawing (default 5)"
    )
    p.add_argument("--seed", type=int, default=None, help="override the sim file's seed")
    for name in ("unplug", "plug"):
        p = cli.group_command("sim", name, _plug)
        p.add_argument("--device", required=True, choices=("lidar", "camera", "barometer", "base"))
        p.add_argument("--robot", default="r1")
        p.add_argument("--endpoint", default="tcp/127.0.0.1:7447", help="the deployment's router")
        if name == "unplug":
            p.add_argument(
                "--for-s",
                type=float,
                default=0.0,
                help="plug it back after this long (default: leave it out)",
            )


def _plug(args: argparse.Namespace) -> int:
    from shared import keys
    from shared.bus import BusError, ZenohBus
    from shared.cli import CliError
    from shared.msgs import DevicePlug

    unplug = args.sim_command == "unplug"
    try:
        bus = ZenohBus.connect(args.endpoint, wait_s=10, name="sim-plug")
    except BusError as exc:
        raise CliError(str(exc)) from None
    try:
        bus.publish(
            keys.sim_device_plug(args.robot), DevicePlug(device=args.device, plugged=not unplug)
        )
        print(f"{args.device} of {args.robot} {'unplugged' if unplug else 'plugged in'}")
        if unplug and args.for_s > 0:
            time.sleep(args.for_s)
            bus.publish(
                keys.sim_device_plug(args.robot), DevicePlug(device=args.device, plugged=True)
            )
            print(f"{args.device} of {args.robot} plugged in after {args.for_s:.1f} s")
        time.sleep(0.2)  # let the last sample leave
    finally:
        bus.close()
    return 0


def _generate(args: argparse.Namespace) -> int:
    from services.hw_bridge.generator import generate_building
    from shared.building_check import check_building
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
    print(
        f"wrote {path} ({args.floors} floors, truth in {Path(args.out) / 'sim_truth.yaml'}) "
        f"in {time.monotonic() - t0:.1f} s"
    )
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
        raise CliError(
            f"--out {out}: {getattr(exc, 'strerror', None) or exc} (fix: a writable .png path)"
        ) from None
    print(f"wrote {out} ({im.width}x{im.height})")
    return 0
