"""MCAP logs: write then read back; a file cut anywhere (SIGKILL) reads back its complete chunks."""

from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.reader import make_reader

from shared.codec import decode, encode
from shared.mcaplog import LogContents, LogError, McapLogWriter, read_log
from shared.msgs import ALL_MESSAGE_TYPES, LaserScan
from shared.sample_traffic import key_for, sample_message


def _write(path, n=200, flush_every=20, chunk=4096):
    w = McapLogWriter(path, chunk_size=chunk)
    rng = np.random.default_rng(0)
    msgs = []
    for i in range(n):
        typ = ALL_MESSAGE_TYPES[i % len(ALL_MESSAGE_TYPES)]
        m = sample_message(typ, rng, i, stamp_ns=1_000_000 * i + 5)
        key = key_for(typ)
        w.write(
            key,
            encode(m),
            log_time_ns=1_000_000_000 + 1_000_000 * i,
            publish_time_ns=m.header.stamp_ns,
            tag=typ.__struct_config__.tag,
        )
        msgs.append((key, m))
        if flush_every and i % flush_every == flush_every - 1:
            w.flush()
    return w, msgs


def test_round_trip_with_schemas_channels_and_times(tmp_path):
    w, msgs = _write(tmp_path / "a.mcap")
    w.write("liftnav/r1/sensor/scan", b"\xc1garbage", 2_000_000_000, 0, "")
    w.close()
    out = list(read_log(tmp_path / "a.mcap"))
    assert len(out) == len(msgs) + 1
    for (key, m), rec in zip(msgs, out, strict=False):
        assert rec.key == key and rec.tag == m.__struct_config__.tag
        assert decode(rec.data, type(m)) == m
        assert rec.publish_time_ns == m.header.stamp_ns
    assert (
        out[-1].tag == ""
        and out[-1].data == b"\xc1garbage"
        and out[-1].publish_time_ns == 2_000_000_000
    )
    # The standard reader sees one schema per type (jsonschema) and msgpack channels.
    with open(tmp_path / "a.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == {t.__struct_config__.tag for t in ALL_MESSAGE_TYPES}
    assert schemas["LaserScan/1"].encoding == "jsonschema"
    assert "ranges" in json.dumps(json.loads(schemas["LaserScan/1"].data))
    assert {c.message_encoding for c in summary.channels.values()} == {"msgpack"}
    bad = [c for c in summary.channels.values() if c.schema_id == 0]
    assert (
        len(bad) == 1
        and bad[0].topic == "liftnav/r1/sensor/scan"
        and bad[0].metadata["liftnav.undecodable"] == "true"
    )


def test_key_filters(tmp_path):
    w, msgs = _write(tmp_path / "a.mcap")
    w.close()
    scans = list(read_log(tmp_path / "a.mcap", keys=["liftnav/*/sensor/scan"]))
    assert scans and all(r.key == "liftnav/r1/sensor/scan" for r in scans)
    rest = list(read_log(tmp_path / "a.mcap", exclude=["liftnav/r1/**"]))
    assert rest and not any(r.key.startswith("liftnav/r1/") for r in rest)
    assert len(scans) + len(rest) <= len(msgs)


def test_every_truncation_point_reads_back_a_prefix(tmp_path):
    w, msgs = _write(tmp_path / "full.mcap", n=120, flush_every=10, chunk=1 << 20)
    w.flush()
    flushed_size = w.size_bytes
    data = (tmp_path / "full.mcap").read_bytes()[:flushed_size]  # what a SIGKILL leaves: no footer
    prev = -1
    for cut in range(8, len(data) + 1, max(1, len(data) // 150)):
        (tmp_path / "cut.mcap").write_bytes(data[:cut])
        contents = LogContents()
        got = list(read_log(tmp_path / "cut.mcap", contents=contents))
        assert [r.key for r in got] == [k for k, _ in msgs[: len(got)]]  # a prefix, in order
        assert len(got) % 10 == 0  # whole flushed chunks only
        assert len(got) >= prev
        prev = len(got)
    assert prev == 120  # the whole flushed data is read back even without a footer


def test_not_mcap_is_a_clear_error(tmp_path):
    (tmp_path / "x.mcap").write_bytes(b"hello world")
    with pytest.raises(LogError, match="not an MCAP"):
        list(read_log(tmp_path / "x.mcap"))
    with pytest.raises(LogError, match="no such"):
        list(read_log(tmp_path / "none.mcap"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(LogError, match="no .mcap"):
        list(read_log(tmp_path / "empty"))


def test_folder_of_rotated_files_reads_in_order(tmp_path):
    for i in range(3):
        w = McapLogWriter(tmp_path / f"liftnav_{i}.mcap")
        w.write("liftnav/r1/sensor/scan", encode(LaserScan()), 10 + i, 0, "LaserScan/1")
        w.close()
    assert [r.log_time_ns for r in read_log(tmp_path)] == [10, 11, 12]


@pytest.mark.parametrize("compression", ["lz4", "zstd", "none"])
def test_every_chunk_compression_reads_back_with_sequences(tmp_path, compression):
    w = McapLogWriter(tmp_path / "a.mcap", chunk_size=2048, compression=compression)
    payloads = [encode(LaserScan(ranges=np.full(50, i, np.float32))) for i in range(60)]
    for i, p in enumerate(payloads):
        w.write("liftnav/r1/sensor/scan", p, 10 + i, 5 + i, "LaserScan/1")
    w.close()
    out = list(read_log(tmp_path / "a.mcap"))
    assert [r.data for r in out] == payloads
    assert [r.sequence for r in out] == list(range(1, 61))
    assert [(r.log_time_ns, r.publish_time_ns) for r in out] == [(10 + i, 5 + i) for i in range(60)]


def test_a_file_the_writer_never_finished_is_reported_truncated(tmp_path):
    w = McapLogWriter(tmp_path / "a.mcap", chunk_size=1024)
    for i in range(30):
        w.write(
            "liftnav/r1/sensor/scan",
            encode(LaserScan(ranges=np.full(40, i, np.float32))),
            i,
            i,
            "LaserScan/1",
        )
    w.flush()  # every chunk complete on disk, but no summary and no footer yet (as after a SIGKILL)
    (tmp_path / "killed.mcap").write_bytes((tmp_path / "a.mcap").read_bytes())
    w.close()
    for name, torn in (("killed.mcap", True), ("a.mcap", False)):
        contents = LogContents()
        assert len(list(read_log(tmp_path / name, contents=contents))) == 30
        assert contents.truncated == ([str(tmp_path / name)] if torn else [])


def _chunked(path, n_chunks=10, per_chunk=20):
    """A closed file of n_chunks chunks of per_chunk messages each; returns the chunks' offsets."""
    w = McapLogWriter(path, chunk_size=1 << 30)
    offsets = []
    for c in range(n_chunks):
        offsets.append(w.size_bytes)
        for i in range(per_chunk):
            key = f"liftnav/r1/k{(c * per_chunk + i) % 3}"
            w.write(key, bytes([c, i]) * 50, 1_000 + c * per_chunk + i, 0, "")
        w.flush()
    w.close()
    return offsets


@pytest.mark.parametrize("where", ["chunk_data", "chunk_length"])
def test_a_flipped_byte_skips_one_chunk_and_reading_goes_on(tmp_path, where):
    path = tmp_path / "a.mcap"
    offsets = _chunked(path)
    data = bytearray(path.read_bytes())
    at = offsets[4] + (
        200 if where == "chunk_data" else 3
    )  # inside chunk 4's records, or its length field
    data[at] ^= 0x5A
    path.write_bytes(bytes(data))
    contents = LogContents()
    got = list(read_log(path, contents=contents))
    times = [m.log_time_ns - 1_000 for m in got]
    assert times == [t for t in range(200) if not 80 <= t < 100]  # chunk 4 alone is lost
    assert contents.unreadable == 20 and len(contents.corrupt) == 1 and not contents.truncated


def test_log_info_and_cat_read_past_a_corrupt_chunk(tmp_path, capsys):
    from shared.cli import main as liftnav

    path = tmp_path / "a.mcap"
    offsets = _chunked(path)
    data = bytearray(path.read_bytes())
    data[offsets[2] + 150] ^= 0xFF
    path.write_bytes(bytes(data))
    assert liftnav(["log", "info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["messages"] == 180 and info["unreadable_messages"] == 20
    assert liftnav(["log", "cat", str(path)]) == 0
    out, err = capsys.readouterr()
    assert len(out.splitlines()) == 180 and "20 message(s) could not be read" in err
