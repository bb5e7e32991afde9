"""What ``liftnav log info|cat|diff|export|replay`` do, as functions over ``shared.mcaplog`` reads.

- ``summarize`` : channels, counts, rates, duration (per key).
- ``cat_lines`` : decoded messages as JSON-friendly dicts (``codec.to_builtins``).
- ``diff_logs`` : per-key counts of two logs and the first message that differs.
- ``export``    : one JSON-lines or CSV file per key into a folder.
- ``replay``    : republish with the original inter-message timing (``speed`` x), keys remapped,
  publishing the log's clock on ``liftnav/sim/clock`` unless the log carries its own.
"""

from __future__ import annotations

import csv
import json
import time
from collections import defaultdict
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import msgspec

from shared import keys
from shared.codec import TYPES_BY_NAME, DecodeError, decode, to_builtins
from shared.mcaplog import LogContents, LogMessage, read_log
from shared.msgs import Clock, Header, Message


# ----------------------------------------------------------------------------------------------
@dataclass
class KeyStats:
    key: str
    types: set[str] = field(default_factory=set)
    count: int = 0
    undecodable: int = 0
    bytes: int = 0
    first_ns: int = 0
    last_ns: int = 0

    @property
    def rate_hz(self) -> float:
        span = (self.last_ns - self.first_ns) / 1e9
        return (self.count - 1) / span if self.count > 1 and span > 0 else 0.0


def summarize(paths, keys_: list[str] | None = None, exclude: list[str] | None = None) -> dict:
    """``liftnav log info`` as a dict: files, duration, per-key counts and rates, recorder
    counters."""
    contents = LogContents()
    per: dict[str, KeyStats] = {}
    first = last = 0
    n = 0
    for m in read_log(paths, keys=keys_, exclude=exclude, contents=contents):
        s = per.get(m.key) or per.setdefault(m.key, KeyStats(m.key, first_ns=m.log_time_ns))
        s.count += 1
        s.bytes += len(m.data)
        s.last_ns = m.log_time_ns
        if m.tag:
            s.types.add(m.tag)
        else:
            s.undecodable += 1
        first = min(first, m.log_time_ns) if first else m.log_time_ns
        last = max(last, m.log_time_ns)
        n += 1
    duration_s = (last - first) / 1e9 if n else 0.0
    return {
        "files": contents.files,
        "truncated_files": contents.truncated,
        "corrupt": contents.corrupt,
        "unreadable_messages": contents.unreadable,
        "messages": n,
        "start_ns": first,
        "end_ns": last,
        "duration_s": duration_s,
        "channels": [
            {
                "key": s.key,
                "type": ",".join(sorted(s.types)) or "?",
                "count": s.count,
                "undecodable": s.undecodable,
                "rate_hz": round(s.rate_hz, 3),
                "bytes": s.bytes,
            }
            for s in sorted(per.values(), key=lambda s: s.key)
        ],
        "recorder": _last_per_file(contents),
    }


def _last_per_file(contents: LogContents) -> list[dict[str, str]]:
    """The recorder's counters as each file last had them (it writes them as it goes)."""
    last: dict[str, dict[str, str]] = {}
    for file, name, md in contents.metadata_by_file:
        if name == "liftnav.recorder":
            last[file] = md
    return list(last.values())


