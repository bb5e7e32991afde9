"""Key-expression matching with zenoh's semantics for ``*``, ``**`` and ``$*`` (InMemoryBus,
the declared ports, the recorder's filters). No zenoh import: the command line uses it too."""

from __future__ import annotations

import re


def _chunk_re(chunk: str) -> str:
    return (
        "[^/]*".join(re.escape(p) for p in chunk.split("$*")) if "$*" in chunk else re.escape(chunk)
    )


def _expr_regex(expr: str) -> re.Pattern[str]:
    parts: list[str] = []
    for chunk in expr.split("/"):
        if chunk == "**":
            parts.append("(?:.*)")
        elif chunk == "*":
            parts.append("[^/]+")
        else:
            parts.append(_chunk_re(chunk))
    pattern = "/".join(parts)
    pattern = pattern.replace("/(?:.*)", "(?:/.*)?").replace("(?:.*)/", "(?:.*/)?")
    return re.compile(f"^{pattern}$")


def key_matches(pattern: str, key_expr: str) -> bool:
    """Whether ``pattern`` includes ``key_expr`` (a key, or a wildcard expression read literally:
    ``liftnav/*/map`` includes ``liftnav/*/map`` and ``liftnav/r1/map``, ``liftnav/**`` both)."""
    return pattern == key_expr or bool(_expr_regex(pattern).match(key_expr))


def intersects(a: str, b: str) -> bool:
    """Whether key expressions ``a`` and ``b`` intersect (exact when either is a plain key)."""
    if "*" not in a:
        return bool(_expr_regex(b).match(a))
    if "*" not in b:
        return bool(_expr_regex(a).match(b))
    # Both wildcards: compare chunk by chunk, '**' matches anything.
    return _wild_intersect(a.split("/"), b.split("/"))


def _wild_intersect(a: list[str], b: list[str]) -> bool:
    if not a and not b:
        return True
    if a and a[0] == "**":
        return _wild_intersect(a[1:], b) or (bool(b) and _wild_intersect(a, b[1:]))
    if b and b[0] == "**":
        return _wild_intersect(a, b[1:]) or (bool(a) and _wild_intersect(a[1:], b))
    if not a or not b:
        return False
    if a[0] == "*" or b[0] == "*" or a[0] == b[0]:
        return _wild_intersect(a[1:], b[1:])
    return False
