"""The simulator process: steps the ``World`` in pace with wall time at the configured real-time
factor, runs the ``BridgeNode`` on simulated devices, publishes ``sim/clock`` and the truth, and
takes help requests (``hri/request``, answered by a simulated person) and, when the sim file
enables it, direct lift calls (``building/<b>/elevator/<id>/call``).

Pacing: sim time advances in fixed physics steps; when the machine cannot keep up the sim runs
slower than asked (never skipping physics), and the Clock message carries the measured factor.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

from services.hw_bridge import checkpoint
from services.hw_bridge.config import HwBridgeConfig
from services.hw_bridge.core_world import World
from services.hw_bridge.device_factory import make_devices
from services.hw_bridge.node import BridgeNode
from shared import keys
from shared.bus import Bus
from shared.config import ConfigError
from shared.msgs import Clock as ClockMsg
from shared.msgs import DevicePlug, ElevatorCall, HelpRequest
from shared.msgs.base import Header
from shared.service import ServiceContext

log = logging.getLogger("liftnav.hw_bridge")


class WorldClock:
    def __init__(self, world: World) -> None:
        self.world = world

    def now_ns(self) -> int:
        return self.world.stamp_ns


def build(ctx: ServiceContext):
    """The simulator, or without ``--building`` the bridge of a real robot (robot_node); with
    ``--robots`` the simulator of a fleet in one building (fleet_node)."""
    if not ctx.args.building:
        from services.hw_bridge.robot_node import RobotBridge

        return RobotBridge(ctx.bus, ctx.robot, ctx.config, ctx.clock)
    if ctx.args.robots:  # a fleet in one building: services.hw_bridge.fleet_node
        from services.hw_bridge.fleet_node import build as build_fleet

        return build_fleet(ctx)
    try:
        world = World.from_files(ctx.args.building, ctx.args.sim, ctx.args.seed, robot=ctx.robot)
    except KeyError as exc:
        raise ConfigError(f"{ctx.args.sim}: {exc}") from None
    state = Path(ctx.args.state_dir) / "world.pickle" if ctx.args.state_dir else None
    if state is not None and checkpoint.load(world, state):
        log.info("went on from the world checkpoint %s at sim time %.1f s", state, world.t_s)
    log.info(
        "simulating %s (%d floors, %d elevators, %d people) for robot %s at RTF %.2f",
        world.building.name,
        len(world.floors),
        len(world.cars),
        len(world.crowd.people),
        ctx.robot,
        ctx.config.real_time_factor,
    )
    return SimNode(ctx.bus, world, ctx.robot, ctx.config, state)


class SimNode:
    def __init__(
        self,
        bus: Bus,
        world: World,
        robot: str,
        cfg: HwBridgeConfig,
        checkpoint_file: Path | None = None,
    ) -> None:
        self.world, self.robot, self.cfg, self.bus = world, robot, cfg, bus
        self.checkpoint_file = checkpoint_file
        self._next_checkpoint = 0.0
        self.lock = threading.Lock()
        self.clock = WorldClock(world)
        self.devices = d = make_devices(
            cfg.devices, world, robot, self.clock, camera_enabled=cfg.publish_rgbd
        )
        self.bridge = BridgeNode(
            bus,
            robot,
            self.clock,
            cfg,
            d.base,
            d.lidar,
            d.camera,
            d.barometer,
            lock=self.lock,
            building=world.building.name,
            device_health=d,
        )
        self.node = node = self.bridge.node
        node.subscribe(keys.hri_request(robot), HelpRequest, self._on_help)
        node.subscribe(keys.sim_device_plug(robot), DevicePlug, self._on_plug)
        if world.cfg.elevators.direct_api:
            for eid in world.cars:
                node.subscribe(
                    keys.elevator_call(world.building.name, eid), ElevatorCall, self._on_call
                )
        self.rtf = 0.0
        self.target_rtf = (
            cfg.real_time_factor
        )  # what tick paces to (fleet_node's auto mode moves it)
        self._next_clock = 0
        self._next_truth = 0

    def _on_help(self, key: str, req: HelpRequest) -> None:
        with self.lock:
            ok = self.world.help_request(self.robot, req)
        log.info(
            "help request %r (%s %s): %s",
            req.request_id,
            req.action,
            req.target_floor or req.floor_id,
            "a person will press the button" if ok else "nobody helps",
        )

    def _on_plug(self, key: str, msg: DevicePlug) -> None:
        with self.lock:
            ok = self.devices.set_plugged(msg.device, msg.plugged)
        if not ok:
            log.warning(
                "%s %s: not an emulated device of this robot",
                "plug" if msg.plugged else "unplug",
                msg.device,
            )

    def _on_call(self, key: str, call: ElevatorCall) -> None:
        with self.lock:
            try:
                self.world.elevator_call(call)
            except (ValueError, KeyError) as exc:
                log.warning("lift API call rejected: %s", exc)

    def step_once(self) -> None:
        """One physics step plus whatever is due to publish (holding the world lock)."""
        w = self.world
        with self.lock:
            w.step(w.cfg.physics_dt_s)
            self.devices.step()
            now = w.stamp_ns
            self.bridge.poll(now)
            if now >= self._next_clock:
                self._next_clock = now + int(1e9 / self.cfg.clock_rate_hz)
                self.node.publish(
                    keys.sim_clock(),
                    ClockMsg(
                        header=Header(now, "sim", ""),
                        real_time_factor=self.rtf or self.cfg.real_time_factor or 1.0,
                    ),
                )
            if self.cfg.publish_truth and now >= self._next_truth:
                self._next_truth = now + int(1e9 / self.cfg.truth_rate_hz)
                self.node.publish(keys.truth_robot(self.robot), w.truth_robot(self.robot))
                self.node.publish(keys.truth_people(), w.truth_people())
                for eid in w.cars:
                    self.node.publish(keys.truth_elevator(eid), w.truth_elevator(eid))
            for line in w.log:
                log.info("%s", line)
            w.log.clear()

    def activate(self) -> None:
        self.devices.start()
        self.bridge.activate()
        self._wall0, self._sim0 = time.monotonic(), self.world.t_s
        self._win_wall: float | None = (
            None  # the RTF window starts after the first tick (its lazy loads)
        )
        self._win_sim = self.world.t_s

    def tick(self) -> None:
        """Step the world to the sim time that is due now at the real-time factor (0: a batch of
        steps, as fast as possible); behind by more than ``max_step_lag_s``, run slower instead
        of catching up (physics is never skipped)."""
        dt, rtf = self.world.cfg.physics_dt_s, self.target_rtf
        now = time.monotonic()
        if rtf <= 0:
            steps = 10
        else:
            due_s = self._sim0 + (now - self._wall0) * rtf
            if due_s - self.world.t_s > self.cfg.max_step_lag_s * rtf:
                self._wall0, self._sim0 = now - dt / rtf, self.world.t_s
                self.node.stats.loop_overruns += 1
                due_s = self.world.t_s + dt
            steps = int((due_s - self.world.t_s) / dt + 0.5)
        for _ in range(steps):
            self.step_once()
        if self._win_wall is None:
            self._win_wall, self._win_sim = time.monotonic(), self.world.t_s
        elif now - self._win_wall >= 1.0:
            self.rtf = (self.world.t_s - self._win_sim) / (now - self._win_wall)
            self._win_wall, self._win_sim = now, self.world.t_s
        if self.checkpoint_file is not None and now >= self._next_checkpoint:
            self._next_checkpoint = now + checkpoint.PERIOD_S
            with self.lock:
                checkpoint.save(self.world, self.checkpoint_file)

    def close(self) -> None:
        self.bridge.close()
        self.devices.close()
