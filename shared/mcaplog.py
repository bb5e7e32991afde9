"""MCAP logs of bus traffic: a writer that registers one schema per message type and one channel
per key, and a reader that tolerates a truncated file (no footer, no summary, a torn last chunk).

Layout of a liftnav log (the foxglove/mcap conventions):

- message encoding ``msgpack`` (the bus payload bytes, unchanged);
- one schema per message type, named by its tag (``LaserScan/1``), schema encoding
  ``jsonschema``, data = ``codec.json_schema(Type)`` as JSON;
- one channel per key (topic = the key); a payload that does not decode goes to a second channel
  of that key with no schema (``schema_id`` 0) and metadata ``liftnav.undecodable: "true"``;
- log time = when the recorder received the sample, publish time = the message's header stamp
  (the log time when there is none);
- metadata records ``liftnav.recorder`` with the recorder's counters, written as it goes and
  on a clean close (the last one holds the latest counts).

The writer builds each chunk in memory and hands it to the file in one go (``flush``), so it
knows exactly which messages reached the file; after a failed write it truncates the file back
to its last complete chunk (``abandon``) and says which messages were lost.

The reader walks the file record by record, so it needs neither the summary nor the footer:
after a SIGKILL the file reads back up to its last complete chunk. A chunk that fails its CRC
or does not parse (a flipped byte) is skipped, the messages its index lists are counted in
``LogContents.unreadable``, and reading goes on with the next intact chunk.
"""

from __future__ import annotations

import io
import json
import logging
import os
import struct
import zlib
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.exceptions import UnsupportedCompressionError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, MessageIndex, Metadata, Schema
from mcap.stream_reader import CRCValidationError, breakup_chunk
from mcap.writer import CompressionType, Writer

from shared.bus import intersects
from shared.codec import TYPES_BY_NAME, json_schema

log = logging.getLogger("liftnav.mcaplog")

PROFILE = "liftnav"
MESSAGE_ENCODING = "msgpack"
SCHEMA_ENCODING = "jsonschema"
UNDECODABLE = "liftnav.undecodable"
RECORDER_METADATA = "liftnav.recorder"
_COMPRESSION = {
    "lz4": CompressionType.LZ4,
    "zstd": CompressionType.ZSTD,
    "none": CompressionType.NONE,
}


class LogError(ValueError):
    """A log file that cannot be read at all (missing, not MCAP)."""


