"""A full disk: writes start failing mid-flight (EFBIG from RLIMIT_FSIZE, or ENOSPC from a
tiny tmpfs). The flight must not notice: record() keeps its pace, the recorder says what went
wrong in ``stats.error``, counts the messages it could not write, closes without finishing,
and the ``.part`` it leaves is recoverable up to the last good flush."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import subprocess
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest

from groundstation.recording import FlightLog, find_leftovers, recover
from tests.recording.util import (
    RECORDER_TOPIC,
    ROOT,
    child_command,
    prefix_counts,
    read_raw,
    sequence_gaps,
    validation_errors,
)

LIMIT_BYTES = 112 * 1024
"""About 1.6 s of the mix (≈71 kB/s): the flush at 1 s succeeds, the one at 2 s does not."""
SECONDS = 3.5

# The child records the mix at 1000 msg/s for SECONDS with real clock times, on a disk that
# fills up, and prints one JSON line of what it saw. A monitor thread samples (written,
# flushes) every 5 ms, written first: every message counted in such a sample was handed to
# the writer before any flush the sample does not yet count.
CHILD = """
import json, resource, signal, threading, time
from groundstation.recording import Recorder
from tests.recording.util import MISSION_TEXT, declare_log_blocks, emit

log_dir, limit, seconds = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
if limit:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
rec = Recorder(log_dir, "full disk", mission_text=MISSION_TEXT)
part = rec.start()
declare_log_blocks(rec)
samples, error_at, stop = [], [None], threading.Event()
t0 = time.monotonic()

def monitor():
    while not stop.is_set():
        written = rec.stats.written
        samples.append((written, rec.stats.flushes))
        if rec.stats.error and error_at[0] is None:
            error_at[0] = time.monotonic() - t0
        time.sleep(0.005)

threading.Thread(target=monitor, daemon=True).start()
n = int(seconds * 1000)
accepted = 0
max_call_s = max_behind_s = 0.0
for k in range(n):
    target = t0 + k / 1000.0
    now = time.monotonic()
    if now < target:
        time.sleep(target - now)
    else:
        max_behind_s = max(max_behind_s, now - target)
    c0 = time.perf_counter()
    ok = emit(rec, k, rec.timebase.now_ns())
    max_call_s = max(max_call_s, time.perf_counter() - c0)
    accepted += ok
loop_s = time.monotonic() - t0
stop.set()
time.sleep(0.02)
s = rec.stats
before_close = {"written": s.written, "dropped": s.dropped, "flushes": s.flushes,
                "error": s.error}
