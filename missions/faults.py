"""``liftnav bench faults``: missions that survive a killed service.

Each run is a whole mission on the generated 10-floor building (as ``liftnav bench mission``)
in which one program (one of the seven services or the router) is killed with SIGKILL at a
random moment (0 .. ``--max-delay-s`` into a chosen phase); supervisord starts it again and the
mission goes on. Over the runs every program and every phase is hit at least once (each list
is shuffled and cycled). Reported per run: the victim, the phase, when it was killed, how long
until the program was back (its liveliness token, or for the router the first Health heard
again: ``back_after_s``), the outcome and duration; overall the success rate and the
collisions.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time

import numpy as np

from missions.bench import RUN_FIELDS, _random_mission
from shared import keys

VICTIMS = (
    "router",
    "recorder",
    "hw_bridge",
    "map_mux",
    "elevator_monitor",
    "people_tracker",
    "nav",
    "task_planner",
)
PHASES = ("go_to_elevator", "wait_car", "enter", "ride", "go_to_destination")


def _seeds(text: str) -> set[int]:
    try:
        return {int(t) for t in text.split(",") if t.strip()}
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds like 302,305, not {text!r}") from None


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--runs", type=int, default=16, help="missions (default 16: every program twice)"
    )
    p.add_argument("--seed", type=int, default=300, help="first seed (default 300)")
    p.add_argument("--people", type=int, default=4, help="people per floor (default 4)")
    p.add_argument("--no-camera", action="store_true", help="lidar-only people tracking")
    p.add_argument(
        "--max-delay-s",
        type=float,
        default=6.0,
        help="kill at most this long into the phase (default 6)",
    )
    p.add_argument(
        "--timeout-s",
        type=float,
        default=480.0,
        help="per-mission timeout, mission (sim) seconds (default 480)",
    )
    p.add_argument(
        "--out-dir", default="runs/bench_faults", help="where each run's log, PNGs and report go"
    )
    p.add_argument(
        "--only",
        type=_seeds,
        default=set(),
        help="comma-separated seeds of the schedule to run, the rest skipped (to re-run a run "
        "of a bench: the same --seed and --runs, and its seed here)",
    )


def schedule(runs: int, rng: np.random.Generator) -> list[tuple[str, str]]:
    """(victim, phase) per run: each victim and each phase at least once when ``runs`` allows."""
    victims = [VICTIMS[i] for i in rng.permutation(len(VICTIMS))]
    phases = [PHASES[i] for i in rng.permutation(len(PHASES))]
    return [(victims[i % len(victims)], phases[i % len(phases)]) for i in range(runs)]


class Killer:
    """Kills ``victim`` once the mission has been in ``phase`` for ``delay_s``, then watches for
    it to be back."""

    def __init__(self, victim: str, phase: str, delay_s: float) -> None:
        self.victim, self.phase, self.delay_s = victim, phase, delay_s
        self.phase_seen: float | None = None
        self.killed_at_s: float | None = None  # mission time of the kill
        self.killed_mono = 0.0
        self.back_after_s: float | None = None
        self.state_at_kill = ""

    def __call__(self, bus, d, st) -> None:
        if self.killed_at_s is None:
            self._maybe_kill(d, st)
        elif self.back_after_s is None and self._is_back(bus):
            self.back_after_s = round(time.monotonic() - self.killed_mono, 1)
            print(
                f"[bench faults]   {self.victim} back after {self.back_after_s} s",
                file=sys.stderr,
                flush=True,
            )

    def _maybe_kill(self, d, st) -> None:
        if st.phase != self.phase:
            return
        if self.phase_seen is None:
            self.phase_seen = time.monotonic()
        if time.monotonic() - self.phase_seen < self.delay_s:
            return
        from shared.deploy import program_states

        program = next(
            (p.name for p in d.programs if p.name == self.victim or p.service == self.victim), None
        )
        pid = (program_states(d) or {}).get(program, ("", 0))[1] if program else 0
        if not pid:
            return  # not running at this moment (starting): try again next time
        os.kill(pid, signal.SIGKILL)
        self.killed_at_s, self.killed_mono = round(st.elapsed_s, 1), time.monotonic()
        self.state_at_kill = "/".join(st.state_path)
        print(
            f"[bench faults]   killed {program} (pid {pid}) at {self.killed_at_s} s "
            f"in {self.state_at_kill}",
            file=sys.stderr,
            flush=True,
        )

    def _is_back(self, bus) -> bool:
        if self.victim == "router":
            return bool(bus.alive(keys.alive_all(), timeout_s=0.5))
        return bool(bus.alive(f"{keys.ROOT}/alive/{self.victim}/*", timeout_s=0.5))


def planned_runs(args: argparse.Namespace) -> list[tuple[int, int, str, str, float]]:
    """(index, seed, victim, phase, delay) of each run to make: the whole schedule of ``--runs``
    from ``--seed``, or of it the runs ``--only`` names (each as in the whole bench)."""
    rng = np.random.default_rng(args.seed)
    runs = []
    for i, (victim, phase) in enumerate(schedule(args.runs, rng)):
        delay_s = float(rng.uniform(0.0, args.max_delay_s))  # drawn for every run, made or not
        if not args.only or args.seed + i in args.only:
            runs.append((i, args.seed + i, victim, phase, delay_s))
    return runs


def run(args: argparse.Namespace) -> dict:
    from missions.demo import run_demo
    from services.hw_bridge.generator import generate_building

    results = []
    for i, seed, victim, phase, delay_s in planned_runs(args):
        out = f"{args.out_dir}/run_{seed}"
        building = str(generate_building(f"{out}/building", floors=10, seed=seed))
        start, to = _random_mission(building, np.random.default_rng(seed))
        killer = Killer(victim, phase, delay_s)
        print(
            f"[bench faults] run {i + 1}/{args.runs}: seed {seed} {start} -> {to}; kill {victim} "
            f"{killer.delay_s:.1f} s into {phase}",
            file=sys.stderr,
            flush=True,
        )
        demo_args = argparse.Namespace(
            building=building,
            start=start,
            to=to,
            seed=seed,
            floors=10,
            people=args.people,
            out=out,
            timeout_s=args.timeout_s,
            no_camera=args.no_camera,
            stress=0,
        )
        try:
            rep = run_demo(demo_args, during=killer)
        except Exception as exc:  # noqa: BLE001 - one broken run is a failed mission, not a dead bench
            rep = {"success": False, "last_error": f"{type(exc).__name__}: {exc}"}
        results.append(
            {
                "seed": seed,
                "start": start,
                "to": to,
                "victim": victim,
                "phase": phase,
                "killed_at_s": killer.killed_at_s,
                "state_at_kill": killer.state_at_kill,
                "back_after_s": killer.back_after_s,
                "log_dir": out,
                **{k: rep.get(k) for k in RUN_FIELDS},
            }
        )
        print(
            "[bench faults]   -> "
            + ("ok" if rep.get("success") else "FAILED: " + str(rep.get("last_error"))),
            file=sys.stderr,
            flush=True,
        )
    killed = [r for r in results if r["killed_at_s"] is not None]
    return {
        "missions": len(results),
        "succeeded": sum(1 for r in results if r["success"]),
        "success_rate": round(sum(1 for r in results if r["success"]) / max(len(results), 1), 3),
        "collisions": sum(r["collisions"] or 0 for r in results),
        "killed": len(killed),
        "victims_hit": sorted({r["victim"] for r in killed}),
        "phases_hit": sorted({r["phase"] for r in killed}),
        "not_killed": [
            {"seed": r["seed"], "victim": r["victim"], "phase": r["phase"]}
            for r in results
            if r["killed_at_s"] is None
        ],  # the mission never reached the phase (or ended first)
        "runs": results,
    }
