"""The recorder's two halves: a bounded queue that zenoh's callback feeds without ever blocking
(a full queue drops the sample and counts it, per key, exactly), and a writer thread that drains
it into rotating MCAP files, flushing a chunk at least every ``flush_interval_s``.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import defaultdict, deque
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path

from services.recorder.config import RecorderConfig
from services.recorder.core import RotationPolicy, classify
from shared.mcaplog import RECORDER_METADATA, McapLogWriter

log = logging.getLogger("liftnav.recorder")


class SampleQueue:
    """Bounded by count and bytes; ``offer`` never blocks. Drops are counted per key."""

    def __init__(self, max_msgs: int, max_bytes: int) -> None:
        self.max_msgs = max_msgs
        self.max_bytes = max_bytes
        self._q: deque[tuple[str, bytes, int]] = deque()
        self._bytes = 0
        self._lock = threading.Lock()
        self.ready = threading.Event()
        self.received: dict[str, int] = defaultdict(int)
        self.dropped: dict[str, int] = defaultdict(int)
        self.high_water = 0

    def offer(self, key: str, payload: bytes, recv_ns: int) -> bool:
        n = len(payload)
        with self._lock:
            self.received[key] += 1
            if len(self._q) >= self.max_msgs or self._bytes + n > self.max_bytes:
                self.dropped[key] += 1
                return False
            self._q.append((key, payload, recv_ns))
            self._bytes += n
            self.high_water = max(self.high_water, len(self._q))
        self.ready.set()
        return True

    def take(self, max_items: int = 4096) -> list[tuple[str, bytes, int]]:
        with self._lock:
            k = min(max_items, len(self._q))
            out = [self._q.popleft() for _ in range(k)]
            self._bytes -= sum(len(p) for _, p, _ in out)
            if not self._q:
                self.ready.clear()
        return out

    def __len__(self) -> int:
        return len(self._q)

    def total_dropped(self) -> int:
        with self._lock:
            return sum(self.dropped.values())


class RecorderWriter:
    """Owns the current MCAP file; ``run(stop)`` drains ``queue`` until stop is set and the queue is empty."""

    def __init__(self, cfg: RecorderConfig, queue: SampleQueue, wall_ns: Callable[[], int] = time.time_ns) -> None:
        self.cfg = cfg
        self.queue = queue
        self.wall_ns = wall_ns
        self.policy = RotationPolicy(int(cfg.rotate_size_mb * 1e6), int(cfg.rotate_duration_s * 1e9))
        self.out_dir = Path(cfg.output_dir)
        self.files: list[Path] = []
        self.written: dict[str, int] = defaultdict(int)
        self.undecodable: dict[str, int] = defaultdict(int)
        self.write_errors = 0
        self._writer: McapLogWriter | None = None
        self._opened_ns = 0
        self._seq = 0
        self._last_flush = time.monotonic()
        self.on_undecodable: Callable[[str, str], None] | None = None

    # -- files ------------------------------------------------------------------------------------
    def _open(self) -> McapLogWriter:
        self._seq += 1
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
        path = self.out_dir / f"{self.cfg.prefix}_{stamp}_{self._seq:04d}.mcap"
        self._writer = McapLogWriter(path, chunk_size=self.cfg.chunk_size_bytes, compression=self.cfg.compression)
        self._opened_ns = self.wall_ns()
        self.files.append(path)
        log.info("recording to %s", path)
        return self._writer

    def _close_file(self) -> None:
        if self._writer is not None:
            self._writer.add_metadata(RECORDER_METADATA, self.counters())
            self._writer.close()
            self._writer = None

    def counters(self) -> dict[str, str]:
        received = sum(self.queue.received.values())
        return {
            "received": str(received),
            "written": str(sum(self.written.values())),
            "dropped": str(self.queue.total_dropped()),
            "undecodable": str(sum(self.undecodable.values())),
            "files": str(len(self.files)),
            "dropped_by_key": json.dumps(dict(self.queue.dropped)),
            "queue_high_water": str(self.queue.high_water),
        }

    @property
    def current_file(self) -> Path | None:
        return self._writer.path if self._writer is not None else None

    # -- the loop ---------------------------------------------------------------------------------
    def write_batch(self, batch: list[tuple[str, bytes, int]]) -> None:
        w = self._writer or self._open()
        for key, payload, recv_ns in batch:
            c = classify(payload, key)
            if not c.tag:
                self.undecodable[key] += 1
                if self.on_undecodable is not None:
                    self.on_undecodable(key, c.error)
            w.write(key, payload, recv_ns, c.stamp_ns, c.tag)
            self.written[key] += 1

    def maybe_flush_and_rotate(self, force: bool = False) -> None:
        w = self._writer
        if w is None:
            return
        now = time.monotonic()
        if force or now - self._last_flush >= self.cfg.flush_interval_s:
            w.flush()
            self._last_flush = now
            if self.policy.due(w.size_bytes, self._opened_ns, self.wall_ns()):
                self._close_file()

    def run(self, stop: threading.Event) -> None:
        try:
            while True:
                self.queue.ready.wait(min(0.05, self.cfg.flush_interval_s))
                batch = self.queue.take()
                if batch:
                    try:
                        self.write_batch(batch)
                    except OSError as exc:  # a full disk: count, say so, keep draining
                        self.write_errors += 1
                        log.error("recorder: cannot write %s: %s", self.current_file, exc)
                self.maybe_flush_and_rotate()
                if stop.is_set() and not len(self.queue):
                    break
        finally:
            self._close_file()
