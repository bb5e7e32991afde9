"""``liftnav demo --robots N --missions M``: a fleet in one simulated building, every robot its
own host (deploy/fleet.yaml), M missions each between random floors, one JSON report.

Generates the default 10-floor office building (or takes ``--building``), gives robot ``i``
its own start office and missions drawn from ``(seed, i)`` alone (so robot r1 has the same
missions at every fleet size: the fleet bench compares them), starts the fleet deployment
(building host + one host per robot, each on its own loopback address), runs each robot's
missions one after the other (all robots at once), and reports success, double boardings,
collisions between robots, the closest two robots came, elevator waits, the real-time factor,
CPU by host and service, and a PNG per floor with every robot's trajectory. Times are sim
seconds.
"""

from __future__ import annotations

import json
import socket
import statistics
import sys
import threading
import time
from pathlib import Path

import numpy as np
import yaml

from shared import keys
from shared.building import Building, load_building
from shared.cli import CliError

REPO = Path(__file__).resolve().parents[1]
FLEET = REPO / "deploy" / "fleet.yaml"
ROBOT_SERVICES = ("elevator_monitor", "people_tracker", "nav", "task_planner", "recorder")


def _say(msg: str) -> None:
    print(f"[fleet] {msg}", file=sys.stderr, flush=True)


def fleet_missions(
    building: Building, robot_index: int, n_missions: int, seed: int
) -> tuple[str, list[str]]:
    """Robot ``robot_index``'s start and its missions, from ``(seed, robot_index)`` alone: an
    office of its own (offices are dealt out in turn) and each mission to an office on
    another floor."""
    rng = np.random.default_rng([seed, robot_index])
    floors = building.floor_ids_by_level()

    def offices(fid: str) -> list[str]:
        return sorted(
            n for n in building.floors[fid].locations if n.startswith("office_")
        ) or sorted(building.floors[fid].locations)

    start_floor = (
        floors[robot_index % len(floors)]
        if len(floors) < 3
        else floors[int(rng.integers(len(floors)))]
    )
    names = offices(start_floor)
    start = f"{start_floor}:{names[(robot_index * 3) % len(names)]}"
    missions, here = [], start_floor
    for _ in range(n_missions):
        there = str(rng.choice([f for f in floors if f != here]))
        names = offices(there)
        missions.append(f"{there}:{names[int(rng.integers(len(names)))]}")
        here = there
    return start, missions


def _free_port(addresses: list[str]) -> int:
    """A port free (with the next one, for the links) on every host address."""
    for _ in range(50):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        if port > 64000:
            continue
        try:
            for a in addresses:
                for p in (port, port + 1):
                    with socket.socket() as t:
                        t.bind((a, p))
            return port
        except OSError:
            continue
    raise CliError("no free port pair on the fleet's loopback addresses")


def fleet_deployment(
    out: Path, building: Path, sim: Path, starts: list[str], rtf: str, camera: bool
):
    """deploy/fleet.yaml for this run: N robots, its own ports, run folder, building, sim file."""
    from shared.deploy import DeployError, load_deployment

    raw = yaml.safe_load(FLEET.read_text())
    raw["root"] = str(REPO)
    raw["robots"] = {"count": len(starts)}
    raw["vars"]["starts"] = ",".join(starts)  # the file alone describes the run (liftnav status)
    path = out / "fleet.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    b_addr = raw["hosts"]["building"]["address"]
    first = int(raw["hosts"]["robot"]["address"].rsplit(".", 1)[1])
    addrs = [b_addr] + [f"127.0.0.{first + i}" for i in range(len(starts))]
    port = _free_port(addrs)
    variables = {
        "sim": str(sim),
        "starts": ",".join(starts),
        "camera": "true" if camera else "false",
        "rtf": rtf,
        "recordings": str(out / "log"),
    }
    try:
        return load_deployment(
            path,
            endpoint=f"tcp/{b_addr}:{port}",
            run_dir=out / "run",
            variables=variables,
            building=building,
        )
    except DeployError as exc:
        raise CliError(str(exc)) from None


def write_fleet_sim(out: Path, seed: int, people: int, camera: bool, start: str) -> Path:
    sim = yaml.safe_load((REPO / "deploy" / "sim" / "default.yaml").read_text())
    sim["seed"], sim["robot"]["start"] = seed, start
    sim["people"]["per_floor"], sim["camera"]["enabled"] = people, camera
    path = out / "sim.yaml"
    path.write_text(yaml.safe_dump(sim, sort_keys=False))
    return path


