"""Pure parts of the recorder: classify a payload (type tag, header stamp, decodable?), decide
when to rotate, and which old files retention deletes. No clock, no zenoh, no files.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime

import msgspec

from shared.codec import TYPES_BY_NAME, DecodeError, decode
from shared.msgs import Header
from shared.msgs.rules import first_problem


class _Peek(msgspec.Struct):
    """Just the type tag and header of a message map; other fields are skipped unparsed."""

    type: str = ""
    header: Header = Header()


_peek = msgspec.msgpack.Decoder(_Peek)


@dataclass(frozen=True)
class Classified:
    tag: str  # "LaserScan/1"; "" when the payload is not a valid message
    stamp_ns: int  # header stamp; 0 when unknown
    error: str = ""  # why it does not decode, or (with a tag) which value rule it breaks


def classify(payload: bytes, key: str = "", validate: bool = True) -> Classified:
    """Type tag and header stamp of a payload. With ``validate`` the whole message is decoded, so a
    payload whose tag is right but whose fields are not is reported as undecodable (no tag); one
    that decodes but breaks a value rule keeps its tag (it is recorded typed, as it was sent) and
    says which rule in ``error``."""
    try:
        head = _peek.decode(payload)
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        return Classified("", 0, str(exc).splitlines()[0][:200])
    typ = TYPES_BY_NAME.get(head.type.split("/")[0])
    if typ is None or head.type != typ.__struct_config__.tag:
        return Classified("", head.header.stamp_ns, f"unknown message type {head.type!r}")
    if validate:
        try:
            msg = decode(payload, typ, key, check_values=False)
        except DecodeError as exc:
            return Classified("", head.header.stamp_ns, exc.reason)
        problem = first_problem(msg)
        if problem is not None:
            return Classified(head.type, head.header.stamp_ns, f"{problem[0]}: {problem[1]}")
    return Classified(head.type, head.header.stamp_ns)


@dataclass(frozen=True)
class RotationPolicy:
    max_bytes: int
    max_duration_ns: int

    def due(self, size_bytes: int, opened_ns: int, now_ns: int) -> bool:
        """Whether the current file is full (size) or old (duration)."""
        return size_bytes >= self.max_bytes or now_ns - opened_ns >= self.max_duration_ns


STAMP_FORMAT = "%Y%m%dT%H%M%SZ"  # the UTC start time in a recording's name


def file_name(prefix: str, start_ns: int, seq: int) -> str:
    stamp = datetime.fromtimestamp(start_ns / 1e9, UTC).strftime(STAMP_FORMAT)
    return f"{prefix}_{stamp}_{seq:04d}.mcap"


def start_of(name: str, prefix: str) -> int | None:
    """The start time [ns] in a recording's name, or None for a name the recorder did not make."""
    if not (name.startswith(prefix + "_") and name.endswith(".mcap")):
        return None
    stamp = name[len(prefix) + 1 :].split("_")[0]
    try:
        return (
            int(datetime.strptime(stamp, STAMP_FORMAT).replace(tzinfo=UTC).timestamp())
            * 1_000_000_000
        )
    except ValueError:
        return None


@dataclass(frozen=True)
class Recording:
    name: str
    size_bytes: int
    start_ns: int


def retention_victims(
    files: list[Recording], now_ns: int, keep_total_bytes: int, keep_age_ns: int, reserve_bytes: int
) -> list[Recording]:
    """The closed recordings to delete, oldest first: those started more than ``keep_age_ns``
    ago, then the oldest until the rest plus ``reserve_bytes`` (room for the file being
    written) fit in ``keep_total_bytes``. A limit of 0 is no limit."""
    ordered = sorted(files, key=lambda f: (f.start_ns, f.name))
    victims = [f for f in ordered if keep_age_ns and now_ns - f.start_ns > keep_age_ns]
    rest = [f for f in ordered if f not in victims]
    total = sum(f.size_bytes for f in rest) + reserve_bytes
    while keep_total_bytes and rest and total > keep_total_bytes:
        f = rest.pop(0)
        victims.append(f)
        total -= f.size_bytes
    return victims