final = rec.close("completed")
print(json.dumps({
    "part": str(part), "final": None if final is None else str(final), "calls": n,
    "accepted": accepted, "max_call_s": max_call_s, "max_behind_s": max_behind_s,
    "loop_s": loop_s, "error_at_s": error_at[0], "before_close": before_close,
    "written": s.written, "dropped": s.dropped, "flushes": s.flushes, "error": s.error,
    "samples": samples,
}), flush=True)
"""


def run_child(log_dir: Path, limit: int) -> tuple[dict, subprocess.CompletedProcess]:
    proc = subprocess.run(
        child_command(CHILD, log_dir, limit, SECONDS), cwd=ROOT, capture_output=True,
        text=True, timeout=120,
    )
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    assert lines, (proc.returncode, proc.stdout[-2000:], proc.stderr[-2000:])
    return json.loads(lines[-1]), proc


def _rlimit_works(tmp_path: Path) -> bool:
    probe = (
        "import resource, signal\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))\n"
        "f = open(sys.argv[1], 'wb', buffering=0)\n"
        "try:\n    f.write(b'x' * 8192); f.write(b'x')\nexcept OSError as e:\n"
        "    print('EFBIG' if e.errno == 27 else e)\n"
    )
    out = subprocess.run(child_command(probe, tmp_path / "probe"), capture_output=True,
                         text=True, timeout=60)
    return out.stdout.strip() == "EFBIG"


@contextlib.contextmanager
def full_disk(tmp_path: Path) -> Iterator[tuple[Path, int]]:
    """A log folder whose disk fills up after about LIMIT_BYTES: (folder, rlimit or 0).
    ``GS_FULL_DISK=tmpfs`` forces the tmpfs fallback."""
    if os.environ.get("GS_FULL_DISK") != "tmpfs" and _rlimit_works(tmp_path):
        yield tmp_path / "logs", LIMIT_BYTES
        return
    mnt = tmp_path / "tmpfs"
    mnt.mkdir()
    size = LIMIT_BYTES + 8 * 1024  # tmpfs counts whole pages; leave room for the probe
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)],
                             capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip("neither RLIMIT_FSIZE nor a tmpfs mount can simulate a full disk here: "
                    f"{mounted.stderr.strip()}")
    try:
        yield mnt / "logs", 0
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


@pytest.fixture(scope="module")
def disk_full_run(tmp_path_factory: pytest.TempPathFactory):
    tmp = tmp_path_factory.mktemp("fulldisk")
    with full_disk(tmp) as (log_dir, limit):
        report, proc = run_child(log_dir, limit)
        part = Path(report["part"])
        leftovers = find_leftovers(log_dir)
        part_size = part.stat().st_size if part.exists() else -1
        if part.exists() and not limit:  # the tmpfs is still full: salvage on another disk
            part = Path(shutil.copy(part, tmp / part.name))
        result = recover(part) if part.exists() else None
        recovered = read_raw(result.output) if result else None
        yield report, proc, leftovers, part_size, result, recovered, limit


def test_the_process_exits_normally_and_record_kept_its_pace(disk_full_run):
    report, proc, *_ = disk_full_run
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert report["calls"] == SECONDS * 1000
    assert report["accepted"] == report["calls"]  # record() never refused: the queue drained
    # stall detectors, not performance checks: a record() that waited for the failing disk
    # would take a flush (≥ 1 s of data) or hang; the limits are 10–100× the normal figures
    assert report["max_call_s"] < 0.5, report["max_call_s"]
    assert report["loop_s"] < SECONDS + 5.0, report["loop_s"]


def test_the_error_is_reported_and_later_messages_are_counted_as_dropped(disk_full_run):
    report, *_ = disk_full_run
    assert report["error_at_s"] is not None, "the disk never filled up during the loop"
    assert report["error_at_s"] < SECONDS - 0.5, report["error_at_s"]
    err = report["error"]
    assert err.startswith("OSError"), err
    assert os.strerror(errno.EFBIG) in err or os.strerror(errno.ENOSPC) in err, err
    # everything after the error is dropped, none written: about a second of messages or more
    assert report["before_close"]["dropped"] > 500, report["before_close"]
    assert report["written"] == report["before_close"]["written"]
    assert report["dropped"] >= report["before_close"]["dropped"]
    assert report["flushes"] >= 1


def test_the_unfinished_file_stays_as_part(disk_full_run):
    report, _, leftovers, part_size, _, _, limit = disk_full_run
    assert report["final"] is None
    assert [str(p) for p in leftovers] == [report["part"]]
    if limit:
        assert part_size <= limit


def test_the_part_is_recoverable_up_to_the_last_good_flush(disk_full_run):
    report, _, _, _, result, recovered, _ = disk_full_run
    assert result is not None
    summary, messages = recovered
    flushes = report["flushes"]
    good = max((w for w, f in report["samples"] if f < flushes), default=0)
    assert good > 0, "no sample before the last good flush"
    assert result.messages == len(messages) >= good, (result.messages, good)
    assert result.messages <= report["written"]
    assert validation_errors(summary, messages) == []
    assert sequence_gaps(messages) == {}
    kept = Counter(m.topic for m in messages if m.topic != RECORDER_TOPIC)
    assert kept == prefix_counts(sum(kept.values()))
    with FlightLog(result.output) as log:
        meta = log.metadata()
    assert meta["recovery"]["messages_kept"] == str(result.messages)
    assert meta["flight"]["mission"] == "full disk"
    assert "flight_end" not in meta


def test_a_child_without_a_limit_finishes_its_file(tmp_path: Path):
    """The control: the same child on a disk with room finishes and renames its file."""
    report, proc = run_child(tmp_path, 0)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert report["error"] == "" and report["dropped"] == 0
    assert report["final"] and Path(report["final"]).exists()
    assert find_leftovers(tmp_path) == []

