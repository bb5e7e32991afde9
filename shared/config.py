"""Loading a service's flat params YAML into its frozen config dataclass.

``load_config(MyConfig, path, "my_service", **overrides)`` reads the file (None: defaults),
rejects unknown fields and values whose type differs from the field's default (ints are
accepted for floats), applies overrides, and builds the dataclass (whose ``__post_init__``
checks ranges). Every problem raises ``ConfigError`` naming the file, the field and a fix.
"""

from __future__ import annotations

from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


class ConfigError(ValueError):
    """A parameter file or field that cannot be used; the message names the file, the field and a fix."""


def read_yaml_mapping(path: str | Path, service: str) -> dict[str, Any]:
    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except FileNotFoundError:
        raise ConfigError(f"{path}: {service} config not found (fix: give --config deploy/params/{service}.yaml)") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping of {service} fields")
    return data


def load_config(cls: type[T], path: str | Path | None, service: str, **overrides: Any) -> T:
    data = {**(read_yaml_mapping(path, service) if path else {}), **overrides}
    where = str(path) if path else f"{service} config"
    known = {f.name: f for f in fields(cls)}  # type: ignore[arg-type]
    typed: dict[str, Any] = {}
    for k, v in data.items():
        if k not in known:
            raise ConfigError(f"{where}: unknown field {k!r} (fix: use one of {', '.join(sorted(known))})")
        f = known[k]
        default = f.default if f.default is not MISSING else (f.default_factory() if f.default_factory is not MISSING else None)  # type: ignore[misc]
        want = type(default) if default is not None else None
        if want is bool and not isinstance(v, bool):
            raise ConfigError(f"{where}: {k} must be true or false, got {v!r}")
        if want is float and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        if want is tuple and isinstance(v, list):
            v = tuple(v)
        if want in (int, float, str, tuple) and (not isinstance(v, want) or (want is int and isinstance(v, bool))):
            raise ConfigError(f"{where}: {k} must be a {want.__name__}, got {v!r}")
        typed[k] = v
    try:
        return cls(**typed)
    except TypeError as exc:
        raise ConfigError(f"{where}: {exc}") from None
