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
    queue_max_msgs: int = 200_000  # bound of the callback -> writer queue; beyond it samples are dropped and counted
    queue_max_mb: float = 512.0  # the same bound in payload bytes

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