def wait_fleet_ready(bus, robots: list[str], timeout_s: float) -> None:
    """Every robot's services hold their tokens, map_mux and the simulator theirs; each robot has a
    pose."""
    from shared.codec import DecodeError, decode
    from shared.msgs import PoseEstimate

    posed: set[str] = set()

    def on_pose(key: str, payload: bytes) -> None:
        try:
            decode(payload, PoseEstimate, key)
        except DecodeError:
            return
        posed.add(keys.robot_from_key(key))

    sub = bus.subscribe(keys.nav_pose_all(), on_pose)
    end, said = time.monotonic() + timeout_s, ""
    try:
        while time.monotonic() < end:
            alive = {tuple(k.split("/")[2:4]) for k in bus.alive(keys.alive_all(), timeout_s=2.0)}
            missing = [
                f"{s}[{r}]"
                for r in robots
                for s in ROBOT_SERVICES + ("hw_bridge",)
                if (s, r) not in alive
            ]
            missing += [] if any(s == "map_mux" for s, _ in alive) else ["map_mux"]
            missing += [f"pose[{r}]" for r in robots if r not in posed and not missing]
            msg = (
                f"waiting for {', '.join(missing[:6])}{' ...' if len(missing) > 6 else ''}"
                if missing
                else ""
            )
            if not msg:
                return
            if msg != said:
                _say(msg)
                said = msg
            time.sleep(1.0)
    finally:
        sub.close()
    raise CliError(
        f"fleet not ready after {timeout_s:.0f} s ({said}); see the logs under the run folder"
    )


def _robot_missions(
    bus, robot: str, missions: list[str], timeout_s: float, wall_per_sim: float, out: list
) -> None:
    from services.task_planner.mission import MissionError, run_mission

    for k, to in enumerate(missions):
        try:
            rep = run_mission(
                bus, robot, to, timeout_s * wall_per_sim, progress=None, goal_id=f"{robot}-m{k + 1}"
            )
        except MissionError as exc:
            rep = {
                "success": False,
                "last_error": str(exc),
                "duration_s": 0.0,
                "phase_durations_s": {},
            }
        rep.update({"robot": robot, "to": to, "mission": k + 1})
        rep.pop("transitions", None)
        out.append(rep)
        _say(
            f"{robot} mission {k + 1}/{len(missions)} to {to}: "
            f"{'ok' if rep['success'] else 'FAILED'} in {rep.get('duration_s', 0):.0f} s sim"
            + ("" if rep["success"] else ": " + str(rep.get("last_error")))
        )


class CarKiller:
    """``--kill-in-car ROBOT``: SIGKILL every program of that robot's host once its mission is in
    the ride phase (a robot dying in a car), keep supervisord from restarting them, and time how
    long its last claim stays alive (the others' books drop it at its ``expires_ns``)."""

    def __init__(self, bus, d, robot: str, building: str) -> None:
        from shared.codec import DecodeError, decode
        from shared.msgs import ElevatorClaim, TaskStatus

        self.d, self.robot, self.killed_ns, self.killed_sim_ns = d, robot, 0, 0
        self.last_claim: ElevatorClaim | None = None
        self.claims_after_kill = 0

        def on_status(key: str, payload: bytes) -> None:
            try:
                st = decode(payload, TaskStatus, key)
            except DecodeError:
                return
            if st.phase == "ride" and not self.killed_ns:
                self.kill(st.header.stamp_ns)

        def on_claim(key: str, payload: bytes) -> None:
            try:
                c = decode(payload, ElevatorClaim, key)
            except DecodeError:
                return
            if c.claimant == robot:
                self.last_claim = c
                self.claims_after_kill += bool(self.killed_ns)

        self._subs = [
            bus.subscribe(keys.task_status(robot), on_status),
            bus.subscribe(keys.elevator_claims(building), on_claim),
        ]

    def kill(self, sim_ns: int) -> None:
        from shared.deploy import ctl

        self.killed_ns, self.killed_sim_ns = time.monotonic_ns(), sim_ns
        ctl(self.d, "signal", "KILL", f"{self.robot}:*")
        ctl(self.d, "stop", f"{self.robot}:*")  # no restart: the robot is gone
        _say(f"{self.robot} killed in its car (every program of its host, SIGKILL)")

    def report(self) -> dict:
        c = self.last_claim
        out = {
            "robot": self.robot,
            "killed": bool(self.killed_ns),
            "claims_after_kill": self.claims_after_kill,
        }
        if c is not None and self.killed_sim_ns:
            out["claim_left_alive_s"] = round(
                (c.expires_ns - self.killed_sim_ns) / 1e9, 1
            )  # <= claim_ttl_s
            out["elevator"] = c.elevator_id
        return out

    def close(self) -> None:
        for s in self._subs:
            s.close()


