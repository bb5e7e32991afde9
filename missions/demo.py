"""``liftnav demo``: the whole system on a simulated building, one mission, one report.

Generates the default 10-floor office building (or takes ``--building``), writes a sim file
and a deployment, starts router, recorder, hw_bridge sim, map_mux, elevator_monitor,
people_tracker, nav and task_planner under supervisord, waits until every service is live
and the robot is localised, sends the mission (default 3:office_301 -> 9:office_905, as the
paper's experiment from floor 3 to 9), follows it, writes the MCAP log and one PNG per visited
floor, prints the report and shuts everything down.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path

import yaml

from shared import keys
from shared.building import BuildingError, load_building
from shared.bus import BusError, ZenohBus
from shared.cli import CliError
from shared.codec import DecodeError, decode
from shared.deploy import DeployError, Deployment, load_deployment
from shared.msgs import PoseEstimate
from shared.net import free_port
from shared.security import operator_auth

REPO = Path(__file__).resolve().parents[1]
DEPLOYMENT = REPO / "deploy" / "sim.yaml"
DEPLOYMENTS = {"sim": DEPLOYMENT, "emulated": REPO / "deploy" / "emulated.yaml"}  # --devices
DEFAULT_START, DEFAULT_TO = "3:office_301", "9:office_905"


def register(cli) -> None:
    p = cli.command("demo", _demo)
    p.add_argument(
        "--building", help="building.yaml (default: generate the 10-floor office building)"
    )
    p.add_argument(
        "--start",
        help=f"robot start FLOOR:LOCATION (default {DEFAULT_START} on the generated building)",
    )
    p.add_argument(
        "--to",
        help=f"mission target FLOOR:LOCATION (default {DEFAULT_TO} on the generated building)",
    )
    p.add_argument(
        "--floors", type=int, default=10, help="floors of the generated building (default 10)"
    )
    p.add_argument(
        "--seed",
        type=int,
        default=1,
        help="seed of the building generator and the simulator (default 1)",
    )
    p.add_argument("--people", type=int, default=4, help="people per floor (default 4)")
    p.add_argument(
        "--out",
        default="runs/demo",
        help="output folder: log, PNGs, report.json (default runs/demo)",
    )
    p.add_argument(
        "--timeout-s",
        type=float,
        default=420.0,
        help="cancel the mission after this much mission (sim) time (default 420)",
    )
    p.add_argument(
        "--no-camera", action="store_true", help="people tracking from the lidar only (saves CPU)"
    )
    p.add_argument(
        "--track-ids",
        action="store_true",
        help="label the people tracks with their ids in the floor pictures",
    )
    p.add_argument("--json", action="store_true", help="print the report as one JSON line")
    p.add_argument(
        "--devices",
        choices=tuple(DEPLOYMENTS),
        default="sim",
        help="sim: the simulator's devices; emulated: the real drivers talking to emulators "
        "of each device (default sim)",
    )
    p.add_argument(
        "--unplug",
        action="append",
        default=[],
        metavar="DEVICE@AT_S+FOR_S",
        help="with --devices emulated: unplug a device AT_S s into the mission for FOR_S s "
        "(e.g. lidar@60+5; repeatable)",
    )
    p.add_argument(
        "--fuzz",
        type=int,
        default=0,
        metavar="N",
        help="send N bad payloads to every key the services read while the mission runs, and "
        "count the services that exit (missions.fuzz_live)",
    )
    p.add_argument(
        "--fuzz-rate", type=float, default=100.0, help="bad payloads per second (default 100)"
    )
    _fleet_args(p)


def _fleet_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--robots",
        type=int,
        default=1,
        help="a fleet of N robots, each its own host (deploy/fleet.yaml; missions.fleet)",
    )
    p.add_argument(
        "--missions",
        type=int,
        default=1,
        help="missions per robot, between random floors (fleet runs)",
    )
    p.add_argument(
        "--rtf",
        default="auto",
        help="fleet runs: the simulator's real-time factor or auto (default)",
    )
    p.add_argument(
        "--camera",
        action="store_true",
        help="fleet runs: YOLO on every robot's camera (off by default)",
    )
    p.add_argument(
        "--secure",
        action="store_true",
        help="credentials per service and access rules on the bus (shared.security)",
    )
    p.add_argument(
        "--kill-in-car",
        default="",
        metavar="ROBOT",
        help="fleet runs: SIGKILL this robot's host in its first ride; the others carry on",
    )


def _say(msg: str) -> None:
    print(f"[demo] {msg}", file=sys.stderr, flush=True)


def prepare(args: argparse.Namespace, out: Path) -> tuple[Path, str, str]:
    """Building file, start and target of the run (generating the building if none is given)."""
    if args.building:
        if not (args.start and args.to):
            raise CliError("with --building, give --start FLOOR:LOCATION and --to FLOOR:LOCATION")
        path = Path(args.building).resolve()
    else:
        from services.hw_bridge.generator import generate_building

        _say(
            f"generating the {args.floors}-floor office building (seed {args.seed}) "
            f"in {out / 'building'}"
        )
        path = generate_building(out / "building", floors=args.floors, seed=args.seed)
    try:
        b = load_building(path)
    except BuildingError as exc:
        raise CliError(f"bad building file {path}: {str(exc).splitlines()[0]}") from None
    start, to = args.start or DEFAULT_START, args.to or DEFAULT_TO
    for what, spec in (("--start", start), ("--to", to)):
        floor, _, loc = spec.partition(":")
        if floor not in b.floors:
            raise CliError(
                f"{what} {spec}: unknown floor {floor!r}; "
                f"floors: {', '.join(b.floor_ids_by_level())}"
            )
        if loc not in b.floors[floor].locations:
            raise CliError(f"{what} {spec}: unknown location {loc!r} on floor {floor}")
    return path, start, to


def write_sim_file(out: Path, start: str, seed: int, people: int, camera: bool) -> Path:
    """The demo's sim file: the default one with this run's seed, start, crowd and camera."""
    sim = yaml.safe_load((REPO / "deploy" / "sim" / "default.yaml").read_text())
    sim["seed"] = seed
    sim["robot"]["start"] = start
    sim["people"]["per_floor"] = people
    sim["camera"]["enabled"] = camera
    path = out / "sim.yaml"
    path.write_text(yaml.safe_dump(sim, sort_keys=False))
    return path


def deployment(
    out: Path,
    building: Path,
    start: str,
    sim: Path,
    camera: bool,
    file: Path = DEPLOYMENT,
    secure: bool = False,
) -> Deployment:
    """``deploy/sim.yaml`` (the process graph of every simulated run) for this run: its own
    router port, run folder, building, sim file, start and camera; ``secure``: credentials and
    access rules on the bus (``shared.security``)."""
    variables = {
        "sim": str(sim),
        "start": start,
        "start_floor": start.split(":")[0],
        "camera": "true" if camera else "false",
        "recordings": str(out / "log"),
    }
    try:
        return load_deployment(
            file,
            endpoint=f"tcp/127.0.0.1:{free_port()}",
            run_dir=out / "run",
            variables=variables,
            building=building,
            secure=secure or None,
        )
    except DeployError as exc:
        raise CliError(str(exc)) from None


def wait_ready(bus: ZenohBus, robot: str, services: list[str], timeout_s: float) -> None:
    """Every service holds its liveliness token and nav publishes a pose estimate."""
    poses: list[PoseEstimate] = []

    def on_pose(key: str, payload: bytes) -> None:
        try:
            poses.append(decode(payload, PoseEstimate, key))
        except DecodeError:
            pass

    sub = bus.subscribe(keys.nav_pose(robot), on_pose)
    end, said = time.monotonic() + timeout_s, ""
    try:
        while time.monotonic() < end:
            alive = {k.split("/")[2] for k in bus.alive(keys.alive_all())}
            missing = [s for s in services if s not in alive]
            msg = (
                f"waiting for {', '.join(missing)}"
                if missing
                else ("waiting for a pose estimate" if not poses else "")
            )
            if not msg:
                return
            if msg != said:
                _say(msg)
                said = msg
            time.sleep(0.5)
    finally:
        sub.close()
    raise CliError(
        f"services not ready after {timeout_s:.0f} s ({said}); see the logs under the run folder"
    )


def _demo(args: argparse.Namespace) -> int:
    if args.robots < 1 or args.missions < 1:
        raise CliError("--robots and --missions must be at least 1")
    if args.robots > 1 or args.missions > 1:
        from missions.fleet import run_fleet_demo

        if args.start or args.to:
            raise CliError(
                "a fleet run draws its starts and missions from --seed: leave out --start and --to"
            )
        if args.timeout_s == 420.0:
            args.timeout_s = (
                600.0  # per mission, sim seconds: robots may wait for each other's cars
            )
        report = run_fleet_demo(args)
        print(json.dumps(report) if args.json else json.dumps(report, indent=2))
        return 0 if report.get("success_rate", 0) >= 0.95 else 1
    report = run_demo(args)
    print(json.dumps(report) if args.json else json.dumps(report, indent=2))
    return 0 if report.get("success") else 1


def run_demo(args: argparse.Namespace, during: Callable | None = None) -> dict:
    """One mission with every service a process; ``during(bus, deployment, status)`` runs twice
    a second while it goes (the faults bench's killer). ``args.stress`` busy processes compete
    for the CPU from start to end. ``args.devices`` picks the deployment (``emulated``: the real
    drivers on emulated devices), ``args.unplug`` the devices pulled mid-mission."""
    from missions.stress import Stress
    from shared.deploy import down, program_states, up

    t0 = time.monotonic()
    # SIGTERM (a supervisor, a CI timeout) must still bring the deployment down: make it unwind
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    devices = getattr(args, "devices", "sim")  # the faults bench passes its own arguments
    faults = _device_faults(args, devices)
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    building_path, start, to = prepare(args, out)
    building = load_building(building_path)
    sim = write_sim_file(out, start, args.seed, args.people, not args.no_camera)
    d = deployment(
        out,
        building_path,
        start,
        sim,
        not args.no_camera,
        DEPLOYMENTS[devices],
        secure=getattr(args, "secure", False),
    )
    if program_states(d) is not None:
        down(d)
    stress = Stress(getattr(args, "stress", 0))
    _say(
        f"starting {len(d.programs)} programs under supervisord (router {d.endpoint}); "
        f"logs in {d.run_dir / 'logs'}"
        + (f"; {stress.n} busy-loop processes beside them" if stress.n else "")
    )
    stress.start()
    states = up(d, wait_s=120)
    not_running = [n for n, (s, _) in states.items() if s != "RUNNING"]
    report: dict = {
        "success": False,
        "building": str(building_path),
        "start": start,
        "to": to,
        "seed": args.seed,
        "stress": stress.n,
        "devices": devices,
    }
    try:
        if not_running:
            raise CliError(
                f"programs not running: {', '.join(not_running)}; see {d.run_dir / 'logs'}"
            )
        _measure_mission(args, d, building, (start, to), faults, during, report, t0)
    finally:
        _say("shutting down")
        stress.stop()
        down(d)
    report["log"] = [str(p) for p in sorted((out / "log").glob("*.mcap"))]
    report["wall_s"] = round(time.monotonic() - t0, 1)
    (out / "report.json").write_text(json.dumps(report, indent=2))
    return report


def _measure_mission(args, d, building, start_to, faults, during, report: dict, t0) -> None:
    """Connects as the operator, waits for every service, runs the mission and fills ``report``
    with its outcome and the simulator's truth (collisions, nearest person, CPU)."""
    from missions.report import TruthCollector

    start, to = start_to
    try:
        bus = ZenohBus.connect(d.endpoint, wait_s=120, name="demo", auth_file=operator_auth(d))
    except BusError as exc:
        raise CliError(str(exc)) from None
    collector = TruthCollector(bus, "r1")
    collector.start()
    try:
        wait_ready(bus, "r1", d.services, timeout_s=300)  # a busy machine starts them slowly
        _say(f"all services up after {time.monotonic() - t0:.0f} s; mission {start} -> {to}")
        collector.measuring = True
        hook = (lambda st: during(bus, d, st)) if during is not None else None
        fuzz = _start_fuzz(args, bus, d, building)
        try:
            mission = _mission_with_faults(bus, args, to, faults, hook, report)
        finally:
            if fuzz is not None:
                report["fuzz"] = fuzz.close()
        time.sleep(1.0)  # last truth and health samples
        collector.measuring = False
        report.update(mission)
        report.update(_truth_figures(collector, building, to))
        report["cpu_total"] = round(sum(report["cpu_by_service"].values()), 3)
        report["success"] = bool(mission["success"]) and report["collisions"] == 0
        out = Path(args.out).resolve()
        report["pngs"] = _draw_floors(args, building, collector, out, start, to, mission)
    finally:
        collector.close()
        bus.close()


def _start_fuzz(args: argparse.Namespace, bus: ZenohBus, d, building):
    """The ``--fuzz`` sender, started (None without ``--fuzz``)."""
    n = getattr(args, "fuzz", 0)  # the faults bench passes its own arguments
    if n <= 0:
        return None
    from missions.fuzz_live import LiveFuzz

    if args.fuzz_rate <= 0:
        raise CliError(f"--fuzz-rate must be above 0, got {args.fuzz_rate}")
    _say(f"sending {n} bad payloads at {args.fuzz_rate:g}/s beside the mission")
    fuzz = LiveFuzz(bus, d, building, n, args.fuzz_rate, seed=args.seed)
    fuzz.start()
    return fuzz


def _device_faults(args: argparse.Namespace, devices: str) -> list:
    """The ``--unplug`` faults of the run (only emulated devices can be unplugged)."""
    from missions.device_faults import parse_fault

    try:
        faults = [parse_fault(spec) for spec in getattr(args, "unplug", [])]
    except ValueError as exc:
        raise CliError(str(exc)) from None
    if faults and devices != "emulated":
        raise CliError("--unplug needs --devices emulated (simulated devices cannot be unplugged)")
    return faults


def _mission_with_faults(
    bus: ZenohBus, args: argparse.Namespace, to: str, faults: list, hook, report: dict
) -> dict:
    """The mission of robot r1, its device faults scripted beside it (their record into
    ``report["device_faults"]``)."""
    from missions.device_faults import FaultScript
    from services.task_planner.mission import MissionError, run_mission

    script = FaultScript(bus, "r1", faults)
    script.start()
    try:
        return run_mission(
            bus, "r1", to, args.timeout_s, goal_id=f"demo-{args.seed}", on_status=hook
        )
    except MissionError as exc:
        raise CliError(str(exc)) from None
    finally:
        if faults:
            report["device_faults"] = script.close()


def _truth_figures(collector, building, to: str) -> dict:
    """What the simulator's truth says of the mission: people distances, collisions, final
    error, CPU by service."""
    floor, _, loc = to.partition(":")
    return {
        "min_person_distance_m": round(collector.min_dist_outside_car, 3)
        if collector.min_dist_outside_car < 1e9
        else None,
        "min_person_distance_any_m": round(collector.min_dist_any, 3)
        if collector.min_dist_any < 1e9
        else None,
        "collisions": collector.collisions,
        "collision_with": collector.collision_what,
        "final_error_m": collector.final_error_m(building, floor, loc),
        "cpu_by_service": collector.cpu_by_service(),
    }


def _draw_floors(
    args: argparse.Namespace, building, collector, out: Path, start: str, to: str, mission: dict
) -> list[str]:
    """The floor pictures, titled with the mission's outcome (and the collisions the truth saw)."""
    from missions.report import draw_floors

    outcome = mission["outcome"]
    if mission["outcome"] == "succeeded" and collector.collisions:
        outcome = f"reached the goal with {collector.collisions} collision(s)"
    title = f"{building.name}: {start} -> {to}, {outcome} in {mission['duration_s']:.0f} s"
    if mission.get("elevator"):
        title += f", elevator {mission['elevator']}"
    return draw_floors(
        building,
        collector,
        out / "floors",
        title,
        start=start,
        goal=to,
        track_ids=getattr(args, "track_ids", False),
    )
