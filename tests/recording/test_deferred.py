"""The deferring recorder (``Recorder(defer=True)``) and the file layout of its fast MCAP writer:
a recording that is not kept leaves nothing, one that is kept is complete, the memory it holds
is bounded, a critical event is on disk at once; every message index points at its message."""

from __future__ import annotations

import io
import struct
import time
from pathlib import Path

import zstandard
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Chunk, ChunkIndex, MessageIndex
from mcap.stream_reader import StreamReader

from groundstation.recording import FlightLog, Recorder
from groundstation.recording.mcap_writer import FastWriter
from tests.recording.util import declare_log_blocks, emit, prefix_counts, read_raw, sequence_gaps

N = 3000


def _fill(rec: Recorder, n: int = N) -> None:
    rec.start()
    declare_log_blocks(rec)
    t0 = rec.timebase.now_ns()
    for k in range(n):
        assert emit(rec, k, t0 + k * 1_000_000)


def test_a_deferred_recording_not_kept_leaves_no_file(tmp_path: Path):
    rec = Recorder(tmp_path, "not kept", defer=True)
    _fill(rec)
    time.sleep(0.05)  # the writer has taken the queue: it holds, it does not write
    assert rec.stats.written <= 1  # the first self-report, written at the start
    assert rec.close("completed", keep=False) is None
    assert list(tmp_path.iterdir()) == []


def test_a_deferred_recording_kept_is_complete(tmp_path: Path):
    rec = Recorder(tmp_path, "kept", defer=True)
    _fill(rec)
    final = rec.close("failed", keep=True)
    assert final is not None and final.exists(), rec.stats.error
    summary, messages = read_raw(final)
    assert summary.statistics.message_count == rec.stats.written
    assert sequence_gaps(messages) == {}
    with FlightLog(final) as log:
        counts = log.message_counts()
        for topic, n in prefix_counts(N).items():
            assert counts.get(topic, 0) == n, topic
        assert log.metadata()["flight_end"]["reason"] == "failed"


def test_a_deferring_recorder_holds_at_most_its_limit(tmp_path: Path):
    rec = Recorder(tmp_path, "long", defer=True, defer_limit=500)
    rec.start()
    declare_log_blocks(rec)
    t0 = rec.timebase.now_ns()
    for k in range(N):
        emit(rec, k, t0 + k * 1_000_000)
        assert len(rec._held) <= 500
    deadline = time.monotonic() + 10.0
    while rec.stats.written < N - 500 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert rec.stats.written >= N - 500  # past the limit it writes
    final = rec.close("completed")
    assert final is not None
    _, messages = read_raw(final)
    assert sequence_gaps(messages) == {}


def test_a_critical_event_writes_what_a_deferring_recorder_holds(tmp_path: Path):
    rec = Recorder(tmp_path, "estop", defer=True)
    _fill(rec, 200)
    rec.emergency_stop("test", "operator")
    deadline = time.monotonic() + 10.0
    while rec.stats.fsyncs < 1 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert rec.stats.written >= 200 and rec.stats.fsyncs >= 1
    assert rec.close("estop") is not None


def test_a_live_recording_not_kept_is_deleted(tmp_path: Path):
    rec = Recorder(tmp_path, "live")
    _fill(rec, 100)
    assert rec.close("completed", keep=False) is None
    assert list(tmp_path.iterdir()) == []


def _writer_file(n_channels: int = 3, n: int = 5000) -> bytes:
    out = io.BytesIO()
    w = FastWriter(out, chunk_size=16 * 1024)
    w.start(library="test")
    sid = w.register_schema("s", "jsonschema", b"{}")
    cids = [w.register_channel(f"/t{i}", "json", sid) for i in range(n_channels)]
    for k in range(n):
        w.add_message(cids[k % n_channels], 1000 + 7 * k, b'{"k":%d}' % k, 1000 + 7 * k, k)
        if k == n // 2:
            w.add_metadata("mid", {"k": str(k)})
            w.flush()
    w.add_attachment(5, 5, "a.txt", "text/plain", b"hello")
    w.finish()
    return out.getvalue()


def test_the_fast_writer_file_reads_with_and_without_its_summary():
    data = _writer_file()
    seeking = [(c.topic, m.log_time, m.data) for _, c, m in
               make_reader(io.BytesIO(data)).iter_messages()]
    streamed = [(c.topic, m.log_time, m.data) for _, c, m in
                NonSeekingReader(io.BytesIO(data)).iter_messages()]
    assert len(seeking) == 5000 and seeking == streamed
    list(StreamReader(io.BytesIO(data), validate_crcs=True).records)  # chunk and summary CRCs
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == 5000
    assert sum(summary.statistics.channel_message_counts.values()) == 5000
    assert summary.statistics.chunk_count == len(summary.chunk_indexes)
    assert len(summary.attachment_indexes) == 1 and len(summary.metadata_indexes) == 1


def test_every_message_index_points_at_its_message():
    data = _writer_file()
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None
    checked = 0
    for ci in summary.chunk_indexes:
        assert isinstance(ci, ChunkIndex)
        chunk = next(iter(StreamReader(io.BytesIO(data[ci.chunk_start_offset:
                                                       ci.chunk_start_offset + ci.chunk_length]),
                                       skip_magic=True, emit_chunks=True).records))
        assert isinstance(chunk, Chunk)
        raw = zstandard.ZstdDecompressor().decompress(chunk.data, ci.uncompressed_size)
        for cid, offset in ci.message_index_offsets.items():
            index = next(iter(StreamReader(io.BytesIO(data[offset:]), skip_magic=True).records))
            assert isinstance(index, MessageIndex) and index.channel_id == cid
            for log_time, at in index.records:
                opcode, _, channel, _, t = struct.unpack_from("<BQHIQ", raw, at)
                assert (opcode, channel, t) == (0x05, cid, log_time)
                checked += 1
    assert checked == 5000
