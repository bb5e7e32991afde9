"""Recorder parameters (``deploy/params/recorder.yaml``), validated on load."""

from __future__ import annotations

from dataclasses import dataclass

from shared import keys
from shared.config import need as _need


@dataclass(frozen=True)
class RecorderConfig:
    output_dir: str = "runs/recordings"  # rotated files <prefix>_<utc time>_<seq>.mcap go here
    prefix: str = "liftnav"
    key_expr: str = keys.ALL  # what to record
    compression: str = "lz4"  # lz4 (fast), zstd (small) or none
    chunk_size_bytes: int = 256 * 1024  # a chunk is written once this full ...
    flush_interval_s: float = 0.25  # ... or this old: a SIGKILL loses at most this much
    rotate_size_mb: float = 512.0  # start a new file past this size
    rotate_duration_s: float = 600.0  # ... or this age
    queue_max_msgs: int = (
        200_000  # bound of the callback -> writer queue; beyond it samples are dropped and counted
    )
    queue_max_mb: float = 512.0  # the same bound in payload bytes
    min_free_mb: float = (
        256.0  # below this much free space on the output device, stop writing (drops counted)
    )
    keep_total_mb: float = (
        20_480.0  # delete the oldest files to keep the folder under this (0: no cap)
    )
    keep_days: float = 30.0  # delete files started longer ago than this (0: keep them)
    fsync: bool = False  # fsync every chunk (survives a power cut, costs a disk sync per chunk)
    stats_period_s: float = (
        5.0  # the recorder's counters go into the file this often (and on close)
    )

    def __post_init__(self) -> None:
        def need(ok: bool, name: str, fix: str) -> None:
            _need(ok, "recorder", name, getattr(self, name), fix)

        need(bool(self.output_dir), "output_dir", "give a folder")
        need(self.compression in ("lz4", "zstd", "none"), "compression", "use lz4, zstd or none")
        need(self.chunk_size_bytes >= 1024, "chunk_size_bytes", "use at least 1024")
        need(0.01 <= self.flush_interval_s <= 60, "flush_interval_s", "use 0.01 .. 60 s")
        need(self.rotate_size_mb > 0, "rotate_size_mb", "use a positive size in MB")
        need(self.rotate_duration_s > 0, "rotate_duration_s", "use a positive duration in s")
        need(self.queue_max_msgs >= 1, "queue_max_msgs", "use a positive count")
        need(self.queue_max_mb > 0, "queue_max_mb", "use a positive size in MB")
        need(self.key_expr.startswith(keys.ROOT), "key_expr", f"record under {keys.ROOT}/")
        need(self.min_free_mb >= 0, "min_free_mb", "use 0 or more MB")
        need(
            self.keep_total_mb == 0 or self.keep_total_mb >= 2 * self.rotate_size_mb,
            "keep_total_mb",
            f"use 0 (no cap) or at least twice rotate_size_mb ({2 * self.rotate_size_mb:g})",
        )
        need(self.keep_days >= 0, "keep_days", "use 0 (keep) or a positive number of days")
        need(0.1 <= self.stats_period_s <= 3600, "stats_period_s", "use 0.1 .. 3600 s")
