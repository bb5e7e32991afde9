"""A small client of Foxglove's WebSocket protocol (subprotocol ``foxglove.websocket.v1``), over
the ``websockets`` package: what ``liftnav bench view`` and the tests use to watch the live view as
the Foxglove app does.

Server -> client: text frames are JSON with an ``op`` (``serverInfo``, ``advertise``,
``unadvertise``, ``status``); binary frames start with an opcode byte: 1 message data
(uint32 subscription id, uint64 log time ns, payload), 2 time (uint64 ns). Client -> server:
``subscribe`` / ``unsubscribe`` / ``advertise`` JSON, binary 1 client message data (uint32 client
channel id, payload). Integers are little-endian.
"""

from __future__ import annotations

import asyncio
import json
import struct
import time
from collections import defaultdict
from dataclasses import dataclass, field

import websockets

SUBPROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk's server speaks (the ws-protocol v1 messages)
OP_MESSAGE_DATA = 1
OP_TIME = 2
CLIENT_OP_MESSAGE_DATA = 1


@dataclass
class Received:
    """What a client saw: advertised channels, messages per topic, server time, statuses."""

    server_info: dict = field(default_factory=dict)
    channels: dict[int, dict] = field(default_factory=dict)  # channel id -> advertisement
    counts: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    last: dict[str, bytes] = field(default_factory=dict)
    log_times: dict[str, list[int]] = field(default_factory=lambda: defaultdict(list))
    times: list[int] = field(default_factory=list)
    statuses: list[dict] = field(default_factory=list)

    def topic_channels(self) -> dict[str, dict]:
        return {c["topic"]: c for c in self.channels.values()}


class FoxgloveClient:
    def __init__(self, url: str) -> None:
        self.url = url
        self.ws = None
        self.got = Received()
        self._subs: dict[int, str] = {}  # subscription id -> topic
        self._next_sub = 1
        self._next_chan = 1

    async def __aenter__(self) -> FoxgloveClient:
        self.ws = await websockets.connect(self.url, subprotocols=[SUBPROTOCOL], max_size=None)
        return self

    async def __aexit__(self, *exc) -> None:
        await self.ws.close()

    async def pump(self, seconds: float, until=None) -> None:
        """Read frames for ``seconds`` (or until ``until(received)`` holds)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (until and until(self.got)):
            try:
                frame = await asyncio.wait_for(
                    self.ws.recv(), timeout=max(0.01, end - time.monotonic())
                )
            except TimeoutError:
                break
            self._handle(frame)

    def _handle(self, frame: str | bytes) -> None:
        if isinstance(frame, str):
            msg = json.loads(frame)
            op = msg.get("op")
            if op == "serverInfo":
                self.got.server_info = msg
            elif op == "advertise":
                for ch in msg["channels"]:
                    self.got.channels[ch["id"]] = ch
            elif op == "unadvertise":
                for cid in msg["channelIds"]:
                    self.got.channels.pop(cid, None)
            elif op == "status":
                self.got.statuses.append(msg)
            return
        if frame[0] == OP_MESSAGE_DATA:
            sub, t = struct.unpack_from("<IQ", frame, 1)
            topic = self._subs.get(sub, "?")
            self.got.counts[topic] += 1
            self.got.last[topic] = bytes(frame[13:])
            self.got.log_times[topic].append(t)
        elif frame[0] == OP_TIME:
            self.got.times.append(struct.unpack_from("<Q", frame, 1)[0])

    async def subscribe(self, topics: list[str] | None = None) -> list[str]:
        """Subscribe to these topics (all advertised ones when None); returns the new ones."""
        subs = []
        for cid, ch in self.got.channels.items():
            if (topics is None or ch["topic"] in topics) and ch["topic"] not in self._subs.values():
                sid = self._next_sub
                self._next_sub += 1
                self._subs[sid] = ch["topic"]
                subs.append({"id": sid, "channelId": cid})
        if subs:
            await self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        return [self._subs[s["id"]] for s in subs]

    async def advertise(
        self, topic: str, schema_name: str = "liftnav.Goal", encoding: str = "json"
    ) -> int:
        cid = self._next_chan
        self._next_chan += 1
        await self.ws.send(
            json.dumps(
                {
                    "op": "advertise",
                    "channels": [
                        {"id": cid, "topic": topic, "encoding": encoding, "schemaName": schema_name}
                    ],
                }
            )
        )
        return cid

    async def publish(self, channel_id: int, payload: bytes) -> None:
        await self.ws.send(struct.pack("<BI", CLIENT_OP_MESSAGE_DATA, channel_id) + payload)
