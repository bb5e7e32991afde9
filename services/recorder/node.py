"""Recorder node: subscribes ``cfg.key_expr`` (default ``liftnav/**``) raw, hands every sample to
the bounded queue (the zenoh callback only timestamps and enqueues), and lets a writer thread put
it in MCAP. Health carries per-key received / written counts, drops (queue full and disk, per
key) and undecodable payloads; status "error" while nothing reaches the disk (and why),
"degraded" once anything was dropped.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from services.recorder.config import RecorderConfig
from services.recorder.spec import SPEC
from services.recorder.writer import RecorderWriter, SampleQueue
from shared.bus import Bus
from shared.clock import Clock
from shared.node import Node
from shared.service import ServiceContext

log = logging.getLogger("liftnav.recorder")


def build(ctx: ServiceContext) -> RecorderNode:
    return RecorderNode(ctx.bus, ctx.config, ctx.instance, ctx.clock)


class RecorderNode:
    def __init__(
        self,
        bus: Bus,
        cfg: RecorderConfig,
        instance: str,
        clock: Clock | None = None,
        wall_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        self.cfg = cfg
        self.node = Node.for_spec(SPEC, bus, instance, clock)
        self.queue = SampleQueue(cfg.queue_max_msgs, int(cfg.queue_max_mb * 1e6))
        self.writer = RecorderWriter(cfg, self.queue, wall_ns=wall_ns)
        self.writer.on_undecodable = self._undecodable
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self.writer.run, args=(self._stop,), name="recorder-writer", daemon=True
        )
        self._inflight = 0  # callbacks between their start and their offer (close waits for them)
        self._inflight_lock = threading.Lock()

    def _on_sample(self, key: str, payload: bytes) -> None:
        with self._inflight_lock:
            self._inflight += 1
        try:
            self.queue.offer(key, payload, time.time_ns())
        finally:
            with self._inflight_lock:
                self._inflight -= 1

    def _undecodable(self, key: str, reason: str) -> None:
        # Counted as a decode error in Health (rate-limited log); the payload is still recorded.
        self.node.stats.decode_error(key, ValueError(f"recorded raw, undecodable: {reason}"))

    def activate(self) -> None:
        self._thread.start()
        self.node.subscribe_raw(self.cfg.key_expr, self._on_sample)
        self.node.activate()

    def tick(self) -> None:
        """Copy the counters into Health and publish it when due."""
        st = self.node.stats
        snap = self.writer.snapshot
        received, queue_dropped = self.queue.counts()
        st.msgs_in.update(received)
        st.msgs_out.update(snap["written"])
        st.dropped.update(queue_dropped + snap["dropped"])
        n_queue, n_disk = sum(queue_dropped.values()), sum(snap["dropped"].values())
        counts = f"dropped {n_queue} (queue full) + {n_disk} (disk)"
        if snap["failing"]:
            status, why = "error", snap["failing"]
        elif n_queue or n_disk:
            status, why = (
                "degraded",
                f"samples were dropped; writing to {snap['file'] or 'no file yet'}",
            )
        else:
            status, why = "ok", snap["file"] or "no file yet"
        if status != st.status:
            st.set_status(status, why)  # logs the change once
        st.detail = f"{why}; {counts}" if status != "ok" else why
        self.node.tick()

    def close(self) -> None:
        """Stop subscribing, drain the queue into the file, close it (with the counters)."""
        self.node.close()
        end = time.monotonic() + 2.0
        while (
            self._inflight and time.monotonic() < end
        ):  # a sample being handed over is still counted
            time.sleep(0.001)
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        c = self.writer.counters()
        log.info("stopped: %s", ", ".join(f"{k} {v}" for k, v in c.items()))
