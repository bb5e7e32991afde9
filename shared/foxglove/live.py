"""``liftnav view``: a live Foxglove WebSocket server over a running deployment.

Subscribes ``liftnav/**`` and serves the channels of the export (``channels``: every key as json,
the derived foxglove.* channels) through foxglove-sdk's WebSocket server, on loopback unless told
otherwise. Time is the deployment's clock: ``liftnav/sim/clock`` (the simulator, or a log being
replayed) once one arrives, else the wall clock; it stamps every message's log time and is
broadcast to clients (the ``time`` capability). Nothing is built for a channel no client
subscribes to, and a message that feeds neither a watched json channel nor a derived channel is
not even decoded. Zenoh callbacks only append to a bounded queue (a full queue drops the oldest,
counted); one worker drains it every 20 ms. Maps are latched: a client that subscribes to a map
later gets it at once.

A client may publish (``clientPublish``) JSON on ``/<robot>/goal``: it is read by ``goal`` and
sent to the robot's task planner as ``liftnav mission`` sends it; the answer comes back as a
server status and a line on ``/<robot>/log``.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import foxglove
import foxglove.messages as fm
from foxglove.websocket import Capability, StatusLevel

from shared import keys
from shared.building import Building
from shared.bus import Bus
from shared.clock import SimClock
from shared.codec import DecodeError, decode_any
from shared.foxglove.channels import Channels, robot_topic
from shared.foxglove.convert import Converter, Pipeline
from shared.foxglove.derive import timestamp
from shared.foxglove.goal import GoalError, GoalSender, check_floor, parse_goal

log = logging.getLogger("liftnav.view")

QUEUE_SIZE = 4096  # samples waiting for the worker; beyond, the oldest are dropped and counted
POLL_S = 0.02  # the worker drains the queue this often (no wake-up per sample)
TIME_PERIOD_S = 0.1


class DeploymentClock:
    """The sim (or replay) clock once a Clock message arrived, else the wall clock."""

    def __init__(self, bus: Bus) -> None:
        self.sim = SimClock(bus)

    def now_ns(self) -> int:
        return self.sim.now_ns() if self.sim.received.is_set() else time.time_ns()

    def close(self) -> None:
        self.sim.close()


@dataclass
class ViewStats:
    received: int = 0
    dropped: int = 0
    undecodable: int = 0
    goals: list[str] = field(default_factory=list)


class _Listener:
    """foxglove-sdk calls these on its own thread: they only hand work to the view."""

    def __init__(self, view: LiveView) -> None:
        self.view = view
        self.client_topics: dict[tuple[int, int], str] = {}

    def on_subscribe(self, client, channel) -> None:
        self.view.work.put(("resend", channel.topic, b""))

    def on_unsubscribe(self, client, channel) -> None:
        return None

    def on_client_advertise(self, client, channel) -> None:
        self.client_topics[(client.id, channel.id)] = channel.topic

    def on_client_unadvertise(self, client, client_channel_id: int) -> None:
        self.client_topics.pop((client.id, client_channel_id), None)

    def on_message_data(self, client, client_channel_id: int, data: bytes) -> None:
        topic = self.client_topics.get((client.id, client_channel_id), "")
        if topic.endswith("/goal"):
            self.view.goals.put((topic, bytes(data)))


class LiveView:
    """The server, the bus subscription, the conversion worker and the goal worker."""

    def __init__(
        self,
        bus: Bus,
        *,
        building: Building | None = None,
        host: str = "127.0.0.1",
        port: int = 8765,
        send_goal: GoalSender | None = None,
        clock=None,
    ) -> None:
        self.bus = bus
        self.building = building
        self.clock = clock or DeploymentClock(bus)
        self.context = foxglove.Context()
        self.channels = Channels(self.context)
        self.converter = Converter(self.channels, building)
        self.pipeline = Pipeline(self.channels, self.converter)
        self.samples: deque = deque(maxlen=QUEUE_SIZE)
        self.work: queue.Queue = queue.Queue()  # resends and the start's maps
        self._key_types: dict[str, type] = {}
        self.goals: queue.Queue = queue.Queue(16)
        self.send_goal = send_goal
        self.stats = ViewStats()
        self._stop = threading.Event()
        caps = [Capability.Time] + ([Capability.ClientPublish] if send_goal else [])
        self.server = foxglove.start_server(
            name="liftnav",
            host=host,
            port=port,
            capabilities=caps,
            server_listener=_Listener(self),
            supported_encodings=["json"],
            context=self.context,
        )
        self._threads = [
            threading.Thread(target=f, name=n, daemon=True)
            for f, n in (
                (self._convert_loop, "view-convert"),
                (self._goal_loop, "view-goals"),
                (self._time_loop, "view-time"),
            )
        ]
        self._sub = None

    @property
    def port(self) -> int:
        return self.server.port

    def start(self) -> LiveView:
        for t in self._threads:
            t.start()
        self.work.put(("maps", "", b""))
        self._sub = self.bus.subscribe(keys.all_keys(), self._on_sample)
        for key, payload in self.bus.query(keys.robot_map_all(), timeout_s=2.0):  # latched maps
            self._on_sample(key, payload)
        return self

    def _on_sample(self, key: str, payload: bytes) -> None:
        if len(self.samples) == QUEUE_SIZE:
            self.stats.dropped += 1
        self.samples.append((key, payload))

    def _convert_loop(self) -> None:
        while not self._stop.wait(POLL_S):
            while True:
                try:
                    what, key, _ = self.work.get_nowait()
                except queue.Empty:
                    break
                if what == "resend":
                    self.converter.resend_latched(key, self.clock.now_ns())
                elif what == "maps":
                    self.converter.building_maps(self.clock.now_ns())
            while self.samples:
                key, payload = self.samples.popleft()
                self._convert(key, payload, self.clock.now_ns())

    def _convert(self, key: str, payload: bytes, now: int) -> None:
        self.stats.received += 1
        typ = self._key_types.get(key)
        if typ is not None and not self.converter.uses(typ) and not self._json_wanted(key, typ):
            return  # a key's type does not change: nobody needs this one
        try:
            msg = decode_any(payload, key)
        except DecodeError:
            self.stats.undecodable += 1
            return
        self._key_types[key] = type(msg)
        self.pipeline.feed_msg(key, msg, now)

    def _json_wanted(self, key: str, typ: type) -> bool:
        return self.channels.wanted_json(key, typ.__struct_config__.tag)

    def _time_loop(self) -> None:
        while not self._stop.wait(TIME_PERIOD_S):
            self.server.broadcast_time(self.clock.now_ns())

    def _goal_loop(self) -> None:
        while not self._stop.is_set():
            try:
                topic, data = self.goals.get(timeout=0.2)
            except queue.Empty:
                continue
            self._goal(topic.strip("/").split("/")[0], data)

    def _goal(self, robot: str, data: bytes) -> None:
        """Read, check and send one goal; tell the clients what became of it."""
        try:
            target = parse_goal(data)
            if self.building is not None:
                check_floor(target, self.building.floors)
            floor, location, pose = target
            what = (
                f"{floor}:{location}"
                if location
                else f"{floor}:{pose.x:.2f},{pose.y:.2f},{pose.yaw:.2f}"
            )
            keys.validate_id("robot", robot)
            accepted, reason = (
                self.send_goal(robot, floor, location, pose)
                if self.send_goal
                else (False, "no sender")
            )
        except (GoalError, keys.InvalidId) as exc:
            accepted, reason, what = False, str(exc), "goal"
        text = f"goal {what} for {robot}: " + ("accepted" if accepted else f"rejected: {reason}")
        self.stats.goals.append(text)
        log.info("%s", text)
        self.server.publish_status(text, StatusLevel.Info if accepted else StatusLevel.Error)
        level = fm.LogLevel.Info if accepted else fm.LogLevel.Error
        line = fm.Log(
            timestamp=timestamp(self.clock.now_ns()), level=level, message=text, name="liftnav view"
        )
        self.channels.log(robot_topic(robot, "log"), line, self.clock.now_ns())

    def close(self) -> None:
        self._stop.set()
        if self._sub is not None:
            self._sub.close()
        for t in self._threads:
            t.join(timeout=2.0)
        self.server.stop()
        if isinstance(self.clock, DeploymentClock):
            self.clock.close()

    def __enter__(self) -> LiveView:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.close()
