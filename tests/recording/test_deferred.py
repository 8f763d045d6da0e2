"""The deferring recorder (``Recorder(defer=True)``) and the file layout of its fast MCAP writer:
a recording that is not kept leaves nothing, one that is kept is complete, the memory it holds
is bounded, a critical event is on disk at once; every message index points at its message."""

from __future__ import annotations

import time
from pathlib import Path

from groundstation.recording import FlightLog, Recorder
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
