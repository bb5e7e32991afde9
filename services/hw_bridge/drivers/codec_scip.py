"""Hokuyo SCIP 2.0 on the wire, without sockets: character encoding, checksums, commands, replies.

Reference: Hokuyo Automatic, "URG Series Communication Protocol Specification SCIP 2.0" (the
Ethernet models UST-10LX / UTM-30LX-EW speak the same over TCP, port 10940):
- sec. "Data encoding": a value is split into 6-bit groups, most significant first, and each
  group is sent as the character ``group + 0x30``: 2 characters for 12-bit values (MS/GS), 3 for
  18-bit ranges (MD/GD), 4 for the 24-bit millisecond time stamp. The spec's examples: 1234 ->
  ``CB``, 5432 -> ``1Dh``.
- sec. "Check sum": the sum of a line's bytes (without the sum and the LF), its lower 6 bits,
  plus 0x30 (so the status line "00" is followed by ``P``, "99" by ``b``).
- sec. "MD / GD": the command ``MD`` start(4) end(4) cluster(2) interval(1) scans(2) [;tag] LF.
  A reply is the echo, a status line, then for data the 4-character time stamp line and the
  ranges in 64-byte blocks (each block its sum and LF; a value may continue on the next block),
  and an empty line that ends the reply. MD answers "00" first, then one "99" reply per scan.
- sec. "PP": ``NAME:value;sum`` lines (MODL, DMIN, DMAX, ARES, AMIN, AMAX, AFRT, SCAN); the sum
  covers ``NAME:value``. VV and II use the same line form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

LF = b"\n"
BLOCK = 64  # data bytes per line of a data block


class ScipError(ValueError):
    """A malformed SCIP line or reply (bad checksum, bad length, unexpected content)."""


def encode(value: int, n_chars: int) -> bytes:
    if not 0 <= value < 1 << (6 * n_chars):
        raise ScipError(f"{value} does not fit {n_chars} SCIP characters")
    return bytes(((value >> (6 * (n_chars - 1 - i))) & 0x3F) + 0x30 for i in range(n_chars))


def decode(chars: bytes) -> int:
    v = 0
    for c in chars:
        if not 0x30 <= c < 0x70:
            raise ScipError(f"byte {c:#x} is not a SCIP data character")
        v = (v << 6) | (c - 0x30)
    return v


def checksum(data: bytes) -> int:
    return (sum(data) & 0x3F) + 0x30


def line(data: bytes) -> bytes:
    """``data`` followed by its checksum character and LF."""
    return data + bytes([checksum(data)]) + LF


def checked(ln: bytes) -> bytes:
    """The data of a ``data + sum`` line (no LF), or ScipError when the sum does not match."""
    if len(ln) < 2:
        raise ScipError(f"line {ln!r} too short for a checksum")
    if checksum(ln[:-1]) != ln[-1]:
        raise ScipError(f"checksum mismatch in {ln[:20]!r}")
    return ln[:-1]


def encode_values(values: np.ndarray, n_chars: int = 3) -> bytes:
    """Many values at once (vectorised): the encoding of each, concatenated."""
    v = np.asarray(values, dtype=np.int64)
    if v.size and (v.min() < 0 or v.max() >= 1 << (6 * n_chars)):
        raise ScipError(f"values outside 0 .. {(1 << (6 * n_chars)) - 1}")
    shifts = 6 * np.arange(n_chars - 1, -1, -1)
    return (((v[:, None] >> shifts) & 0x3F) + 0x30).astype(np.uint8).tobytes()


def decode_values(data: bytes, n_chars: int = 3) -> np.ndarray:
    """The values of a joined data block (vectorised); int64."""
    if len(data) % n_chars:
        raise ScipError(f"{len(data)} data bytes are not a multiple of {n_chars}")
    a = np.frombuffer(data, np.uint8) - np.uint8(0x30)  # a byte below 0x30 wraps above 0x3F
    if a.size and a.max() > 0x3F:
        raise ScipError("data block holds bytes that are not SCIP characters")
    a = a.reshape(-1, n_chars).astype(np.int64)
    out = a[:, 0]
    for i in range(1, n_chars):
        out = (out << 6) | a[:, i]
    return out


def join_block(lines: list[bytes]) -> bytes:
    """The data of a block's lines (each ``data + sum``), every sum checked at once: all lines
    but the last hold 64 bytes, so the block is a 2-D array (vectorised; a scan is 51 lines)."""
    if not lines:
        return b""
    last = lines[-1]
    if len(last) < 2 or checksum(last[:-1]) != last[-1]:
        raise ScipError("checksum mismatch in the last data line")
    if len(lines) == 1:
        return last[:-1]
    full = b"".join(lines[:-1])
    if len(full) != (len(lines) - 1) * (BLOCK + 1):
        raise ScipError("a data line that is not the last holds other than 64 bytes")
    a = np.frombuffer(full, np.uint8).reshape(-1, BLOCK + 1)
    sums = (a[:, :BLOCK].sum(axis=1, dtype=np.int64) & 0x3F) + 0x30
    if not np.array_equal(sums, a[:, BLOCK]):
        raise ScipError(f"checksum mismatch in data line {int(np.argmax(sums != a[:, BLOCK]))}")
    return a[:, :BLOCK].tobytes() + last[:-1]


def data_block(payload: bytes) -> bytes:
    """Split encoded data into 64-byte lines, each with its sum and LF."""
    return b"".join(line(payload[i : i + BLOCK]) for i in range(0, len(payload), BLOCK))


# -- commands --------------------------------------------------------------------------------------
def md_command(
    start: int,
    end: int,
    cluster: int = 1,
    interval: int = 0,
    scans: int = 0,
    tag: bytes = b"",
    code: bytes = b"MD",
) -> bytes:
    """``MD``/``MS`` continuous scans (scans 0 = until QT); start/end are device steps."""
    if not (
        0 <= start <= end <= 9999 and 1 <= cluster <= 99 and 0 <= interval <= 9 and 0 <= scans <= 99
    ):
        raise ScipError(f"bad {code.decode()} arguments {start} {end} {cluster} {interval} {scans}")
    body = code + b"%04d%04d%02d%d%02d" % (start, end, cluster, interval, scans)
    return body + (b";" + tag if tag else b"") + LF


def gd_command(start: int, end: int, cluster: int = 1, tag: bytes = b"") -> bytes:
    if not (0 <= start <= end <= 9999 and 1 <= cluster <= 99):
        raise ScipError(f"bad GD arguments {start} {end} {cluster}")
    return b"GD%04d%04d%02d" % (start, end, cluster) + (b";" + tag if tag else b"") + LF


@dataclass(frozen=True)
class ScanCommand:
    code: bytes  # b"MD", b"GD"
    start: int
    end: int
    cluster: int
    interval: int = 0
    scans: int = 0
    tag: bytes = b""

    @property
    def beams(self) -> int:
        return (self.end - self.start) // self.cluster + 1

    def echo(self, scans_left: int | None = None) -> bytes:
        """The echo line as the device repeats it (MD: remaining scans in place of the count)."""
        body = self.code + b"%04d%04d%02d" % (self.start, self.end, self.cluster)
        if self.code in (b"MD", b"MS"):
            body += b"%d%02d" % (self.interval, self.scans if scans_left is None else scans_left)
        return body + (b";" + self.tag if self.tag else b"")


def parse_scan_command(echo: bytes) -> ScanCommand:
    """An MD/MS/GD/GS command line (or its echo), without the LF."""
    body, _, tag = echo.partition(b";")
    code = body[:2]
    digits = body[2:]
    try:
        if code in (b"MD", b"MS") and len(digits) == 13:
            return ScanCommand(
                code,
                int(digits[0:4]),
                int(digits[4:8]),
                max(1, int(digits[8:10])),
                int(digits[10:11]),
                int(digits[11:13]),
                tag,
            )
        if code in (b"GD", b"GS") and len(digits) == 10:
            return ScanCommand(
                code, int(digits[0:4]), int(digits[4:8]), max(1, int(digits[8:10])), tag=tag
            )
    except ValueError:
        pass
    raise ScipError(f"not a scan command: {echo[:30]!r}")


# -- replies ---------------------------------------------------------------------------------------
def split_reply(buf: bytes | bytearray) -> tuple[list[bytes] | None, int]:
    """The lines of the first complete reply in ``buf`` (ended by an empty line) and how many bytes
    it used; (None, 0) while incomplete."""
    end = buf.find(b"\n\n")
    if end < 0:
        return None, 0
    return bytes(buf[:end]).split(LF), end + 2


def status_line(status: bytes) -> bytes:
    return line(status)


@dataclass(frozen=True)
class ScanReply:
    command: ScanCommand
    status: bytes  # b"99" data, b"00" accepted, else an error code
    timestamp_ms: int = 0  # 24-bit device clock
    values: np.ndarray | None = None  # ranges [mm], one per cluster


def parse_reply_status(lines: list[bytes]) -> tuple[bytes, bytes]:
    """(echo, status) of any reply; the status line's sum is checked ("0" + "0" -> "P" etc.).
    A status may come without its sum (some error replies): then it is taken as it is."""
    if len(lines) < 2:
        raise ScipError(f"reply of {len(lines)} line(s): {lines!r}"[:80])
    st = lines[1]
    return lines[0], (checked(st) if len(st) == 3 else st)


def parse_scan_reply(lines: list[bytes], n_chars: int = 3) -> ScanReply:
    """A complete MD/GD reply (the lines of ``split_reply``)."""
    echo, status = parse_reply_status(lines)
    cmd = parse_scan_command(echo)
    if status not in (b"99", b"00") or (status == b"00" and cmd.code in (b"MD", b"MS")):
        return ScanReply(cmd, status)
    if len(lines) < 3:
        raise ScipError("scan reply without a time stamp")
    ts = checked(lines[2])
    if len(ts) != 4:
        raise ScipError(f"time stamp of {len(ts)} characters")
    values = decode_values(join_block(lines[3:]), n_chars)
    if len(values) != cmd.beams:
        raise ScipError(f"{len(values)} ranges for a command of {cmd.beams}")
    return ScanReply(cmd, status, decode(ts), values)


_WEIGHTS3 = np.array([4096, 64, 1], np.int32)


def parse_scan_raw(raw: bytes) -> ScanReply:
    """``parse_scan_reply`` for a 3-character data reply given as bytes (the reply up to and with
    its last line's LF): the same checks, in a dozen array operations instead of per-line Python
    work (a 1081-beam scan is 51 lines; the driver runs this 40 times a second)."""
    i1 = raw.find(LF)
    i2 = raw.find(LF, i1 + 1)
    if i2 < 0:
        raise ScipError("reply without a status line")
    cmd = parse_scan_command(raw[:i1])
    st = raw[i1 + 1 : i2]
    status = checked(st) if len(st) == 3 else st
    if status not in (b"99", b"00") or (status == b"00" and cmd.code in (b"MD", b"MS")):
        return ScanReply(cmd, status)
    i3 = raw.find(LF, i2 + 1)
    if i3 < 0:
        raise ScipError("scan reply without a time stamp")
    ts = checked(raw[i2 + 1 : i3])
    if len(ts) != 4:
        raise ScipError(f"time stamp of {len(ts)} characters")
    block = raw[i3 + 1 :]
    n_full = len(block) // (BLOCK + 2)
    if len(block) % (BLOCK + 2) == 0 and n_full:
        n_full -= 1  # the last line is a full one: checked apart like a short one
    a = np.frombuffer(block, np.uint8, count=n_full * (BLOCK + 2)).reshape(n_full, BLOCK + 2)
    last = block[n_full * (BLOCK + 2) : -1]
    sums = (a[:, :BLOCK].sum(axis=1, dtype=np.uint32) & 0x3F) + 0x30
    if (
        (sums != a[:, BLOCK]).any()
        or (a[:, BLOCK + 1] != 0x0A).any()
        or len(last) < 2
        or checksum(last[:-1]) != last[-1]
    ):
        raise ScipError("checksum mismatch in the data block")
    d = np.concatenate((a[:, :BLOCK].reshape(-1), np.frombuffer(last[:-1], np.uint8))) - np.uint8(
        0x30
    )
    if len(d) % 3 or (d.size and d.max() > 0x3F):
        raise ScipError("data block holds bytes that are not SCIP characters, or a partial value")
    values = d.reshape(-1, 3).astype(np.int32) @ _WEIGHTS3
    if len(values) != cmd.beams:
        raise ScipError(f"{len(values)} ranges for a command of {cmd.beams}")
    return ScanReply(cmd, status, decode(ts), values)


def encode_scan_reply(
    cmd: ScanCommand,
    timestamp_ms: int,
    values_mm: np.ndarray,
    scans_left: int | None = None,
    n_chars: int = 3,
) -> bytes:
    status = b"99" if cmd.code in (b"MD", b"MS") else b"00"
    return (
        cmd.echo(scans_left)
        + LF
        + line(status)
        + line(encode(timestamp_ms & 0xFFFFFF, 4))
        + data_block(encode_values(values_mm, n_chars))
        + LF
    )


def encode_simple_reply(echo: bytes, status: bytes) -> bytes:
    return echo + LF + line(status) + LF


def parse_info(lines: list[bytes]) -> dict[str, str]:
    """PP / VV / II reply lines ``NAME:value;sum`` -> {NAME: value} (sums checked)."""
    out: dict[str, str] = {}
    for ln in lines[2:]:
        body, sep, s = ln.rpartition(b";")
        if not sep or len(s) != 1 or checksum(body) != s[0]:
            raise ScipError(f"bad info line {ln[:40]!r}")
        name, _, value = body.partition(b":")
        out[name.decode("ascii", "replace")] = value.decode("ascii", "replace")
    return out


def encode_info(echo: bytes, items: dict[str, str]) -> bytes:
    body = b"".join(
        b"%s:%s;" % (k.encode(), v.encode())
        + bytes([checksum(b"%s:%s" % (k.encode(), v.encode()))])
        + LF
        for k, v in items.items()
    )
    return echo + LF + line(b"00") + body + LF


@dataclass(frozen=True)
class SensorParams:
    """What ``PP`` tells: range limits [mm], angular resolution (steps per turn), the first,
    last and front steps, and the motor speed [rpm]."""

    model: str
    dmin_mm: int
    dmax_mm: int
    ares: int
    amin: int
    amax: int
    afrt: int
    scan_rpm: int

    @classmethod
    def from_info(cls, info: dict[str, str]) -> SensorParams:
        try:
            return cls(
                info.get("MODL", "?"),
                int(info["DMIN"]),
                int(info["DMAX"]),
                int(info["ARES"]),
                int(info["AMIN"]),
                int(info["AMAX"]),
                int(info["AFRT"]),
                int(info["SCAN"]),
            )
        except (KeyError, ValueError) as exc:
            raise ScipError(f"PP reply lacks or garbles {exc}") from None

    def angle_rad(self, step: float) -> float:
        """Angle of a step, counter-clockwise from the front (step AFRT)."""
        return (step - self.afrt) * 2.0 * math.pi / self.ares

    def to_info(self) -> dict[str, str]:
        return {
            "MODL": self.model,
            "DMIN": str(self.dmin_mm),
            "DMAX": str(self.dmax_mm),
            "ARES": str(self.ares),
            "AMIN": str(self.amin),
            "AMAX": str(self.amax),
            "AFRT": str(self.afrt),
            "SCAN": str(self.scan_rpm),
        }