def format_summary(info: dict) -> str:
    lines = [
        f"files:     {len(info['files'])}"
        + (
            f"  (truncated: {', '.join(info['truncated_files'])})"
            if info["truncated_files"]
            else ""
        ),
        f"messages:  {info['messages']}",
        f"duration:  {info['duration_s']:.3f} s",
        "",
    ]
    if info["corrupt"]:
        lines[2:2] = [
            f"unreadable: {info['unreadable_messages']} messages in {len(info['corrupt'])} skipped "
            f"part(s): {'; '.join(info['corrupt'][:3])}"
        ]
    w = max([len(c["key"]) for c in info["channels"]] + [3])
    tw = max([len(c["type"]) for c in info["channels"]] + [4])
    lines.append(f"{'key':<{w}}  {'type':<{tw}} {'count':>8} {'rate_hz':>9} {'bad':>5} {'MB':>8}")
    for c in info["channels"]:
        lines.append(
            f"{c['key']:<{w}}  {c['type']:<{tw}} {c['count']:>8} {c['rate_hz']:>9.2f} "
            f"{c['undecodable']:>5} {c['bytes'] / 1e6:>8.3f}"
        )
    for md in info["recorder"]:
        lines.append("recorder: " + ", ".join(f"{k} {v}" for k, v in md.items()))
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
def decode_logged(m: LogMessage) -> Message | None:
    """The message of a log record, or None when it was recorded as undecodable. Values are shown
    as recorded, even those a service would reject (a NaN angle is what one looks for in a log)."""
    typ = TYPES_BY_NAME.get(m.tag.split("/")[0]) if m.tag else None
    if typ is None:
        return None
    try:
        return decode(m.data, typ, m.key, check_values=False)
    except DecodeError:
        return None


def cat_line(m: LogMessage) -> dict:
    msg = decode_logged(m)
    out = {
        "key": m.key,
        "log_time_ns": m.log_time_ns,
        "publish_time_ns": m.publish_time_ns,
        "type": m.tag or None,
    }
    if msg is None:
        out["undecodable_bytes"] = len(m.data)
    else:
        out["msg"] = to_builtins(msg)
    return out


def cat_lines(
    paths,
    keys_: list[str] | None = None,
    exclude: list[str] | None = None,
    contents: LogContents | None = None,
) -> Iterable[dict]:
    for m in read_log(paths, keys=keys_, exclude=exclude, contents=contents):
        yield cat_line(m)


# ----------------------------------------------------------------------------------------------
def _comparable(m: LogMessage, ignore_header: bool) -> object:
    msg = decode_logged(m)
    if msg is None:
        return m.data
    return msgspec.structs.replace(msg, header=Header()) if ignore_header else msg


def diff_logs(
    a,
    b,
    keys_: list[str] | None = None,
    exclude: list[str] | None = None,
    ignore_header: bool = False,
) -> dict:
    """Per key: counts in a and b, and the index and content of the first differing message."""
    seqs: list[dict[str, list[LogMessage]]] = []
    for paths in (a, b):
        d: dict[str, list[LogMessage]] = defaultdict(list)
        for m in read_log(paths, keys=keys_, exclude=exclude):
            d[m.key].append(m)
        seqs.append(d)
    out = []
    for key in sorted(set(seqs[0]) | set(seqs[1])):
        la, lb = seqs[0].get(key, []), seqs[1].get(key, [])
        entry: dict = {"key": key, "count_a": len(la), "count_b": len(lb), "first_diff": None}
        for i, (ma, mb) in enumerate(zip(la, lb, strict=False)):
            if _comparable(ma, ignore_header) != _comparable(mb, ignore_header):
                entry["first_diff"] = {"index": i, "a": cat_line(ma), "b": cat_line(mb)}
                break
        else:
            if len(la) != len(lb):
                i = min(len(la), len(lb))
                extra = (la if len(la) > len(lb) else lb)[i]
                entry["first_diff"] = {
                    "index": i,
                    "a" if len(la) > len(lb) else "b": cat_line(extra),
                }
        out.append(entry)
    return {"same": all(e["first_diff"] is None for e in out), "keys": out}


# ----------------------------------------------------------------------------------------------
def _flatten(obj: object, prefix: str = "") -> dict[str, object]:
    if isinstance(obj, dict):
        out: dict[str, object] = {}
        for k, v in obj.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    if isinstance(obj, list):
        return {prefix[:-1]: json.dumps(obj)}
    return {prefix[:-1]: obj}


def key_filename(key: str) -> str:
    return key.replace("/", "__")


