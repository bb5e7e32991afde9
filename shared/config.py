"""The one config loader of every service: a params YAML into a nested frozen dataclass.

``load_config(NavConfig, "deploy/params/nav.yaml", {"controller.control_rate_hz": 20})`` reads
the file (None: the defaults), applies dotted overrides, and builds the dataclass from its type
hints: nested dataclasses (a service's config holds its cores' params), ``bool``, ``int``,
``float`` (ints accepted, finite only), ``str`` (numbers accepted: floor ids), ``Literal``,
``X | None``, ``tuple[X, ...]`` and fixed tuples (from lists), ``dict``. A field missing from
the file keeps its default; a nested section given in part keeps the rest of its default.
Unknown fields, wrong types and the range checks of ``__post_init__`` all raise one
``ConfigError`` naming the file, the field and a fix. A dataclass with a classmethod
``from_config(raw, where)`` builds itself (nav's costmap layer list); the top-level fields
named in its ``PATHS_RELATIVE_TO_FILE`` are paths relative to the YAML file's folder.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


class ConfigError(ValueError):
    """A parameter file or field that cannot be used; the message names the file, field and fix."""


def bad(where: str, problem: str, fix: str) -> ConfigError:
    """``ConfigError("<where>: <problem> (fix: <fix>)")``.

    ``where`` is ``file: field`` or ``service config: field``."""
    return ConfigError(f"{where}: {problem} (fix: {fix})")


def need(ok: bool, service: str, name: str, value: object, fix: str) -> None:
    """The range check of a ``__post_init__``: raise naming the field, its value and the fix."""
    if not ok:
        raise bad(f"{service} config: {name}", f"{value!r} is invalid", fix)


UNIT_SUFFIXES = ("_m", "_s", "_pa", "_pa_s", "_hz", "_mps", "_m2")  # angles may be negative


def check_units(obj: Any, service: str) -> None:
    """Every field with a unit suffix (``_m``, ``_s``, ``_pa``...) is finite and >= 0 (or None)."""
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if f.name.endswith(UNIT_SUFFIXES) and v is not None:
            values = v if isinstance(v, tuple) else (v,)  # a [min, max] range: each end
            ok = all(
                not isinstance(x, bool)
                and isinstance(x, (int, float))
                and math.isfinite(x)
                and x >= 0
                for x in values
            )
            need(ok, service, f.name, v, "use a non-negative number")


def read_yaml_mapping(path: str | Path, service: str, hint: str = "") -> dict[str, Any]:
    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except FileNotFoundError:
        raise bad(
            str(path),
            f"{service} config not found",
            hint or f"give --config deploy/params/{service}.yaml",
        ) from None
    except IsADirectoryError:
        raise bad(str(path), "is a folder, not a params file", "name a YAML file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise bad(str(path), f"cannot read: {exc}", "check the path and its permissions") from None
    except yaml.YAMLError as exc:
        raise bad(
            str(path), f"not valid YAML: {str(exc).splitlines()[0]}", "fix the YAML syntax"
        ) from None
    if not isinstance(data, dict):
        raise bad(
            str(path),
            f"top level must be a mapping of {service} fields",
            "write `field: value` lines",
        )
    return data


def set_dotted(raw: dict[str, Any], dotted: str, value: Any) -> None:
    """``raw["a"]["b"] = value`` for ``"a.b"`` (creating the sections)."""
    *path, last = dotted.split(".")
    node = raw
    for part in path:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise bad(
                dotted,
                f"{part} is not a section",
                "override a field of a section, e.g. controller.control_rate_hz",
            )
    node[last] = value


def load_config(
    cls: type[T],
    path: str | Path | None,
    overrides: dict[str, Any] | None = None,
    service: str = "",
    hint: str = "",
) -> T:
    """``cls`` from a params YAML (None: defaults) with dotted ``overrides`` applied on top;
    ``hint`` is the fix printed when the file does not exist."""
    service = service or cls.__name__
    raw = read_yaml_mapping(path, service, hint) if path else {}
    for name in getattr(cls, "PATHS_RELATIVE_TO_FILE", ()):
        value = raw.get(name)
        if path and isinstance(value, str) and value and not Path(value).is_absolute():
            raw[name] = str((Path(path).parent / value).resolve())
    for dotted, value in (overrides or {}).items():
        set_dotted(raw, dotted, value)
    where = str(path) if path else f"{service} config"
    try:
        return build(cls, raw)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def build(cls: type[T], raw: Any, where: str = "", base: Any = None) -> T:
    """A ``cls`` whose fields come from mapping ``raw``, the rest from ``base`` (default:
    ``cls()``); ``where`` is the dotted path of the section (errors name ``section.field``)."""
    hook = getattr(cls, "from_config", None)
    if hook is not None:
        return hook(raw, where)
    if not isinstance(raw, dict):
        raise bad(
            where or "top level",
            f"must be a mapping, got {raw!r}",
            f"give the fields of {cls.__name__}",
        )
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    if base is None:
        try:
            base = cls()
        except (ValueError, TypeError) as exc:
            raise ConfigError(f"{where + ': ' if where else ''}{exc}") from None
    values = {}
    for name, value in raw.items():
        field = f"{where}.{name}" if where else str(name)
        if name not in known:
            raise bad(field, "unknown field", f"use one of {', '.join(sorted(known))}")
        values[name] = coerce(hints[name], value, field, getattr(base, name))
    try:
        return dataclasses.replace(base, **values)
    except ConfigError:
        raise
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{where + ': ' if where else ''}{exc}") from None


def coerce(typ: Any, v: Any, where: str, default: Any = None) -> Any:
    """``v`` checked against type hint ``typ`` (``default``: the field's value before)."""
    if dataclasses.is_dataclass(typ):
        return build(typ, v, where, default if dataclasses.is_dataclass(default) else None)
    handler = _BY_ORIGIN.get(typing.get_origin(typ)) or _BY_TYPE.get(typ)
    if handler is None:
        raise bad(
            where,
            f"unsupported field type {typ!r}",
            "use bool, int, float, str, tuple or a dataclass",
        )
    return handler(typ, v, where, default)


def _literal(typ: Any, v: Any, where: str, default: Any) -> Any:
    if v not in typing.get_args(typ):
        raise bad(
            where,
            f"{v!r} is not allowed",
            f"use one of {', '.join(map(str, typing.get_args(typ)))}",
        )
    return v


def _union(typ: Any, v: Any, where: str, default: Any) -> Any:
    args = typing.get_args(typ)
    if v is None and type(None) in args:
        return None
    inner = [a for a in args if a is not type(None)]
    if len(inner) != 1:
        raise bad(where, "a field of several types cannot be loaded", "give the field one type")
    return coerce(inner[0], v, where, default)


def _tuple(typ: Any, v: Any, where: str, default: Any) -> tuple:
    args = typing.get_args(typ)
    if not isinstance(v, (list, tuple)):
        raise bad(where, f"must be a list, got {v!r}", "write [a, b, ...]")
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(coerce(args[0], x, f"{where}[{i}]") for i, x in enumerate(v))
    if args and len(v) != len(args):
        raise bad(
            where, f"must be a list of {len(args)} values, got {v!r}", f"give {len(args)} values"
        )
    return tuple(
        coerce(a, x, f"{where}[{i}]") for i, (a, x) in enumerate(zip(args, v, strict=False))
    )


def _mapping(typ: Any, v: Any, where: str, default: Any) -> dict:
    if not isinstance(v, dict):
        raise bad(where, f"must be a mapping, got {v!r}", "write key: value lines")
    return dict(v)


def _bool(typ: Any, v: Any, where: str, default: Any) -> bool:
    if not isinstance(v, bool):
        raise bad(where, f"must be true or false, got {v!r}", "write true or false")
    return v


def _number(typ: Any, v: Any, where: str, default: Any) -> int | float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise bad(where, f"must be a finite number, got {v!r}", "write a number")
    if typ is int and not isinstance(v, int):
        raise bad(where, f"must be an integer, got {v!r}", "write a whole number")
    return typ(v)


def _str(typ: Any, v: Any, where: str, default: Any) -> str:
    if isinstance(v, bool) or not isinstance(v, (str, int, float)):
        raise bad(where, f"must be a string, got {v!r}", "write a text value")
    return str(v)


_BY_ORIGIN = {
    typing.Literal: _literal,
    typing.Union: _union,
    types.UnionType: _union,
    tuple: _tuple,
    dict: _mapping,
}
_BY_TYPE = {
    bool: _bool,
    int: _number,
    float: _number,
    str: _str,
    dict: _mapping,
    Any: lambda typ, v, where, default: v,
}