def run_fleet_demo(args) -> dict:
    """The fleet run of ``liftnav demo --robots N``; its report (also written to
    out/report.json)."""
    import signal

    from missions.fleet_report import FleetCollector, draw_fleet_floors
    from services.hw_bridge.generator import generate_building
    from services.task_planner.config import TaskPlannerConfig
    from services.task_planner.core_fleet import arbitration_params
    from shared.bus import BusError, ZenohBus
    from shared.deploy import down, program_states, up

    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # a timeout still brings the fleet down
    t0 = time.monotonic()
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    path = (
        Path(args.building).resolve()
        if args.building
        else generate_building(out / "building", floors=args.floors, seed=args.seed)
    )
    building = load_building(path)
    robots = [f"r{i + 1}" for i in range(args.robots)]
    plans = [fleet_missions(building, i, args.missions, args.seed) for i in range(args.robots)]
    camera = bool(getattr(args, "camera", False))
    sim = write_fleet_sim(out, args.seed, args.people, camera, plans[0][0])
    d = fleet_deployment(out, path, sim, [s for s, _ in plans], str(args.rtf), camera)
    if program_states(d) is not None:
        down(d)
    _say(
        f"{len(robots)} robots, {args.missions} missions each; {len(d.programs)} programs on "
        f"{len(robots) + 1} hosts (building router {d.endpoint}); logs in {d.run_dir / 'logs'}"
    )
    report: dict = {
        "robots": len(robots),
        "seed": args.seed,
        "building": str(path),
        "starts": {r: s for r, (s, _) in zip(robots, plans, strict=True)},
    }
    states = up(d, wait_s=180)
    try:
        bad = [n for n, (s, _) in states.items() if s != "RUNNING"]
        if bad or len(states) < len(d.programs):
            raise CliError(
                f"programs not running: {', '.join(bad) or 'some'}; see {d.run_dir / 'logs'}"
            )
        try:
            from shared.security import operator_auth

            bus = ZenohBus.connect(
                d.endpoint, wait_s=30, name="fleet-demo", auth_file=operator_auth(d)
            )
        except BusError as exc:
            raise CliError(str(exc)) from None
        collector = FleetCollector(bus, robots, building, arbitration_params(TaskPlannerConfig()))
        collector.start()
        try:
            wait_fleet_ready(bus, robots, timeout_s=300)
            _say(f"fleet up after {time.monotonic() - t0:.0f} s")
            collector.measuring = True
            time.sleep(3.0)
            rtf = statistics.median(collector.rtf) if collector.rtf else 0.3
            killer = (
                CarKiller(bus, d, args.kill_in_car, building.name)
                if getattr(args, "kill_in_car", "")
                else None
            )
            results = _drive_fleet(bus, robots, plans, args.timeout_s, rtf, killer)
            collector.measuring = False
            report.update(_fleet_results(results, collector, killer))
            report["pngs"] = draw_fleet_floors(building, collector, out / "floors", building.name)
        finally:
            collector.close()
            bus.close()
    finally:
        _say("shutting the fleet down")
        down(d)
    report["wall_s"] = round(time.monotonic() - t0, 1)
    (out / "report.json").write_text(json.dumps(report, indent=2))
    return report


def _drive_fleet(
    bus, robots: list[str], plans: list, timeout_s: float, rtf: float, killer
) -> list[dict]:
    """Every robot's missions, each robot in its own thread; their reports as they come."""
    results: list[dict] = []
    threads = [
        threading.Thread(
            target=_robot_missions,
            args=(bus, r, ms, timeout_s, 1.5 / max(rtf, 0.02), results),
            daemon=True,
        )
        for r, (_, ms) in zip(robots, plans, strict=True)
    ]
    for th in threads:
        th.start()
    for r, th in zip(robots, threads, strict=True):
        # a killed robot's mission follower is left behind (it would only time out)
        while th.is_alive() and not (killer is not None and killer.killed_ns and r == killer.robot):
            th.join(1.0)
    return results


def _fleet_results(results: list[dict], collector, killer) -> dict:
    """The fleet's summary (without a robot killed in its car) and what the kill did."""
    out = summarise(
        [r for r in results if killer is None or r["robot"] != killer.robot]
        if killer is not None and killer.killed_ns
        else results,
        collector.results(),
    )
    if killer is not None:
        killer.close()
        out["killed_in_car"] = killer.report()
        out["killed_missions"] = [r for r in results if r["robot"] == killer.robot]
    return out


def summarise(results: list[dict], measured: dict) -> dict:
    ok = [r for r in results if r.get("success")]
    waits = [
        r["phase_durations_s"].get("wait_car", 0.0) for r in results if r.get("phase_durations_s")
    ]
    per_robot: dict[str, list[float]] = {}
    for r in ok:
        per_robot.setdefault(r["robot"], []).append(r["duration_s"])
    return {
        "missions": len(results),
        "succeeded": len(ok),
        "success_rate": round(len(ok) / max(len(results), 1), 3),
        "success": bool(results) and len(ok) == len(results) and measured["robot_collisions"] == 0,
        **measured,
        "elevator_wait_s": {
            "median": round(statistics.median(waits), 1) if waits else None,
            "max": round(max(waits), 1) if waits else None,
        },
        "mission_time_s_median": round(statistics.median(r["duration_s"] for r in ok), 1)
        if ok
        else None,
        "mission_time_s_by_robot": {
            r: round(statistics.median(v), 1) for r, v in sorted(per_robot.items())
        },
        "failures": [
            {k: r.get(k) for k in ("robot", "mission", "to", "last_error", "stuck_in")}
            for r in results
            if not r.get("success")
        ],
        "runs": results,
    }
