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
- a metadata record ``liftnav.recorder`` written on a clean close with the recorder's counters.

The reader walks the file record by record (chunks opened in place, indexes skipped), so it needs
neither the summary nor the footer: after a SIGKILL the file reads back up to its last complete
chunk.
"""

from __future__ import annotations

import json
import logging
import struct
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.exceptions import UnsupportedCompressionError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError
from mcap.writer import CompressionType, Writer

from shared.bus import intersects
from shared.codec import TYPES_BY_NAME, json_schema

log = logging.getLogger("liftnav.mcaplog")

PROFILE = "liftnav"
MESSAGE_ENCODING = "msgpack"
SCHEMA_ENCODING = "jsonschema"
UNDECODABLE = "liftnav.undecodable"
RECORDER_METADATA = "liftnav.recorder"
_COMPRESSION = {"lz4": CompressionType.LZ4, "zstd": CompressionType.ZSTD, "none": CompressionType.NONE}


class LogError(ValueError):
    """A log file that cannot be read at all (missing, not MCAP)."""


# ----------------------------------------------------------------------------------------------
class McapLogWriter:
    """Write bus samples to one MCAP file. Not thread-safe: one writer thread owns it."""

    def __init__(self, path: str | Path, *, chunk_size: int = 256 * 1024, compression: str = "lz4") -> None:
        if compression not in _COMPRESSION:
            raise ValueError(f"unknown compression {compression!r}: use one of {', '.join(_COMPRESSION)}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=_COMPRESSION[compression])
        self._writer.start(profile=PROFILE, library="liftnav")
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._seq: dict[int, int] = {}
        self.messages = 0
        self.first_ns = 0
        self.last_ns = 0
        self.closed = False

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
                cid = self._writer.register_channel(key, MESSAGE_ENCODING, self._schema_id(tag), {"liftnav.type": tag})
            else:
                cid = self._writer.register_channel(key, MESSAGE_ENCODING, 0, {UNDECODABLE: "true"})
            self._channels[(key, tag)] = cid
            self._seq[cid] = 0
        return cid

    def write(self, key: str, payload: bytes, log_time_ns: int, publish_time_ns: int, tag: str = "") -> None:
        """Append one sample. ``tag`` is its type tag (``LaserScan/1``), or "" if it did not decode."""
        cid = self._channel_id(key, tag)
        seq = self._seq[cid] = self._seq[cid] + 1
        self._writer.add_message(cid, log_time=log_time_ns, data=payload, publish_time=publish_time_ns or log_time_ns, sequence=seq)
        self.messages += 1
        self.first_ns = self.first_ns or log_time_ns
        self.last_ns = log_time_ns

    def flush(self) -> None:
        """Close the chunk in progress and push it to the OS (survives a SIGKILL, not a power cut)."""
        self._writer.flush()

    @property
    def size_bytes(self) -> int:
        return self._file.tell()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, {k: str(v) for k, v in data.items()})

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._writer.finish()
            self._file.close()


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
    ``contents.truncated``; a file that is not MCAP at all raises LogError.
    """
    contents = contents if contents is not None else LogContents()
    for path in log_files(paths):
        contents.files.append(str(path))
        yield from _read_one(path, keys, exclude, contents)


def _read_one(path: Path, keys: list[str] | None, exclude: list[str] | None, contents: LogContents) -> Iterator[LogMessage]:
    channels: dict[int, Channel] = {}
    schemas: dict[int, Schema] = {}
    with open(path, "rb") as f:
        if f.read(8)[:5] != b"\x89MCAP":
            raise LogError(f"{path}: not an MCAP file")
        f.seek(0)
        records = _file_records(f)
        while True:
            try:
                rec = next(records)
            except StopIteration:
                return
            except Exception as exc:  # noqa: BLE001 - any torn record ends the readable part
                log.debug("%s: stops at a torn record (%s: %s)", path, type(exc).__name__, exc)
                contents.truncated.append(str(path))
                return
            if isinstance(rec, tuple):  # a message record of a chunk
                ch = channels.get(rec[0])
                if ch is None or not _select(ch.topic, keys, exclude):
                    continue
                tag = schemas[ch.schema_id].name if ch.schema_id in schemas else ""
                yield LogMessage(ch.topic, rec[2], rec[3], tag, rec[4], rec[1], str(path))
            elif isinstance(rec, Message):
                ch = channels.get(rec.channel_id)
                if ch is None or not _select(ch.topic, keys, exclude):
                    continue
                tag = schemas[ch.schema_id].name if ch.schema_id in schemas else ""
                yield LogMessage(ch.topic, rec.log_time, rec.publish_time, tag, bytes(rec.data), rec.sequence, str(path))
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Metadata):
                contents.metadata.append((rec.name, dict(rec.metadata)))


_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log, publish time
_RECORD_LIMIT = 1 << 32  # a record claiming more is a torn or corrupt length
_PARSED = {Opcode.CHANNEL: Channel, Opcode.SCHEMA: Schema, Opcode.METADATA: Metadata}


class TornRecord(ValueError):
    """A record cut short by the end of the file."""


def _file_records(f) -> Iterator:
    """The records of an open MCAP file after its magic, chunks opened in place; indexes and the
    summary are skipped (read_log needs neither). A chunk's messages come out as tuples
    (channel id, sequence, log time, publish time, data): one struct per message is several times
    faster than mcap's record classes, which stay for channels, schemas, metadata and chunks."""
    f.seek(8)
    while True:
        head = f.read(9)
        if not head:
            raise TornRecord("the file ends without its footer")  # the writer never finished it
        if len(head) < 9:
            raise TornRecord("record header cut short")
        opcode, length = head[0], int.from_bytes(head[1:], "little")
        if length > _RECORD_LIMIT:
            raise TornRecord(f"record length {length}")
        if opcode == Opcode.FOOTER:
            return
        if opcode not in (Opcode.CHUNK, Opcode.MESSAGE) and opcode not in _PARSED:
            f.seek(length, 1)  # message indexes, statistics, the summary: not needed here
            continue
        body = f.read(length)
        if len(body) < length:
            raise TornRecord(f"record of {length} bytes cut short at {len(body)}")
        stream = ReadDataStream(BytesIO(body))
        if opcode == Opcode.CHUNK:
            yield from _chunk_records(Chunk.read(stream))
        elif opcode == Opcode.MESSAGE:
            yield Message.read(stream, length)
        else:
            yield _PARSED[opcode].read(stream)


def _chunk_records(chunk: Chunk) -> Iterator:
    data = _chunk_data(chunk)
    view = memoryview(data)
    pos, end, head = 0, len(data), _MESSAGE_HEAD.size
    while pos < end:
        opcode, length = data[pos], int.from_bytes(view[pos + 1:pos + 9], "little")
        body = pos + 9
        if opcode == Opcode.MESSAGE:
            _, _, cid, seq, log_ns, pub_ns = _MESSAGE_HEAD.unpack_from(data, pos)
            yield (cid, seq, log_ns, pub_ns, bytes(view[pos + head:body + length]))
        elif opcode in (Opcode.CHANNEL, Opcode.SCHEMA):
            stream = ReadDataStream(BytesIO(view[body:body + length]))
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
        raise CRCValidationError(expected=chunk.uncompressed_crc, actual=zlib.crc32(data), record=chunk)
    return data
