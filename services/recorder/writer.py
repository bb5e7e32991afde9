"""The recorder's two halves: a bounded queue that zenoh's callback feeds without ever blocking
(a full queue drops the sample and counts it, per key, exactly), and a writer that drains it
into rotating MCAP files, flushing a chunk at least every ``flush_interval_s``.

Every sample received ends up either written (in a chunk that reached the file) or dropped and
counted by key: by the queue when it is full, by the writer when the disk fails it (an open,
write, flush, rotate or close error: the chunk in progress is lost and counted, the file cut
back to its last complete chunk) or when the device has less than ``min_free_mb`` free. While
it cannot write, the writer keeps draining the queue (counting) and tries again every
``RETRY_S``; it never stops. Retention deletes the oldest closed files beyond ``keep_total_mb``
or ``keep_days``. The counters go into each file as it is written (``stats_period_s``).
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from pathlib import Path

from services.recorder.config import RecorderConfig
from services.recorder.core import (
    Recording,
    RotationPolicy,
    classify,
    file_name,
    retention_victims,
    start_of,
)
from shared.mcaplog import RECORDER_METADATA, McapLogWriter

log = logging.getLogger("liftnav.recorder")

RETRY_S = 1.0  # after a failure, the next try to open a file
RETENTION_PERIOD_S = 10.0
_LOG_EVERY_S = 10.0  # a failure that goes on is logged again this often


class SampleQueue:
    """Bounded by count and bytes; ``offer`` never blocks. Drops are counted per key."""

    def __init__(self, max_msgs: int, max_bytes: int) -> None:
        self.max_msgs = max_msgs
        self.max_bytes = max_bytes
        self._q: deque[tuple[str, bytes, int]] = deque()
        self._bytes = 0
        self._lock = threading.Lock()
        self.ready = threading.Event()
        self.received: Counter[str] = Counter()
        self.dropped: Counter[str] = Counter()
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

    def counts(self) -> tuple[Counter[str], Counter[str]]:
        """(received, dropped) per key, copied under the lock (the callback thread adds keys)."""
        with self._lock:
            return Counter(self.received), Counter(self.dropped)

    def __len__(self) -> int:
        return len(self._q)

    def total_dropped(self) -> int:
        with self._lock:
            return sum(self.dropped.values())


def free_bytes(folder: Path) -> int:
    """Free space for an unprivileged writer on the device holding ``folder`` (or its parent)."""
    for p in (folder, *folder.parents):
        if p.exists():
            return shutil.disk_usage(p).free
    return 0


class RecorderWriter:
    """Owns the current MCAP file; ``run(stop)`` drains ``queue`` until stop is set and the queue is
    empty. ``wall_ns`` names and ages files, ``mono`` paces flushes, ``free`` measures the device:
    tests pass fakes for all three."""

    def __init__(
        self,
        cfg: RecorderConfig,
        queue: SampleQueue,
        wall_ns: Callable[[], int] = time.time_ns,
        mono: Callable[[], float] = time.monotonic,
        free: Callable[[Path], int] = free_bytes,
    ) -> None:
        self.cfg = cfg
        self.queue = queue
        self.wall_ns, self.mono, self.free = wall_ns, mono, free
        self.policy = RotationPolicy(
            int(cfg.rotate_size_mb * 1e6), int(cfg.rotate_duration_s * 1e9)
        )
        self.out_dir = Path(cfg.output_dir)
        self.files: list[Path] = []
        self.deleted: list[str] = []
        self.written: Counter[str] = Counter()
        self.dropped: Counter[str] = Counter()  # lost by the writer (disk errors, low space)
        self.undecodable: Counter[str] = Counter()
        self.bad_values: Counter[str] = Counter()
        self.write_errors = 0
        self.failing = ""  # why nothing reaches the disk right now ("" while recording)
        self.on_undecodable: Callable[[str, str], None] | None = None
        self._writer: McapLogWriter | None = None
        self._opened_ns = 0
        self._seq = 0
        self._retry_at = 0.0
        self._next_flush = self._next_stats = self._next_retention = 0.0
        self._last_log = -1e9
        self.snapshot: dict = self._snapshot()

    # -- the loop ---------------------------------------------------------------------------------
    def run(self, stop: threading.Event) -> None:
        while True:
            try:
                self.step()
            except Exception:  # noqa: BLE001 - the writer must outlive any bug: count, say so, go on
                self.write_errors += 1
                log.exception("recorder writer: unexpected error (counted; writing goes on)")
            if stop.is_set() and not len(self.queue):
                break
        self.close()

    def step(self) -> None:
        """Wait a little for samples, write them, then flush / rotate / retain when due."""
        self.queue.ready.wait(min(0.05, self.cfg.flush_interval_s))
        batch = self.queue.take()
        if batch:
            self.write_batch(batch)
        self.tick()

    def write_batch(self, batch: list[tuple[str, bytes, int]]) -> None:
        w = self._writer or self._open()
        for key, payload, recv_ns in batch:
            if w is None:
                self.dropped[key] += 1
                continue
            c = classify(payload, key)
            if c.error:
                (self.bad_values if c.tag else self.undecodable)[key] += 1
                if self.on_undecodable is not None:
                    self.on_undecodable(key, c.error)
            try:
                self.written.update(w.write(key, payload, recv_ns, c.stamp_ns, c.tag))
            except OSError as exc:
                self._fail("write", exc)
                w = None
        self.snapshot = self._snapshot()

    def tick(self, force: bool = False) -> None:
        """Flush when due (then rotate, or stop on low space), write the counters, apply
        retention."""
        now = self.mono()
        w = self._writer
        if w is not None and (force or now >= self._next_flush):
            self._next_flush = now + self.cfg.flush_interval_s
            try:
                self.written.update(w.flush())
                if force or now >= self._next_stats:
                    self._next_stats = now + self.cfg.stats_period_s
                    w.add_metadata(RECORDER_METADATA, self.counters())
            except OSError as exc:
                self._fail("flush", exc)
            else:
                if self.policy.due(w.size_bytes, self._opened_ns, self.wall_ns()):
                    self._close_file()
                elif self._low_space():
                    self._close_file()
                    self._retry_at = now + RETRY_S
        elif w is None and self.failing and now >= self._retry_at:
            self._open()  # try again, with or without traffic: Health says when it works
        if now >= self._next_retention:
            self._next_retention = now + RETENTION_PERIOD_S
            self._retain()
        self.snapshot = self._snapshot()

    def close(self) -> None:
        """Write what is pending and close the file (with the final counters)."""
        self._close_file()
        self.snapshot = self._snapshot()

    # -- files ------------------------------------------------------------------------------------
    def _open(self) -> McapLogWriter | None:
        now = self.mono()
        if now < self._retry_at:
            return None
        if self._low_space():
            self._retry_at = now + RETRY_S
            return None
        self._retain()
        start_ns = self.wall_ns()
        for _ in range(100):  # a name taken by an earlier run in the same second: the next one
            self._seq += 1
            path = self.out_dir / file_name(self.cfg.prefix, start_ns, self._seq)
            try:
                self._writer = McapLogWriter(
                    path,
                    chunk_size=self.cfg.chunk_size_bytes,
                    compression=self.cfg.compression,
                    fsync=self.cfg.fsync,
                    exclusive=True,
                )
                break
            except FileExistsError:
                continue
            except OSError as exc:
                self._fail("open", exc, path)
                return None
        else:
            self._fail("open", FileExistsError(f"no free file name under {self.out_dir}"))
            return None
        self._opened_ns = start_ns
        self._next_stats = now  # the counters go in right away: a file always holds some
        self.files.append(path)
        log.info(
            "recording to %s%s", path, f" (resumed after: {self.failing})" if self.failing else ""
        )
        self.failing = ""
        return self._writer

    def _close_file(self) -> None:
        w = self._writer
        if w is None:
            return
        try:
            self.written.update(w.flush())
            w.add_metadata(RECORDER_METADATA, self.counters())
            w.close()
        except OSError as exc:
            self._fail("close", exc)
            return
        self._writer = None

    def _fail(self, what: str, exc: OSError, path: Path | None = None) -> None:
        """A disk error: the chunk in progress is lost (counted), the file cut back and closed."""
        self.write_errors += 1
        w, self._writer = self._writer, None
        where = path or (w.path if w is not None else self.out_dir)
        if w is not None:
            self.dropped.update(w.abandon())
        self.failing = f"cannot {what} {where}: {exc.strerror or exc}"
        self._retry_at = self.mono() + RETRY_S
        self._log_failure()

    def _low_space(self) -> bool:
        need = self.cfg.min_free_mb * 1e6
        if not need:
            return False
        free = self.free(self.out_dir)
        if free >= need:
            return False
        self.failing = (
            f"only {free / 1e6:.1f} MB free on the device of {self.out_dir}, below min_free_mb "
            f"{self.cfg.min_free_mb:g}: not writing until there is room"
        )
        self._log_failure()
        return True

    def _log_failure(self) -> None:
        now = self.mono()
        if now - self._last_log >= _LOG_EVERY_S:
            self._last_log = now
            log.error(
                "recorder: %s (%d samples dropped by the writer so far)",
                self.failing,
                sum(self.dropped.values()),
            )

    def _retain(self) -> None:
        """Delete the oldest closed recordings beyond keep_total_mb / keep_days."""
        if not (self.cfg.keep_total_mb or self.cfg.keep_days):
            return
        current = self._writer.path.name if self._writer is not None else ""
        found = []
        try:
            entries = list(os.scandir(self.out_dir))
        except OSError:
            return  # no folder yet (or none to be made): nothing to retain
        for e in entries:
            start = start_of(e.name, self.cfg.prefix)
            if start is None or e.name == current:
                continue
            try:
                found.append(Recording(e.name, e.stat().st_size, start))
            except OSError:
                continue
        reserve = (
            self.policy.max_bytes + 2 * self.cfg.chunk_size_bytes + (1 << 20)
        )  # the file being written
        for f in retention_victims(
            found,
            self.wall_ns(),
            int(self.cfg.keep_total_mb * 1e6),
            int(self.cfg.keep_days * 86400e9),
            reserve,
        ):
            try:
                os.unlink(self.out_dir / f.name)
                self.deleted.append(f.name)
                log.info("retention: deleted %s (%.1f MB)", f.name, f.size_bytes / 1e6)
            except OSError as exc:
                log.warning("retention: cannot delete %s: %s", f.name, exc)

    # -- counters ---------------------------------------------------------------------------------
    def counters(self) -> dict[str, str]:
        received, queue_dropped = self.queue.counts()
        dropped = queue_dropped + self.dropped
        return {
            "received": str(sum(received.values())),
            "written": str(sum(self.written.values())),
            "dropped": str(sum(dropped.values())),
            "dropped_queue_full": str(sum(queue_dropped.values())),
            "dropped_disk": str(sum(self.dropped.values())),
            "undecodable": str(sum(self.undecodable.values())),
            "bad_values": str(sum(self.bad_values.values())),
            "write_errors": str(self.write_errors),
            "files": str(len(self.files)),
            "dropped_by_key": json.dumps(dict(dropped)),
            "queue_high_water": str(self.queue.high_water),
        }

    def _snapshot(self) -> dict:
        """What the node reads from another thread: copies, replaced whole (never mutated)."""
        return {
            "written": Counter(self.written),
            "dropped": Counter(self.dropped),
            "failing": self.failing,
            "write_errors": self.write_errors,
            "file": str(self._writer.path) if self._writer else "",
        }

    @property
    def current_file(self) -> Path | None:
        return self._writer.path if self._writer is not None else None
