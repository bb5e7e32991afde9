"""Value rules: what ``codec.decode`` checks beyond the wire types (ARCHITECTURE section 3).

msgspec checks that every field has its declared type; these rules check the values a consumer
relies on, so that a decodable message with a NaN angle or a zero resolution is rejected at the
node boundary (counted like a decode error) instead of raising deep inside an algorithm:

- every float of a message, of its nested structs and of its float lists must be finite and
  within ``MAX_MAGNITUDE`` (beyond it squares overflow and float32 casts become inf);
- each message type, and each struct nested in one, lists its own rules in ``RULES``
  (positive resolutions and rates, ids that must not be empty, arrays of the ndim, dtype and
  length the other fields imply, covariances a sampler can use), built with the helpers below;
  each rule names the field it checks.

``first_problem(msg)`` returns the first broken rule as ``(field, reason)``, or None.
"""

from __future__ import annotations

import types
import typing
from collections.abc import Callable, Iterator
from functools import cache
from typing import Any

import msgspec
import numpy as np

from shared.keys import validate_id

Problem = tuple[str, str]  # (field, reason)
Rule = Callable[[Any], Problem | None]

MAX_MAGNITUDE = 1e9
MAX_ID_CHARS = 128


# -- rule builders -------------------------------------------------------------------------------
def where(field: str, reason: str, ok: Callable[[Any], bool]) -> Rule:
    """A rule: ``ok(msg)`` must hold, else ``field`` is reported with ``reason``."""

    def rule(msg: Any) -> Problem | None:
        return None if ok(msg) else (field, reason)

    return rule


def positive(*names: str) -> list[Rule]:
    """Each named number must be > 0 (resolutions, rates, focal lengths)."""
    return [where(n, "must be > 0", lambda m, n=n: _get(m, n) > 0) for n in names]


def at_least(lo: float, *names: str) -> list[Rule]:
    return [where(n, f"must be >= {lo:g}", lambda m, n=n: _get(m, n) >= lo) for n in names]


def within(lo: float, hi: float, *names: str) -> list[Rule]:
    """Each named number lies in [lo, hi]; None (an optional field left out) passes."""
    return [
        where(
            n,
            f"must lie in [{lo:g}, {hi:g}]",
            lambda m, n=n: _get(m, n) is None or lo <= _get(m, n) <= hi,
        )
        for n in names
    ]


def nonempty(*names: str, unless: Callable[[Any], bool] | None = None) -> list[Rule]:
    """Each named id must not be empty (unless ``unless(msg)`` says it may be)."""
    return [
        where(
            n,
            "must not be empty",
            lambda m, n=n: bool(_get(m, n)) or (unless is not None and unless(m)),
        )
        for n in names
    ]


def key_ids(*names: str, optional: bool = False) -> list[Rule]:
    """Each named id can be part of a key expression (``shared.keys.validate_id``): a service
    builds keys from it. ``optional``: empty is allowed too (not known, not applicable)."""

    def ok(m: Any, n: str) -> bool:
        v = _get(m, n)
        if optional and not v:
            return True
        if len(v) > MAX_ID_CHARS:
            return False
        try:
            validate_id(n, v)
        except ValueError:
            return False
        return True

    what = f"an id of at most {MAX_ID_CHARS} letters, digits, '_', '-', '.', ':'"
    reason = f"must be empty or {what}" if optional else f"must be {what}"
    return [where(n, reason, lambda m, n=n: ok(m, n)) for n in names]


def array(
    name: str,
    ndim: int,
    kinds: str,
    shape: Callable[[Any], tuple[int | None, ...] | None] | None = None,
) -> Rule:
    """Array ``name`` has ``ndim`` dimensions, a dtype kind in ``kinds`` ("f" float, "i" int, "u"
    unsigned, "b" bool) and, when ``shape(msg)`` gives one, that shape (None = any length)."""

    def rule(msg: Any) -> Problem | None:
        a = _get(msg, name)
        if a.ndim != ndim:
            return name, f"must have {ndim} dimension(s), got shape {a.shape}"
        if a.dtype.kind not in kinds:
            return name, f"dtype {a.dtype.str} is not of kind {kinds!r}"
        want = shape(msg) if shape is not None else None
        if want is not None and any(
            w is not None and w != s for w, s in zip(want, a.shape, strict=True)
        ):
            return name, f"shape {a.shape} does not match the other fields ({_shape_text(want)})"
        return None

    return rule


