"""The simulator of a fleet: one building, N robots in one ``World`` (shared cars, doors and
people; each robot's body in the others' lidar and camera and in the crowd's way), each
robot's devices on its own keys ``liftnav/<robot>/sensor/*``.

The simulator stands for each robot's own devices, so each robot's sensor, command, help and
clock traffic goes through that robot's own router (one zenoh session per robot host,
``--robot-endpoints``): cutting the link between a robot's router and the building's leaves
the robot its sensors, its clock and its commands. The truth (for the evaluators) goes out on
the building router (``--endpoint``). ``--auto-rtf``: the real-time factor follows
``core_rtf.AutoRtf`` (the largest this machine sustains); every Clock message carries the
factor achieved.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

from services.hw_bridge import checkpoint
from services.hw_bridge.core_rtf import AutoRtf
from services.hw_bridge.core_world import World
from services.hw_bridge.devices import SimBarometer, SimBase, SimCamera, SimLidar
from services.hw_bridge.node import BridgeNode
from services.hw_bridge.sim_node import SimNode, WorldClock
from services.hw_bridge.spec import SPEC
from shared import keys
from shared.config import ConfigError
from shared.msgs import Clock as ClockMsg
from shared.msgs import Health, HelpRequest
from shared.msgs.base import Header
from shared.node import Node
from shared.service import ServiceContext

log = logging.getLogger("liftnav.hw_bridge")
WARM_UP_S = 5.0  # auto RTF leaves the factor alone this long after the start
LAG_OVERRUNS = 3  # a service overrunning this many ticks between two of its Health reports lags


def fleet_layout(args) -> tuple[list[str], list[str], list[str]]:
    """Robots, their router endpoints and their starts from the flags (ConfigError naming the
    flag)."""
    robots = [r.strip() for r in args.robots.split(",") if r.strip()]
    if len(set(robots)) != len(robots):
        raise ConfigError(f"--robots {args.robots!r}: a robot is named twice")
    eps = [e.strip() for e in (args.robot_endpoints or "").split(",") if e.strip()] or [
        args.endpoint
    ] * len(robots)
    starts = [s.strip() for s in (args.starts or "").split(",") if s.strip()] or [""] * len(robots)
    for flag, values in (("--robot-endpoints", eps), ("--starts", starts)):
        if len(values) != len(robots):
            raise ConfigError(
                f"{flag}: {len(values)} given for {len(robots)} robots "
                "(fix: one per robot of --robots)"
            )
    return robots, eps, starts


def build(ctx: ServiceContext) -> FleetSimNode:
    from shared.bus import ZenohBus, check_endpoint
    from shared.keys import validate_id

    robots, eps, starts = fleet_layout(ctx.args)
    for r, ep in zip(robots, eps, strict=True):
        validate_id("robot", r)
        check_endpoint(ep)
    try:
        world = World.from_files(ctx.args.building, ctx.args.sim, ctx.args.seed, robot=None)
        for r, start in zip(robots, starts, strict=True):
            world.add_robot(r, start or world.cfg.robot.start)
        world.spawn_people()
    except KeyError as exc:
        raise ConfigError(f"{ctx.args.sim}: {exc}") from None
    buses = {}
    for r, ep in zip(robots, eps, strict=True):
        buses[r] = (
            ctx.bus
            if ep == ctx.args.endpoint
            else ZenohBus.connect(ep, name=f"hw_bridge[{r}]", stop=ctx.stop)
        )
    state = Path(ctx.args.state_dir) / "world.pickle" if ctx.args.state_dir else None
    if state is not None and checkpoint.load(world, state):
        log.info("went on from the world checkpoint %s at sim time %.1f s", state, world.t_s)
    log.info(
        "simulating %s (%d floors, %d elevators, %d people) for robots %s at RTF %s",
        world.building.name,
        len(world.floors),
        len(world.cars),
        len(world.crowd.people),
        ", ".join(robots),
        "auto" if ctx.config.auto_rtf else f"{ctx.config.real_time_factor:.2f}",
    )
    return FleetSimNode(ctx.bus, buses, world, ctx.config, state)


class FleetSimNode(SimNode):
    """``SimNode``'s pacing and checkpoints over N robots, each on its own bus."""

    def __init__(
        self, bus, robot_buses: dict, world: World, cfg, checkpoint_file: Path | None = None
    ) -> None:
        self.world, self.cfg, self.bus, self.checkpoint_file = world, cfg, bus, checkpoint_file
        self.robot, self._next_checkpoint, self.rtf = "", 0.0, 0.0
        self._next_clock = self._next_truth = 0
        self.target_rtf = cfg.real_time_factor
        self.auto = (
            AutoRtf(
                target=min(max(cfg.real_time_factor, 0.05), cfg.auto_rtf_max), hi=cfg.auto_rtf_max
            )
            if cfg.auto_rtf
            else None
        )
        if self.auto is not None:
            self.target_rtf = self.auto.target
        import threading

        self.lock = threading.Lock()
        self.clock = WorldClock(world)
        self.robot_buses = robot_buses
        self.node = Node.for_spec(
            SPEC, bus, clock=self.clock, building=world.building.name
        )  # truth
        self.bridges: dict[str, BridgeNode] = {}
        for r, rbus in robot_buses.items():
            b = BridgeNode(
                rbus,
                r,
                self.clock,
                cfg,
                SimBase(world, r),
                SimLidar(world, r),
                SimCamera(world, r) if cfg.publish_rgbd else None,
                SimBarometer(world, r),
                lock=self.lock,
                building=world.building.name,
            )
            b.node.subscribe(keys.hri_request(r), HelpRequest, self._helper_for(r))
            self.bridges[r] = b
        self._busy_s = 0.0
        self._overruns: dict[tuple[str, str], int] = {}  # (service, instance) -> its loop_overruns
        self._lagging: set[tuple[str, str]] = set()
        if self.auto is not None:  # the services' tick overruns say when the machine is full
            self.node.subscribe(keys.health_all(), Health, self._on_health)

    def _on_health(self, key: str, h: Health) -> None:
        if h.service == "hw_bridge":
            return
        k = (h.service, h.instance)
        before = self._overruns.get(k, h.loop_overruns)
        self._overruns[k] = h.loop_overruns
        if h.loop_overruns - before >= LAG_OVERRUNS:
            self._lagging.add(k)

    def _helper_for(self, robot: str):
        def on_help(key: str, req: HelpRequest) -> None:
            with self.lock:
                ok = self.world.help_request(robot, req)
            log.info(
                "%s asks %r (%s %s): %s",
                robot,
                req.request_id,
                req.action,
                req.target_floor or req.floor_id,
                "a person will press the button" if ok else "nobody helps",
            )

        return on_help

    def activate(self) -> None:
        for b in self.bridges.values():
            b.activate()
        self.node.activate()
        self.node.stats.set_status("ok")
        self._wall0 = self._win_wall = self._started = time.monotonic()
        self._sim0 = self._win_sim = self.world.t_s

    def step_once(self) -> None:
        t0 = time.thread_time()  # CPU time: a busy machine's preemption is not the sim's own cost
        w = self.world
        with self.lock:
            w.step(w.cfg.physics_dt_s)
            now = w.stamp_ns
            for b in self.bridges.values():
                b.poll(now)
            if now >= self._next_clock:  # each robot's clock through its own router
                self._next_clock = now + int(1e9 / self.cfg.clock_rate_hz)
                rtf = self.rtf or self.target_rtf or 1.0
                for r, b in self.bridges.items():
                    b.node.publish(
                        keys.sim_clock(),
                        ClockMsg(header=Header(now, "sim", r), real_time_factor=rtf),
                    )
            if self.cfg.publish_truth and now >= self._next_truth:
                self._next_truth = now + int(1e9 / self.cfg.truth_rate_hz)
                for r in self.bridges:
                    self.node.publish(keys.truth_robot(r), w.truth_robot(r))
                self.node.publish(keys.truth_people(), w.truth_people())
                for eid in w.cars:
                    self.node.publish(keys.truth_elevator(eid), w.truth_elevator(eid))
            for line in w.log:
                log.info("%s", line)
            w.log.clear()
        self._busy_s += time.thread_time() - t0

    def tick(self) -> None:
        win_wall = self._win_wall
        super().tick()
        warm = self._win_wall - self._started >= WARM_UP_S  # the first windows measure the start-up
        if (
            self.auto is not None and self._win_wall != win_wall and warm
        ):  # a 1 s window closed: adjust
            window_s = max(self._win_wall - win_wall, 1e-3)
            busy = self._busy_s / window_s
            lagging, self._lagging = len(self._lagging), set()
            before = self.target_rtf
            self.target_rtf = self.auto.update(
                busy, self.rtf, lagging, self.world.cfg.physics_dt_s / window_s
            )
            if abs(self.target_rtf - before) > 0.1 * before:
                log.info(
                    "RTF %.3f -> %.3f (sim busy %.2f of a core, achieved %.3f, "
                    "%d services lagging)",
                    before,
                    self.target_rtf,
                    busy,
                    self.rtf,
                    lagging,
                )
            self._wall0, self._sim0 = (
                time.monotonic(),
                self.world.t_s,
            )  # pace the new factor from here
        if self._win_wall != win_wall:
            self._busy_s = 0.0
        self.node.tick()

    def close(self) -> None:
        for r, b in self.bridges.items():
            b.close()
            if self.robot_buses[r] is not self.bus:
                self.robot_buses[r].close()
        self.node.close()
