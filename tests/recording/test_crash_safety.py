"""Crash safety: a recording process killed with SIGKILL at random moments leaves a ``.part``
that ``recover()`` turns into a valid, indexed file holding every message older than ~1.5 s
(the recorder flushes every 1 s); unfinished files are refused by ``FlightLog`` and listed by
``find_leftovers``.

The kill moments are random (stratified over 0.3–3 s so that early and late kills are both
covered); set ``GS_KILL_SEED`` to replay a run, the seed is in every failure message.
"""

from __future__ import annotations

import os
import queue
import random
import shutil
import signal
import subprocess
import threading
import time
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader

from groundstation.recording import (
    FlightLog,
    PartialRecordingError,
    Recorder,
    find_leftovers,
    recover,
)
from tests.recording.util import (
    MISSION_TEXT,
    RECORDER_TOPIC,
    ROOT,
    child_command,
    declare_log_blocks,
    dotted_keys,
    emit,
    prefix_counts,
    read_raw,
    sequence_gaps,
    validation_errors,
)

SEED = int(os.environ.get("GS_KILL_SEED") or random.SystemRandom().randrange(2**31))
MOMENTS = 4
EARLIEST_S, LATEST_S = 0.3, 3.0
SAFE_AGE_S = 1.5
"""Messages queued this long before the kill must survive it (flush period 1 s + margin)."""


def kill_delay(i: int) -> float:
    width = (LATEST_S - EARLIEST_S) / MOMENTS
    return EARLIEST_S + width * (i + random.Random(SEED * 31 + i).random())


# The child records the mix at ~1000 msg/s with real clock times. Every 0.25 s it prints
# "Q <monotonic s> <messages queued> <dropped> <stats.written> <stats.flushes>" (written is
# read before flushes: every message counted in it was handed to the writer before any flush
# that the flush count does not yet include).
CHILD = """
import time
from groundstation.recording import Recorder
from tests.recording.util import MISSION_TEXT, declare_log_blocks, emit

rec = Recorder(sys.argv[1], "crash test", mission_text=MISSION_TEXT)
part = rec.start()
declare_log_blocks(rec)
print("PART", part, flush=True)
k = queued = 0
t0 = next_report = time.monotonic()
while True:
    due = int((time.monotonic() - t0) * 1000) + 1
    while k < due:
        if emit(rec, k, rec.timebase.now_ns()):
            queued += 1
        k += 1
    now = time.monotonic()
    if now >= next_report:
        written = rec.stats.written
        flushes = rec.stats.flushes
        print("Q", repr(now), queued, rec.stats.dropped, written, flushes, flush=True)
        next_report += 0.25
    time.sleep(0.001)
"""


def _reader(stream, lines: queue.Queue) -> None:
    for line in stream:
        lines.put(line.split())
    lines.put(None)


def run_and_kill(log_dir: Path, delay_s: float) -> tuple[Path, float, list[list[str]], str]:
    """Start the child, SIGKILL it ``delay_s`` after it started recording; returns the part
    path, the kill time (monotonic) and the child's report lines."""
    proc = subprocess.Popen(
        child_command(CHILD, log_dir), cwd=ROOT, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
    )
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=_reader, args=(proc.stdout, lines), daemon=True).start()
    try:
        first = lines.get(timeout=60)
        assert first and first[0] == "PART", (first, proc.stderr.read() if first is None else "")
        part = Path(first[1])
        kill_at = time.monotonic() + delay_s
        reports: list[list[str]] = []
        while (left := kill_at - time.monotonic()) > 0:
            try:
                line = lines.get(timeout=left)
            except queue.Empty:
                break
            assert line is not None, f"child died early: {proc.stderr.read()}"
            reports.append(line)
        assert proc.poll() is None, f"child exited early: {proc.stderr.read()}"
        t_kill = time.monotonic()
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=30)
    while (line := lines.get(timeout=30)) is not None:  # printed before the kill
        reports.append(line)
    stderr = proc.stderr.read() if proc.stderr else ""
    assert proc.returncode == -signal.SIGKILL, (proc.returncode, stderr)
    return part, t_kill, [r for r in reports if r and r[0] == "Q"], stderr


