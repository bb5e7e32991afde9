"""``liftnav view``: a live Foxglove WebSocket server over a running deployment (see
shared/foxglove/live.py)."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from shared.net import DEFAULT_ENDPOINT

DEFAULT_PORT = 8765


def register(cli) -> None:
    p = cli.command("view", _view)
    p.add_argument(
        "--endpoint", default=DEFAULT_ENDPOINT, help=f"zenoh router (default {DEFAULT_ENDPOINT})"
    )
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default 127.0.0.1: this machine only)",
    )
    p.add_argument(
        "--port",
        type=int,
        default=DEFAULT_PORT,
        help=f"WebSocket port (default {DEFAULT_PORT}; 0 picks a free one)",
    )
    p.add_argument(
        "--building", help="building.yaml: every floor's map and the elevator cars and doors"
    )
    p.add_argument(
        "--auth",
        metavar="FILE",
        help="credentials of a secured deployment (its run folder's security/viewer.json)",
    )
    p.add_argument(
        "--no-goals",
        action="store_true",
        help="do not accept goals from Foxglove (no client publish)",
    )
    p.add_argument(
        "--seconds",
        type=float,
        default=0.0,
        help="stop after this long (default: run until Ctrl-C)",
    )


def _view(args: argparse.Namespace) -> int:
    from shared.building import BuildingError, load_building
    from shared.bus import BusError, ZenohBus
    from shared.cli import CliError
    from shared.foxglove.live import LiveView

    if not 0 <= args.port <= 65535:
        raise CliError(f"--port {args.port}: need 0..65535")
    building = None
    if args.building:
        try:
            building = load_building(args.building)
        except (BuildingError, OSError) as exc:
            raise CliError(f"building file {args.building}: {str(exc).splitlines()[0]}") from None
    try:
        bus = ZenohBus.connect(args.endpoint, wait_s=10.0, name="view", auth_file=args.auth)
    except BusError as exc:
        raise CliError(str(exc)) from None
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        try:
            view = LiveView(
                bus,
                building=building,
                host=args.host,
                port=args.port,
                send_goal=None if args.no_goals else _goal_sender(bus),
            )
        except RuntimeError as exc:  # foxglove-sdk: the port is taken, the host cannot be bound
            raise CliError(f"cannot serve on {args.host}:{args.port}: {exc}") from None
        with view:
            print(
                f"liftnav view: ws://{args.host}:{view.port} "
                "(Foxglove: Open connection -> Foxglove WebSocket); "
                "layout: deploy/foxglove/liftnav.json",
                file=sys.stderr,
                flush=True,
            )
            try:
                stop.wait(args.seconds if args.seconds > 0 else None)
            except KeyboardInterrupt:
                pass
            s = view.stats
            print(
                f"liftnav view: {s.received} samples, {s.dropped} dropped, "
                f"{s.undecodable} undecodable, {len(s.goals)} goals",
                file=sys.stderr,
            )
    finally:
        bus.close()
    return 0


def _goal_sender(bus):
    """Send a goal as `liftnav mission` does (task/goal query, the planner's reply)."""
    import uuid

    from services.task_planner.mission import MissionError, send_goal

    def send(robot: str, floor: str, location: str, pose) -> tuple[bool, str]:
        try:
            reply = send_goal(
                bus, robot, floor, location, pose, f"view-{uuid.uuid4().hex[:8]}", timeout_s=5.0
            )
        except MissionError as exc:
            return False, str(exc)
        return reply.accepted, reply.reason

    return send
