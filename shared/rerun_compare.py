"""Where a service's rerun outputs part from its recorded ones: pure functions, no bus, no clock.

Both sides are ``Sample`` sequences of one key (log time, header stamp, decoded message). Each
recorded message is paired with at most one rerun message, then compared field by field:

- ``stamp`` pairing: outputs that carry the stamp of the input they answer (a DoorState per
  scan, a FloorState per pressure sample, PeopleTracks per scan) pair by equal stamps; within one
  stamp (several doors per scan) a recorded message takes an equal rerun message if there is one,
  else the next unused one.
- ``nearest`` pairing: outputs stamped with the clock at a tick (nav's pose and status) pair with
  the nearest rerun stamp within a window (half the recorded median period), in order.

A field is a dotted path (``pose.x``, ``tracks[2].vx``, ``ranges[17]``); its name without list
indices (``tracks.vx``) is what ``ignore`` and per-field tolerances match, by prefix. Floats agree
within ``abs_tol + rel_tol * max(|a|, |b|)``; arrays element-wise; everything else exactly.
``header.stamp_ns`` is never compared (it is what the pairing used, or a tick's clock).
"""

from __future__ import annotations

import bisect
import math
import re
from collections import Counter, defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import msgspec
import numpy as np

ALWAYS_IGNORED = ("header.stamp_ns",)
# Clock readings in message bodies: they depend on the instant a tick ran, which a rerun cannot
# place exactly (ticks come at the service's period, not at the recorded instants).
CLOCK_FIELDS = {"elapsed_s": 0.25, "expires_ns": 250_000_000}
_INDEX = re.compile(r"\[\d+\]")


@dataclass(frozen=True)
class Sample:
    t_ns: int  # log time: when the recorder got it, or the log time a rerun output stands for
    stamp_ns: int  # the message's header stamp (0 when it has none)
    msg: Any  # the decoded message (a msgspec Struct), or raw bytes that did not decode


@dataclass(frozen=True)
class Tolerance:
    abs_tol: float = 1e-9
    rel_tol: float = 1e-9
    # field name prefix -> absolute tolerance
    per_field: dict[str, float] = field(default_factory=dict)
    ignore: tuple[str, ...] = ()  # field name prefixes left out of the comparison

    def ignored(self, name: str) -> bool:
        return any(_under(name, p) for p in (*ALWAYS_IGNORED, *self.ignore))

    def abs_for(self, name: str) -> float:
        best, tol = -1, self.abs_tol
        for prefix, value in self.per_field.items():
            if _under(name, prefix) and len(prefix) > best:
                best, tol = len(prefix), value
        return tol


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def field_name(path: str) -> str:
    """``tracks[2].vx`` -> ``tracks.vx``: the name tolerances, ignores and field agreement use."""
    return _INDEX.sub("", path)


# -- one message against another ----------------------------------------------------------------
def differences(a: Any, b: Any, tol: Tolerance, path: str = "") -> Iterator[tuple[str, Any, Any]]:
    """Every leaf where ``a`` and ``b`` part: ``(path, value in a, value in b)``, in field order."""
    name = field_name(path)
    if path and tol.ignored(name):
        return
    if isinstance(a, msgspec.Struct) and isinstance(b, msgspec.Struct) and type(a) is type(b):
        for f in a.__struct_fields__:
            yield from differences(getattr(a, f), getattr(b, f), tol, f"{path}.{f}" if path else f)
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        yield from _array_differences(a, b, tol, path)
    elif isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        for i, (x, y) in enumerate(zip(a, b, strict=False)):
            yield from differences(x, y, tol, f"{path}[{i}]")
        if len(a) != len(b):
            yield f"{path}.length" if path else "length", len(a), len(b)
    elif isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            yield from differences(a.get(k), b.get(k), tol, f"{path}.{k}" if path else str(k))
    elif not _scalar_equal(a, b, tol.abs_for(name), tol.rel_tol):
        yield path or "message", a, b


def _scalar_equal(a: Any, b: Any, abs_tol: float, rel_tol: float) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
            return True
        return a == b or abs(a - b) <= abs_tol + rel_tol * max(abs(a), abs(b))
    return type(a) is type(b) and a == b