def _shape_text(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"


def _get(msg: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        msg = getattr(msg, part)
    return msg


# -- checking ------------------------------------------------------------------------------------
def first_problem(msg: msgspec.Struct) -> Problem | None:
    """The first broken value rule of ``msg`` as (field, reason), or None when it is sound."""
    return next(_problems(msg, ""), None)


def _problems(obj: msgspec.Struct, prefix: str) -> Iterator[Problem]:
    """Floats first (a rule may compute with them), then nested structs, then the type's rules."""
    for name, kind in _float_fields(type(obj)):
        v = getattr(obj, name)
        if v is None:
            continue
        path = prefix + name
        if kind == "float":
            if not _sane(v):
                yield path, f"must be finite and within +-{MAX_MAGNITUDE:g}, got {v!r}"
        elif kind == "floats":
            if not all(map(_sane, v)):
                yield path, f"must hold finite numbers within +-{MAX_MAGNITUDE:g} only"
        elif kind == "struct":
            yield from _problems(v, path + ".")
        else:  # a list of structs
            for i, item in enumerate(v):
                yield from _problems(item, f"{path}[{i}].")
    for rule in getattr(type(obj), "RULES", ()):
        found = rule(obj)
        if found is not None:
            yield prefix + found[0], found[1]


def _sane(v: float) -> bool:
    return -MAX_MAGNITUDE <= v <= MAX_MAGNITUDE  # False for NaN and inf too


@cache
def _float_fields(cls: type) -> tuple[tuple[str, str], ...]:
    """(field, kind) of the fields that hold floats: float, floats (a list), struct, structs."""
    hints = typing.get_type_hints(cls)
    out = []
    for name in cls.__struct_fields__:
        kind = _float_kind(hints[name])
        if kind:
            out.append((name, kind))
    return tuple(out)


def _float_kind(tp: Any) -> str:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):  # X | None
        kinds = {_float_kind(a) for a in args if a is not type(None)}
        return kinds.pop() if len(kinds) == 1 else ""
    if tp is float:
        return "float"
    if isinstance(tp, type) and issubclass(tp, msgspec.Struct):
        return "struct" if _float_fields(tp) else ""
    if origin is list and args:
        inner = _float_kind(args[0])
        return {"float": "floats", "struct": "structs"}.get(inner, "")
    return ""


def covariances(n: int, *matrices: np.ndarray) -> str:
    """Why these row-major n x n covariances are unusable ("" when they are fine): each must hold
    n * n numbers and be symmetric positive semi-definite (a sampler takes its square root)."""
    if any(m.size != n * n for m in matrices):
        return f"must hold {n * n} numbers ({n} x {n}, row-major)"
    if not matrices:
        return ""
    c = np.stack(matrices).reshape(-1, n, n)
    scale = 1.0 + float(np.abs(c).max())
    if float(np.abs(c - c.transpose(0, 2, 1)).max()) > 1e-6 * scale:
        return "must be symmetric"
    if float(np.linalg.eigvalsh(c).min()) < -1e-6 * scale:
        return "must be positive semi-definite"
    return ""


def cov_matrix(name: str, n: int) -> Rule:
    """List field ``name`` is an n x n covariance (see ``covariances``)."""

    def rule(msg: Any) -> Problem | None:
        why = covariances(n, np.asarray(_get(msg, name), float))
        return (name, why) if why else None

    return rule


def finite_array(name: str) -> Rule:
    """Every element of array ``name`` is finite (poses, not ranges: a scan's inf means
    'no return')."""
    return where(
        name, "must hold finite numbers only", lambda m: bool(np.isfinite(_get(m, name)).all())
    )