# ----------------------------------------------------------------------------------------------
class _Sink:
    """What the mcap Writer writes into: a memory buffer ``McapLogWriter`` hands to the file."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.offset = 0  # bytes already in the file

    def write(self, data: bytes) -> int:
        self.buf += data
        return len(data)

    def tell(self) -> int:
        return self.offset + len(self.buf)

    def flush(self) -> None:
        pass


class McapLogWriter:
    """Write bus samples to one MCAP file. Not thread-safe: one writer thread owns it.

    Nothing touches the disk but ``flush``, ``add_metadata`` and ``close`` (and the constructor,
    for the file header); each raises OSError when the disk does, after which ``abandon()``
    truncates the file to its last complete chunk and returns the lost messages per key.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_size: int = 256 * 1024,
        compression: str = "lz4",
        fsync: bool = False,
        exclusive: bool = False,
    ) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(
                f"unknown compression {compression!r}: use one of {', '.join(_COMPRESSION)}"
            )
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.chunk_size = chunk_size
        self.fsync = fsync
        flags = os.O_WRONLY | os.O_CREAT | (os.O_EXCL if exclusive else os.O_TRUNC)
        self._fd = os.open(self.path, flags, 0o644)
        self._good_size = 0  # the file up to here holds whole records
        self._sink = _Sink()
        # The chunk is ours to close (flush), never the library's in the middle of add_message.
        self._writer = Writer(self._sink, chunk_size=1 << 62, compression=_COMPRESSION[compression])  # type: ignore[arg-type]
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._seq: dict[int, int] = {}
        self.pending: Counter[str] = Counter()  # messages per key not yet in the file
        self._pending_bytes = 0
        self.messages = 0
        self.first_ns = 0
        self.last_ns = 0
        self.closed = False
        try:
            self._writer.start(profile=PROFILE, library="liftnav")
            self._drain()
        except OSError:
            self.abandon()
            raise

    def _schema_id(self, tag: str) -> int:
        sid = self._schemas.get(tag)
        if sid is None:
            typ = TYPES_BY_NAME[tag.split("/")[0]]
            data = json.dumps(json_schema(typ), separators=(",", ":")).encode()
            sid = self._writer.register_schema(name=tag, encoding=SCHEMA_ENCODING, data=data)
            self._schemas[tag] = sid
        return sid

    def _channel_id(self, key: str, tag: str) -> int:
        cid = self._channels.get((key, tag))
        if cid is None:
            if tag:
                cid = self._writer.register_channel(
                    key, MESSAGE_ENCODING, self._schema_id(tag), {"liftnav.type": tag}
                )
            else:
                cid = self._writer.register_channel(key, MESSAGE_ENCODING, 0, {UNDECODABLE: "true"})
            self._channels[(key, tag)] = cid
            self._seq[cid] = 0
        return cid

    def write(
        self, key: str, payload: bytes, log_time_ns: int, publish_time_ns: int, tag: str = ""
    ) -> Counter[str]:
        """Append one sample. ``tag`` is its type tag (``LaserScan/1``), or "" if it did not decode.
        Once the chunk is ``chunk_size`` full it is flushed; returns what that flush wrote."""
        self.pending[key] += 1
        self._pending_bytes += len(payload)
        cid = self._channel_id(key, tag)
        seq = self._seq[cid] = self._seq[cid] + 1
        self._writer.add_message(
            cid,
            log_time=log_time_ns,
            data=payload,
            publish_time=publish_time_ns or log_time_ns,
            sequence=seq,
        )
        self.messages += 1
        self.first_ns = self.first_ns or log_time_ns
        self.last_ns = log_time_ns
        return self.flush() if self._pending_bytes >= self.chunk_size else Counter()

    def flush(self) -> Counter[str]:
        """Close the chunk in progress and hand it to the OS (fsync'ed with ``fsync``): it then
        survives a SIGKILL. Returns the messages per key that reached the file."""
        self._writer.flush()
        self._drain()
        done, self.pending, self._pending_bytes = self.pending, Counter(), 0
        return done

    def _drain(self) -> None:
        view = memoryview(self._sink.buf)
        while view:
            n = os.write(self._fd, view)
            self._sink.offset += n
            view = view[n:]
        del view
        self._sink.buf.clear()
        self._good_size = self._sink.offset
        if self.fsync:
            os.fsync(self._fd)

    @property
    def size_bytes(self) -> int:
        return self._sink.tell()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record, in the file at once (after the chunk in progress, flushed first)."""
        self.flush()
        self._writer.add_metadata(name, {k: str(v) for k, v in data.items()})
        self._drain()

    def close(self) -> Counter[str]:
        """Write the last chunk and the summary; returns what the last chunk held."""
        if self.closed:
            return Counter()
        done = self.flush()
        self._writer.finish()
        self._drain()
        self.closed = True
        os.close(self._fd)
        return done

    def abandon(self) -> Counter[str]:
        """After a failed write: cut the file back to its last complete record, close it without a
        summary (it reads back like a SIGKILLed file) and return the lost messages per key."""
        lost, self.pending, self._pending_bytes = self.pending, Counter(), 0
        if not self.closed:
            self.closed = True
            try:
                os.ftruncate(self._fd, self._good_size)
            except OSError as exc:  # a device that cannot be truncated (/dev/full)
                log.debug("%s: cannot truncate after a failed write: %s", self.path, exc)
            try:
                os.close(self._fd)
            except OSError as exc:
                log.debug("%s: close after a failed write: %s", self.path, exc)
            if self._good_size == 0:  # not even the header made it: leave no non-MCAP file behind
                try:
                    self.path.unlink()
                except OSError as exc:
                    log.debug("%s: cannot remove the empty file: %s", self.path, exc)
        return lost


# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LogMessage:
    """One recorded sample."""

    key: str
    log_time_ns: int
    publish_time_ns: int
    tag: str  # "LaserScan/1", or "" for a payload recorded as undecodable
    data: bytes
    sequence: int = 0
    file: str = ""


@dataclass
class LogContents:
    """What a (possibly truncated) read found besides the messages."""

    files: list[str] = field(default_factory=list)
    truncated: list[str] = field(default_factory=list)  # files whose end was torn off
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    metadata_by_file: list[tuple[str, str, dict[str, str]]] = field(default_factory=list)
    corrupt: list[str] = field(default_factory=list)  # "file@offset: what was skipped"
    unreadable: int = 0  # messages known to be in skipped chunks (from their message indexes)


def log_files(paths: str | Path | Iterable[str | Path]) -> list[Path]:
    """The .mcap files named by ``paths`` (files, or folders holding rotated files), in order."""
    if isinstance(paths, (str, Path)):
        paths = [paths]
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(p.glob("*.mcap"))
            if not found:
                raise LogError(f"{p}: folder holds no .mcap files")
            out.extend(found)
        elif p.is_file():
            out.append(p)
        else:
            raise LogError(f"{p}: no such log file or folder")
    return out


def _select(key: str, keys: list[str] | None, exclude: list[str] | None) -> bool:
    if keys and not any(intersects(key, k) for k in keys):
        return False
    return not (exclude and any(intersects(key, k) for k in exclude))


def read_log(
    paths: str | Path | Iterable[str | Path],
    *,
    keys: list[str] | None = None,
    exclude: list[str] | None = None,
    contents: LogContents | None = None,
) -> Iterator[LogMessage]:
    """Messages of the logs in file order (log-time order within a recorder's file).

    ``keys`` / ``exclude`` are key expressions (``liftnav/r1/sensor/*``). A file whose end is
    torn (SIGKILL) yields everything up to its last complete record and is listed in
    ``contents.truncated``; a corrupt chunk in the middle is skipped (``contents.corrupt``,
    ``contents.unreadable``) and reading goes on after it; a file that is not MCAP at all
    raises LogError.
    """
    contents = contents if contents is not None else LogContents()
    for path in log_files(paths):
        contents.files.append(str(path))
        yield from _read_one(path, keys, exclude, contents)


_OPCODES = {int(op) for op in Opcode}
_SCAN_BLOCK = 1 << 20


def _read_one(
    path: Path, keys: list[str] | None, exclude: list[str] | None, contents: LogContents
) -> Iterator[LogMessage]:
    with open(path, "rb") as f:
        if f.read(8)[:5] != b"\x89MCAP":
            raise LogError(f"{path}: not an MCAP file")
        size = os.fstat(f.fileno()).st_size
        channels, schemas, total = _summary_tables(f)
        tally = _Tally()
        for rec in _records(f, size, str(path), contents, tally):
            if isinstance(rec, tuple):  # a message record of a chunk
                ch = channels.get(rec[0])
                if ch is None:  # its channel was defined in a skipped chunk
                    tally.unreadable += 1
                    continue
                tally.read += 1
                if not _select(ch.topic, keys, exclude):
                    continue
                tag = schemas[ch.schema_id].name if ch.schema_id in schemas else ""
                yield LogMessage(ch.topic, rec[2], rec[3], tag, rec[4], rec[1], str(path))
            elif isinstance(rec, Message):
                ch = channels.get(rec.channel_id)
                if ch is None:  # its channel was defined in a skipped chunk
                    tally.unreadable += 1
                    continue
                tally.read += 1
                if not _select(ch.topic, keys, exclude):
                    continue
                tag = schemas[ch.schema_id].name if ch.schema_id in schemas else ""
                yield LogMessage(
                    ch.topic,
                    rec.log_time,
                    rec.publish_time,
                    tag,
                    bytes(rec.data),
                    rec.sequence,
                    str(path),
                )
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Metadata):
                contents.metadata.append((rec.name, dict(rec.metadata)))
                contents.metadata_by_file.append((str(path), rec.name, dict(rec.metadata)))
        # A closed file counts its messages: what was not read is unreadable, indexes or not.
        contents.unreadable += (
            max(tally.unreadable, total - tally.read) if total is not None else tally.unreadable
        )


@dataclass
class _Tally:
    read: int = 0
    unreadable: int = 0


def _summary_tables(f) -> tuple[dict[int, Channel], dict[int, Schema], int | None]:
    """Channels, schemas and the message count from the summary of a cleanly closed file (so that
    messages after a skipped chunk keep their channel); empty and None for a file without one."""
    from mcap.reader import make_reader

    try:
        f.seek(0)
        summary = make_reader(f).get_summary()
    except Exception as exc:  # noqa: BLE001 - no usable summary: the records carry the tables
        log.debug("no summary: %s", exc)
        summary = None
    f.seek(8)
    if summary is None:
        return {}, {}, None
    total = summary.statistics.message_count if summary.statistics is not None else None
    return dict(summary.channels), dict(summary.schemas), total


def _records(f, size: int, path: str, contents: LogContents, tally: _Tally) -> Iterator[object]:
    """The records of the data section, a chunk's records in its place. A record that does not
    frame (torn end, flipped length) makes the reader look for the next intact chunk."""
    pos, skipped_chunk = 8, False
    while pos + 9 <= size:
        f.seek(pos)
        head = f.read(9)
        opcode, length = head[0], int.from_bytes(head[1:], "little")
        end = pos + 9 + length
        rec = _parse(opcode, f.read(length)) if opcode in _OPCODES and end <= size else None
        if rec is None:
            nxt = _next_chunk(f, pos + 1, size)
            if nxt is None:
                contents.truncated.append(path)
                return
            contents.corrupt.append(f"{path}@{pos}: {nxt - pos} unreadable bytes skipped")
            pos, skipped_chunk = nxt, True
            continue
        if isinstance(rec, Chunk):
            try:
                inner = list(_chunk_records(rec))
            except Exception as exc:  # noqa: BLE001 - a bad CRC, a bad lz4 frame, a torn inner record
                contents.corrupt.append(
                    f"{path}@{pos}: chunk skipped ({type(exc).__name__}: {exc})"
                )
                pos, skipped_chunk = end, True
                continue
            skipped_chunk = False
            yield from inner
        elif isinstance(rec, MessageIndex):
            if skipped_chunk:  # the index of a skipped chunk says how many messages it held
                tally.unreadable += len(rec.records)
        elif opcode == Opcode.FOOTER:
            return
        else:
            yield rec
        pos = end
    contents.truncated.append(
        path
    )  # the file ends without its footer: the writer never finished it


def _parse(opcode: int, body: bytes) -> object:
    """One top-level record from its body; None if it does not parse."""
    stream = ReadDataStream(io.BytesIO(body))
    try:
        if opcode == Opcode.CHUNK:
            return Chunk.read(stream)
        if opcode == Opcode.MESSAGE_INDEX:
            return MessageIndex.read(stream)
        if opcode in (Opcode.CHANNEL, Opcode.SCHEMA, Opcode.METADATA, Opcode.MESSAGE):
            reader = {
                Opcode.CHANNEL: Channel,
                Opcode.SCHEMA: Schema,
                Opcode.METADATA: Metadata,
            }.get(opcode)
            return reader.read(stream) if reader is not None else Message.read(stream, len(body))
    except Exception as exc:  # noqa: BLE001 - whatever a damaged body makes the parser raise
        log.debug("record %#x does not parse: %s", opcode, exc)
        return None
    return opcode  # a record the reader does not need (index, statistics, ...): framing is all


def _next_chunk(f, start: int, size: int) -> int | None:
    """Offset of the next chunk at or after ``start`` that frames, parses and passes its CRC."""
    pos = start
    while pos < size:
        f.seek(pos)
        block = f.read(_SCAN_BLOCK)
        i = block.find(b"\x06")
        while i >= 0:
            if _chunk_at(f, pos + i, size):
                return pos + i
            i = block.find(b"\x06", i + 1)
        pos += len(block)
    return None


def _chunk_at(f, pos: int, size: int) -> bool:
    f.seek(pos + 1)
    length = int.from_bytes(f.read(8), "little")
    if pos + 9 + length > size or length < 36:
        return False
    rec = _parse(Opcode.CHUNK, f.read(length))
    if (
        not isinstance(rec, Chunk)
        or rec.compression not in ("", "lz4", "zstd")
        or not rec.uncompressed_crc
    ):
        return False
    try:
        breakup_chunk(rec, validate_crc=True)
    except Exception:  # noqa: BLE001 - not a chunk after all
        return False
    return True


_MESSAGE_HEAD = struct.Struct(
    "<BQHIQQ"
)  # opcode, record length, channel, sequence, log, publish time


def _chunk_records(chunk: Chunk) -> Iterator:
    """A chunk's records; messages as tuples (channel id, sequence, log time, publish time, data):
    one struct per message is several times faster than mcap's record classes."""
    data = _chunk_data(chunk)
    view = memoryview(data)
    pos, end, head = 0, len(data), _MESSAGE_HEAD.size
    while pos < end:
        opcode, length = data[pos], int.from_bytes(view[pos + 1 : pos + 9], "little")
        body = pos + 9
        if body + length > end:
            raise ValueError(f"a record of {length} bytes overruns its chunk")
        if opcode == Opcode.MESSAGE:
            _, _, cid, seq, log_ns, pub_ns = _MESSAGE_HEAD.unpack_from(data, pos)
            yield (cid, seq, log_ns, pub_ns, bytes(view[pos + head : body + length]))
        elif opcode in (Opcode.CHANNEL, Opcode.SCHEMA):
            stream = ReadDataStream(io.BytesIO(view[body : body + length]))
            yield (Channel if opcode == Opcode.CHANNEL else Schema).read(stream)
        pos = body + length


def _chunk_data(chunk: Chunk) -> bytes:
    if chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "zstd":
        import zstandard

        data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
    elif chunk.compression:
        raise UnsupportedCompressionError(chunk.compression)
    else:
        data = bytes(chunk.data)
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise CRCValidationError(
            expected=chunk.uncompressed_crc, actual=zlib.crc32(data), record=chunk
        )
    return data
