"""``liftnav log export LOG... --format foxglove --out FILE.mcap``: a log Foxglove draws as it is.

The output holds every liftnav key as a ``json`` channel (``jsonmirror``) and the derived
channels of ``channels`` in Foxglove's well-known schemas, written through foxglove-sdk's MCAP
writer (zstd chunks, message and chunk indexes, statistics: what Foxglove needs to seek). Times
are the deployment's clock (``timebase``): log time = the receive time carried onto that clock,
``timestamp`` fields = the header stamps. Elevator cars and doors need the building's geometry,
which the log does not carry: it comes from ``--building`` or from the ``deployment.yaml`` of the
run folder the log lies in (``liftnav demo`` writes one), else the elevator scene is left out.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from pathlib import Path

import yaml

from shared import keys
from shared.building import Building, BuildingError, load_building
from shared.codec import DecodeError, decode
from shared.foxglove.channels import Channels
from shared.foxglove.convert import Converter, Pipeline
from shared.foxglove.timebase import ClockMap
from shared.mcaplog import LogContents, LogMessage, log_files, read_log
from shared.msgs import Clock

FIRST_CLOCK_BUFFER = 50_000  # messages held back until the first Clock message maps their times


class ExportError(ValueError):
    """An export that cannot be made (bad output path, unreadable building)."""


def find_building(paths: Iterable[str | Path]) -> Path | None:
    """The building file named by the ``deployment.yaml`` of the run folder a log lies in."""
    for f in log_files(list(paths)):
        for d in (f.parent, f.parent.parent):
            dep = d / "deployment.yaml"
            if not dep.is_file():
                continue
            try:
                spec = yaml.safe_load(dep.read_text()) or {}
            except yaml.YAMLError:
                continue
            b = spec.get("building") if isinstance(spec, dict) else None
            if isinstance(b, str) and b:
                for cand in (Path(b), dep.parent / b, Path(spec.get("root") or ".") / b):
                    if cand.is_file():
                        return cand.resolve()
    return None


def _load(path: str | Path | None) -> Building | None:
    if path is None:
        return None
    try:
        return load_building(path)
    except (BuildingError, OSError, KeyError, ValueError) as exc:
        raise ExportError(f"building file {path}: {str(exc).splitlines()[0]}") from None


def export_foxglove(
    paths,
    out: str | Path,
    *,
    building: str | Path | None = None,
    keys_: list[str] | None = None,
    exclude: list[str] | None = None,
    mirror: bool = True,
    depth: bool = False,
    progress: Callable[[int], None] | None = None,
) -> dict:
    """Write the Foxglove MCAP; returns what was written (counts per topic, seconds, bytes)."""
    import foxglove
    from foxglove.mcap import MCAPCompression, MCAPWriteOptions

    t0 = time.perf_counter()
    paths = [paths] if isinstance(paths, (str, Path)) else list(paths)
    bpath = Path(building) if building else find_building(paths)
    b = _load(bpath)
    out = Path(out)
    if out.is_dir():
        raise ExportError(f"--out {out} is a folder: name the .mcap file to write")
    out.parent.mkdir(parents=True, exist_ok=True)
    ctx = foxglove.Context()
    opts = MCAPWriteOptions(
        compression=MCAPCompression.Lz4, chunk_size=4 * 1024 * 1024, profile="", compression_level=0
    )
    chans = Channels(ctx)
    contents = LogContents()
    with foxglove.open_mcap(out, allow_overwrite=True, context=ctx, writer_options=opts) as writer:
        conv = Converter(chans, b, depth=depth)
        pipe = Pipeline(chans, conv, mirror=mirror)
        n = _run(read_log(paths, keys=keys_, exclude=exclude, contents=contents), pipe, progress)
        writer.write_metadata(
            "liftnav.export",
            {
                "source_files": ",".join(contents.files),
                "building": str(bpath or ""),
                "messages": str(n),
                "undecodable": str(pipe.undecodable),
            },
        )
    return {
        "out": str(out),
        "messages": n,
        "undecodable": pipe.undecodable,
        "truncated_files": contents.truncated,
        "building": str(bpath) if bpath else None,
        "topics": dict(sorted(chans.counts.items())),
        "seconds": round(time.perf_counter() - t0, 2),
        "bytes": out.stat().st_size,
    }


def _run(
    messages: Iterable[LogMessage], pipe: Pipeline, progress: Callable[[int], None] | None
) -> int:
    """Feed every record through the pipeline on the deployment's clock; returns the count."""
    clock = ClockMap()
    held: list[LogMessage] = []
    clock_key = keys.sim_clock()
    n = 0
    started = False

    def one(m: LogMessage) -> None:
        nonlocal started
        t = clock.map(m.log_time_ns)
        if not started:
            pipe.converter.building_maps(t)
            started = True
        pipe.feed(m.key, m.tag, m.data, t)

    for m in messages:
        n += 1
        if progress is not None and n % 20_000 == 0:
            progress(n)
        if m.key == clock_key and m.tag.startswith("Clock/"):
            try:
                c = decode(m.data, Clock, m.key)
                clock.on_clock(m.log_time_ns, c.header.stamp_ns, c.real_time_factor)
            except DecodeError:
                pass
        if not clock.seen and len(held) < FIRST_CLOCK_BUFFER:
            held.append(m)
            continue
        for h in held:
            one(h)
        held.clear()
        one(m)
    for h in held:
        one(h)
    return n