def _array_differences(a: Any, b: Any, tol: Tolerance, path: str) -> Iterator[tuple[str, Any, Any]]:
    if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)):
        yield path, _plain(a), _plain(b)
        return
    if a.shape != b.shape or a.dtype != b.dtype:
        yield f"{path}.shape", f"{a.dtype}{list(a.shape)}", f"{b.dtype}{list(b.shape)}"
        return
    if a.dtype.kind in "fc":
        atol = tol.abs_for(field_name(path))
        same = np.isclose(a, b, rtol=tol.rel_tol, atol=atol, equal_nan=True)
    else:
        same = a == b
    bad = np.flatnonzero(~np.asarray(same).reshape(-1))
    if bad.size:
        i = int(bad[0])
        yield f"{path}[{i}]", a.reshape(-1)[i].item(), b.reshape(-1)[i].item()


def first_difference(a: Any, b: Any, tol: Tolerance) -> tuple[str, Any, Any] | None:
    return next(differences(a, b, tol), None)


def _plain(v: Any) -> Any:
    """A JSON-friendly value for a report."""
    if isinstance(v, msgspec.Struct):
        return msgspec.to_builtins(v, enc_hook=_plain_hook)
    if isinstance(v, np.ndarray):
        return f"array {v.dtype}{list(v.shape)}" if v.size > 8 else v.tolist()
    if isinstance(v, bytes):
        return f"<{len(v)} bytes>"
    if isinstance(v, np.generic):
        return v.item()
    return v


def _plain_hook(obj: Any) -> Any:
    if isinstance(obj, (np.ndarray, np.generic)):
        return _plain(obj)
    raise NotImplementedError(type(obj).__name__)


# -- pairing ------------------------------------------------------------------------------------
def pair_by_stamp(rec: list[Sample], rerun: list[Sample], tol: Tolerance) -> list[int | None]:
    """For each recorded sample, the index of the rerun sample with its stamp (equal ones first)."""
    groups: dict[int, list[int]] = defaultdict(list)
    for j, s in enumerate(rerun):
        groups[s.stamp_ns].append(j)
    used: set[int] = set()
    out: list[int | None] = []
    for r in rec:
        free = [j for j in groups.get(r.stamp_ns, ()) if j not in used]
        pick = next((j for j in free if first_difference(r.msg, rerun[j].msg, tol) is None), None)
        if pick is None and free:
            pick = free[0]
        if pick is not None:
            used.add(pick)
        out.append(pick)
    return out


def pair_nearest(rec: list[Sample], rerun: list[Sample], window_ns: int) -> list[int | None]:
    """For each recorded sample (in stamp order), the unused rerun sample nearest in stamp within
    ``window_ns``, never going back before the last one paired (outputs keep their order)."""
    stamps = [s.stamp_ns for s in rerun]
    out: list[int | None] = []
    floor = 0  # rerun samples before this one are spent
    for r in rec:
        lo = max(bisect.bisect_left(stamps, r.stamp_ns - window_ns), floor)
        hi = bisect.bisect_right(stamps, r.stamp_ns + window_ns)
        if lo >= hi:
            out.append(None)
            continue
        j = min(range(lo, hi), key=lambda k: (abs(stamps[k] - r.stamp_ns), k))
        out.append(j)
        floor = j + 1
    return out


def choose_pairing(rec: list[Sample], rerun: list[Sample]) -> str:
    """``stamp`` when most recorded stamps recur among the rerun's (outputs carry their input's
    stamp), else ``nearest``."""
    stamps = [s.stamp_ns for s in rec if s.stamp_ns]
    if not stamps:
        return "nearest"
    theirs = {s.stamp_ns for s in rerun}
    return "stamp" if sum(st in theirs for st in stamps) >= 0.5 * len(stamps) else "nearest"


SPARSE_WINDOW_NS = 2_000_000_000  # outputs of events (a path per goal): a busy service's delay


def default_window_ns(rec: list[Sample]) -> int:
    """Half the median period of the recorded stamps (at least 1 ms), at most 2 s: the window
    of outputs that come once in a while (a path per goal), which a rerun may send later."""
    st = sorted({s.stamp_ns for s in rec})
    if len(st) < 2:
        return SPARSE_WINDOW_NS
    gaps = np.diff(np.array(st, dtype=np.int64))
    return int(min(max(np.median(gaps) / 2, 1e6), SPARSE_WINDOW_NS))


