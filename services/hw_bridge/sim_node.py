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

from services.hw_bridge.config import HwBridgeConfig
from services.hw_bridge.core_world import World
from services.hw_bridge.devices import SimBarometer, SimBase, SimCamera, SimLidar
from services.hw_bridge.node import BridgeNode
from shared import keys
from shared.bus import Bus
from shared.msgs import Clock as ClockMsg
from shared.msgs import ElevatorCall, HelpRequest
from shared.msgs.base import Header

log = logging.getLogger("liftnav.hw_bridge")


class WorldClock:
    def __init__(self, world: World) -> None:
        self.world = world

    def now_ns(self) -> int:
        return self.world.stamp_ns


class SimNode:
    def __init__(self, bus: Bus, world: World, robot: str, cfg: HwBridgeConfig) -> None:
        self.world, self.robot, self.cfg, self.bus = world, robot, cfg, bus
        self.lock = threading.Lock()
        self.clock = WorldClock(world)
        self.bridge = BridgeNode(bus, robot, self.clock, cfg, SimBase(world, robot), SimLidar(world, robot),
                                 SimCamera(world, robot) if cfg.publish_rgbd else None, SimBarometer(world, robot), lock=self.lock)
        node = self.bridge.node
        node.subscribe(keys.hri_request(robot), HelpRequest, self._on_help)
        if world.cfg.elevators.direct_api:
            for eid in world.cars:
                node.subscribe(keys.elevator_call(world.building.name, eid), ElevatorCall, self._on_call)
        self.rtf = 0.0
        self._next_clock = 0
        self._next_truth = 0

    def _on_help(self, key: str, req: HelpRequest) -> None:
        with self.lock:
            ok = self.world.help_request(self.robot, req)
        log.info("help request %r (%s %s): %s", req.request_id, req.action, req.target_floor or req.floor_id,
                 "a person will press the button" if ok else "nobody helps")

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
            now = w.stamp_ns
            self.bridge.poll(now)
            if now >= self._next_clock:
                self._next_clock = now + int(1e9 / self.cfg.clock_rate_hz)
                self.bus.publish(keys.sim_clock(), ClockMsg(header=Header(now, "sim", ""), real_time_factor=self.rtf or self.cfg.real_time_factor or 1.0))
            if self.cfg.publish_truth and now >= self._next_truth:
                self._next_truth = now + int(1e9 / self.cfg.truth_rate_hz)
                self.bus.publish(keys.truth_robot(self.robot), w.truth_robot(self.robot))
                self.bus.publish(keys.truth_people(), w.truth_people())
                for eid in w.cars:
                    self.bus.publish(keys.truth_elevator(eid), w.truth_elevator(eid))
            for line in w.log:
                log.info("%s", line)
            w.log.clear()

    def run(self, stop: threading.Event) -> None:
        """Step until ``stop``, paced at the real-time factor (0: as fast as possible)."""
        self.bridge.start()
        dt = self.world.cfg.physics_dt_s
        rtf = self.cfg.real_time_factor
        wall0, sim0 = time.monotonic(), self.world.t_s
        win_wall, win_sim = wall0, sim0
        while not stop.is_set():
            self.step_once()
            now = time.monotonic()
            if now - win_wall >= 1.0:
                self.rtf = (self.world.t_s - win_sim) / (now - win_wall)
                win_wall, win_sim = now, self.world.t_s
            if rtf <= 0:
                continue
            due = wall0 + (self.world.t_s - sim0) / rtf  # wall time this sim time is due
            if due > now:
                stop.wait(due - now)
            elif now - due > self.cfg.max_step_lag_s:
                wall0, sim0 = now - dt / rtf, self.world.t_s  # behind: run slower instead of catching up
                self.bridge.node.stats.loop_overruns += 1

    def close(self) -> None:
        self.bridge.close()
