"""Recorder node: subscribes ``cfg.key_expr`` (default ``liftnav/**``) raw, hands every sample to
the bounded queue (the zenoh callback only timestamps and enqueues), and lets a writer thread put
it in MCAP. Health carries per-key received / written counts, drops and undecodable payloads.
"""

from __future__ import annotations

import logging
import threading
import time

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
    def __init__(self, bus: Bus, cfg: RecorderConfig, instance: str, clock: Clock | None = None) -> None:
        self.cfg = cfg
        self.node = Node.for_spec(SPEC, bus, instance, clock)
        self.queue = SampleQueue(cfg.queue_max_msgs, int(cfg.queue_max_mb * 1e6))
        self.writer = RecorderWriter(cfg, self.queue)
        self.writer.on_undecodable = self._undecodable
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self.writer.run, args=(self._stop,), name="recorder-writer", daemon=True)

    def _on_sample(self, key: str, payload: bytes) -> None:
        self.queue.offer(key, payload, time.time_ns())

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
        st.msgs_in.update(self.queue.received)
        st.msgs_out.update(self.writer.written)
        st.dropped.update(self.queue.dropped)
        dropped = self.queue.total_dropped()
        if self.writer.write_errors:
            st.set_status("error", f"{self.writer.write_errors} write errors on {self.writer.current_file}")
        elif dropped:
            st.set_status("degraded", f"{dropped} samples dropped (queue full)")
        else:
            st.set_status("ok", f"{self.writer.current_file or 'no file yet'}")
        self.node.tick()

    def close(self) -> None:
        """Stop subscribing, drain the queue into the file, close it (with the counters)."""
        self.node.close()
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        c = self.writer.counters()
        log.info("stopped: %s", ", ".join(f"{k} {v}" for k, v in c.items()))