# -- one key ------------------------------------------------------------------------------------
def compare_key(
    rec: list[Sample],
    rerun: list[Sample],
    tol: Tolerance = Tolerance(),
    *,
    t0_ns: int = 0,
    pairing: str = "auto",
    window_ns: int | None = None,
) -> dict:
    """Agreement of one key: how many recorded messages the rerun reproduced, per field, and the
    first recorded message it did not (time since ``t0_ns``, field, both values)."""
    rec = sorted(rec, key=lambda s: (s.stamp_ns, s.t_ns))
    rerun = sorted(rerun, key=lambda s: (s.stamp_ns, s.t_ns))
    mode = choose_pairing(rec, rerun) if pairing == "auto" else pairing
    window = default_window_ns(rec) if window_ns is None else window_ns
    pairs = pair_by_stamp(rec, rerun, tol) if mode == "stamp" else pair_nearest(rec, rerun, window)
    compared: Counter[str] = Counter()
    differing: Counter[str] = Counter()
    reproduced, first, differing_samples = 0, None, []
    for i, (r, j) in enumerate(zip(rec, pairs, strict=True)):
        if j is None:
            diff = ("(no rerun message)", _plain(r.msg), None)
        else:
            found = list(differences(r.msg, rerun[j].msg, tol))
            for name in _leaf_names(r.msg, tol):
                compared[name] += 1
            for name in {field_name(path) for path, *_ in found}:
                differing[name] += 1
            diff = found[0] if found else None
        if diff is None:
            reproduced += 1
            continue
        differing_samples.append(r)
        if first is None or r.t_ns < first["t_ns"]:
            first = {
                "index": i,
                "t_ns": r.t_ns,
                "t_s": round((r.t_ns - t0_ns) / 1e9, 3),
                "stamp_ns": r.stamp_ns,
                "field": diff[0],
                "recorded": _plain(diff[1]),
                "rerun": _plain(diff[2]),
            }
    if first is not None:
        first.pop("t_ns")
    paired = sum(j is not None for j in pairs)
    return {
        "pairing": mode,
        "window_s": round(window / 1e9, 4) if mode == "nearest" else None,
        "recorded": len(rec),
        "rerun": len(rerun),
        "paired": paired,
        "reproduced": reproduced,
        "agreement": round(reproduced / len(rec), 6) if rec else None,
        "missing": len(rec) - paired,
        "extra": len(rerun) - paired,
        "field_agreement": {
            n: round(1 - differing[n] / c, 6) for n, c in sorted(compared.items()) if differing[n]
        },
        "first_difference": first,
        "differing_samples": differing_samples,  # recorded samples not reproduced (the timeline)
    }


def _leaf_names(msg: Any, tol: Tolerance, prefix: str = "") -> Iterator[str]:
    """The field names a message has (list elements folded into one name)."""
    if isinstance(msg, msgspec.Struct):
        for f in msg.__struct_fields__:
            name = f"{prefix}.{f}" if prefix else f
            if not tol.ignored(name):
                yield from _leaf_names(getattr(msg, f), tol, name)
    elif isinstance(msg, (list, tuple)):
        yield f"{prefix}.length" if prefix else "length"
        if msg and isinstance(msg[0], msgspec.Struct):
            yield from dict.fromkeys(_leaf_names(msg[0], tol, prefix))
        elif msg:
            yield prefix or "message"
    else:
        yield prefix or "message"


def compare(
    recorded: dict[str, list[Sample]],
    rerun: dict[str, list[Sample]],
    tol: Tolerance = Tolerance(),
    *,
    t0_ns: int = 0,
    window_ns: int | None = None,
) -> dict:
    """Every output key: ``agreement`` overall (reproduced / recorded messages) and per key."""
    per = {
        key: compare_key(
            recorded.get(key, []), rerun.get(key, []), tol, t0_ns=t0_ns, window_ns=window_ns
        )
        for key in sorted(set(recorded) | set(rerun))
    }
    n_rec = sum(k["recorded"] for k in per.values())
    n_ok = sum(k["reproduced"] for k in per.values())
    return {
        "agreement": round(n_ok / n_rec, 6) if n_rec else None,
        "recorded": n_rec,
        "reproduced": n_ok,
        "keys": per,
        "first_difference": {k: v["first_difference"] for k, v in per.items()},
    }