def export(
    paths,
    out_dir: str | Path,
    fmt: str = "jsonl",
    keys_: list[str] | None = None,
    exclude: list[str] | None = None,
) -> dict[str, int]:
    """Write one file per key (``liftnav__r1__sensor__scan.jsonl`` or ``.csv``); returns counts
    per key."""
    if fmt not in ("jsonl", "csv"):
        raise ValueError(f"unknown export format {fmt!r}: use jsonl or csv")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, object] = {}
    writers: dict[str, csv.DictWriter] = {}
    counts: dict[str, int] = defaultdict(int)
    try:
        for m in read_log(paths, keys=keys_, exclude=exclude):
            line = cat_line(m)
            f = files.get(m.key)
            if f is None:
                f = files[m.key] = open(out / f"{key_filename(m.key)}.{fmt}", "w", newline="")  # noqa: SIM115
            if fmt == "jsonl":
                f.write(json.dumps(line) + "\n")  # type: ignore[attr-defined]
            else:
                row = {
                    "log_time_ns": m.log_time_ns,
                    "publish_time_ns": m.publish_time_ns,
                    "type": m.tag,
                }
                row.update(
                    _flatten(line.get("msg", {"undecodable_bytes": line.get("undecodable_bytes")}))
                )
                w = writers.get(m.key)
                if w is None:
                    w = writers[m.key] = csv.DictWriter(
                        f, fieldnames=list(row), restval="", extrasaction="ignore"
                    )  # type: ignore[arg-type]
                    w.writeheader()
                w.writerow(row)
            counts[m.key] += 1
    finally:
        for f in files.values():
            f.close()  # type: ignore[attr-defined]
    return dict(counts)


# ----------------------------------------------------------------------------------------------
@dataclass
class ReplayStats:
    published: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    clock_msgs: int = 0
    late_s_max: float = 0.0  # worst lateness of a publication against its schedule
    duration_s: float = 0.0


def _wait_until(t: float, now: Callable[[], float]) -> None:
    """Sleep until perf_counter time ``t``; spin the last 1.5 ms for timing within a millisecond."""
    while True:
        left = t - now()
        if left <= 0:
            return
        if left > 0.0015:
            time.sleep(left - 0.001)


def replay(
    messages: Iterable[LogMessage],
    publish: Callable[[str, bytes], None],
    *,
    speed: float = 1.0,
    remaps: list[tuple[str, str]] = (),  # type: ignore[assignment]
    clock: str = "auto",  # auto: publish Clock unless the log has liftnav/sim/clock; on; off
    clock_hz: float = 50.0,
    has_own_clock: bool = False,
    now: Callable[[], float] = time.perf_counter,
    progress: Callable[[int], None] | None = None,
) -> ReplayStats:
    """Republish ``messages`` (in log-time order) with the original spacing divided by ``speed``
    (``speed <= 0``: as fast as possible). While waiting, Clock messages carrying the log's time
    go out on ``liftnav/sim/clock`` at ``clock_hz`` (real_time_factor = speed)."""
    stats = ReplayStats()
    synth_clock = clock == "on" or (clock == "auto" and not has_own_clock)
    clock_period = 1.0 / clock_hz if clock_hz > 0 else 0.0
    t0_log = None
    t0_wall = now()
    next_clock = t0_wall
    rtf = speed if speed > 0 else 0.0

    def log_time_at(wall: float) -> int:
        return int(t0_log + (wall - t0_wall) * 1e9 * (speed if speed > 0 else 1.0))

    for n, m in enumerate(messages):
        if t0_log is None:
            t0_log = m.log_time_ns
            t0_wall = next_clock = now()
        target = t0_wall + (m.log_time_ns - t0_log) / 1e9 / speed if speed > 0 else now()
        while synth_clock and clock_period and next_clock <= target:
            _wait_until(next_clock, now)
            publish(keys.sim_clock(), _clock_payload(log_time_at(next_clock), rtf))
            stats.clock_msgs += 1
            next_clock += clock_period
        _wait_until(target, now)
        stats.late_s_max = max(stats.late_s_max, now() - target)
        key = m.key
        for src, dst in remaps:
            new = keys.remap(key, src, dst)
            if new != key:
                key = new
                break
        publish(key, m.data)
        stats.published[key] += 1
        if progress is not None and n % 1000 == 0:
            progress(n)
    stats.duration_s = now() - t0_wall
    return stats


def _clock_payload(stamp_ns: int, rtf: float) -> bytes:
    from shared.codec import encode

    return encode(Clock(header=Header(stamp_ns=stamp_ns), real_time_factor=rtf))