@pytest.mark.parametrize("moment", range(MOMENTS))
def test_a_killed_recording_is_recovered_up_to_the_last_flush(tmp_path: Path, moment: int):
    delay = kill_delay(moment)
    why = f"GS_KILL_SEED={SEED}, killed {delay:.2f} s after start"
    part, t_kill, reports, stderr = run_and_kill(tmp_path, delay)
    if stderr.strip():
        why += f"; child stderr: {stderr[-1000:]}"
    assert part.parent == tmp_path and part.name.endswith(".mcap.part"), why
    assert find_leftovers(tmp_path) == [part], why
    with pytest.raises(PartialRecordingError):
        FlightLog(part)
    assert all(r[3] == "0" for r in reports), (why, "the child dropped messages", reports)

    result = recover(part)

    # the output is a normal, finished, indexed file; the .part went to corrupt/
    assert result.source == part and result.output.exists(), why
    assert result.output.name == part.name[: -len(".part")]
    assert not part.exists() and (tmp_path / "corrupt" / part.name).exists(), why
    assert find_leftovers(tmp_path) == [], why
    with open(result.output, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        n_read = sum(1 for _ in reader.iter_messages())
    assert summary is not None and summary.statistics.message_count == result.messages, why
    assert n_read == result.messages, why
    with FlightLog(result.output) as log:
        meta = log.metadata()
        counts = log.message_counts()
        attachments = log.attachments()
    assert meta["recovery"] == {
        "source": part.name, "messages_kept": str(result.messages),
        "channels_kept": str(result.channels), "stopped_because": result.stopped_because,
        "chunks_lost": "0", "tool": meta["recovery"]["tool"],
    }, why
    assert meta["flight"]["mission"] == "crash test" and "flight_end" not in meta, why
    assert attachments["mission.yaml"] == MISSION_TEXT.encode(), why
    assert sum(counts.values()) == result.messages, why

    summary, messages = read_raw(result.output)
    assert validation_errors(summary, messages) == [], why
    assert [k for m in messages for k in dotted_keys(m.data)] == [], why
    assert sequence_gaps(messages) == {}, why
    assert all(m.publish_time == m.log_time for m in messages), why
    assert counts[RECORDER_TOPIC] >= 1, why  # the first self-report is written at start

    # what was kept is exactly the first M messages the child queued, in order …
    kept = Counter(m.topic for m in messages if m.topic != RECORDER_TOPIC)
    m_kept = sum(kept.values())
    assert kept == prefix_counts(m_kept), why
    # … and M covers every message queued more than SAFE_AGE_S before the kill
    old = [int(r[2]) for r in reports if float(r[1]) <= t_kill - SAFE_AGE_S]
    must_keep = max(old, default=0)
    assert m_kept >= must_keep, (why, m_kept, must_keep, reports)
    # … and every message the writer had before the last flush the child saw
    last_flushes = int(reports[-1][5]) if reports else 0
    before_flush = max((int(r[4]) for r in reports if int(r[5]) < last_flushes), default=0)
    assert result.messages >= before_flush, (why, result.messages, before_flush, reports)
    if delay > 2.0:
        assert must_keep > 0 and before_flush > 0, (why, reports)


def test_an_unfinished_file_is_refused_by_flightlog_and_listed_as_leftover(tmp_path: Path):
    rec = Recorder(tmp_path / "live", "snapshot")
    part = rec.start()
    declare_log_blocks(rec)
    t0 = rec.timebase.now_ns()
    for k in range(2000):
        assert emit(rec, k, t0 + k * 1_000_000)
    rec.critical()  # flush + fsync now
    deadline = time.monotonic() + 30.0
    while rec.stats.written < 2001 or rec.stats.fsyncs < 1:
        assert time.monotonic() < deadline, rec.stats
        time.sleep(0.01)
    snapshots = tmp_path / "logs"
    snapshots.mkdir()
    # a copy taken mid-recording is an unfinished MCAP: once as .part, once renamed .mcap
    shutil.copy(part, snapshots / part.name)
    shutil.copy(part, snapshots / "2026-01-01T00-00-00_renamed.mcap")
    (snapshots / "2026-01-01T00-00-00_other.mcap.part").write_bytes(part.read_bytes()[:100])
    assert rec.close() is not None

    assert find_leftovers(snapshots) == sorted(snapshots.glob("*.mcap.part"))
    assert len(find_leftovers(snapshots)) == 2
    assert find_leftovers(tmp_path / "missing") == []
    with pytest.raises(PartialRecordingError):
        FlightLog(snapshots / part.name)
    with pytest.raises(PartialRecordingError):
        FlightLog(snapshots / "2026-01-01T00-00-00_renamed.mcap")
    result = recover(snapshots / part.name, move_source=False)
    assert result.messages >= 2001
    assert (snapshots / part.name).exists()
    # a file cut inside its first chunk holds no channel: nothing to recover, and it says so
    with pytest.raises(ValueError, match="nothing recoverable"):
        recover(snapshots / "2026-01-01T00-00-00_other.mcap.part")
