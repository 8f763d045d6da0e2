"""Cost of the flight recorder (``groundstation.recording.Recorder``).

The message mix is the acceptance tests' (``tests/recording/util.py``): 1000 messages per
second over every standard topic and three log blocks, realistic payloads. Printed:

* (a) burst: N messages with explicit log times 1 ms apart, as fast as the producer can go,
  then ``close()``. µs per message end to end (``record()`` + the writer thread: serialise,
  chunk, zstd, flush, finish) as process CPU time, and the producer's own ``record()`` cost,
  each minus the same loop against a null recorder (the payloads are built in both);
* (b) paced: ``--seconds`` at 1000 msg/s with real clock times, like a flight. Process CPU time
  (all threads) minus a baseline run of the same producer loop with a null recorder, as % of
  one core (target ≤ 2 %); file size per minute (and per hour, per 7-min flight); flush and
  fsync latency p50/p99 from ``stats.flush_ms`` / ``stats.fsync_ms``.

The machine is shared and noisy: figures are printed, never asserted. Wall time is printed
next to CPU time. Files go to a temporary folder (``--dir`` to choose the disk), deleted after.

    uv run python bench/recorder.py [--seconds 10] [--burst 60000] [--runs 1] [--dir DIR]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from groundstation.recording import Recorder  # noqa: E402
from tests.recording.util import declare_log_blocks, emit  # noqa: E402

RATE_HZ = 1000
TARGET_CORE_PCT = 2.0


class NullRecorder:
    """The producer side of ``Recorder`` doing nothing: the baseline loop's target."""

    def record(self, topic: str, payload: dict[str, Any], log_time_ns: int | None = None) -> bool:
        return True

    def record_log_block(self, block: str, t_cf_ms: int, values: dict[str, float],
                         log_time_ns: int | None = None) -> bool:
        return True

    def log(self, topic: str, level: str, message: str, name: str = "groundstation",
            log_time_ns: int | None = None) -> bool:
        return True

    def record_encoded(self, topic: str, data: bytes, log_time_ns: int | None = None) -> bool:
        return True


def pct(values: list[float], q: float) -> float:
    """Nearest-rank percentile, q in 0..100."""
    if not values:
        return float("nan")
    s = sorted(values)
    return s[max(0, min(len(s) - 1, round(q / 100.0 * (len(s) - 1))))]


def burst(log_dir: Path, n: int, null: bool) -> dict[str, float]:
    rec: Any = NullRecorder() if null else Recorder(log_dir, "bench burst")
    if not null:
        rec.start()
        declare_log_blocks(rec)
    t0_ns = time.time_ns()
    c0, w0, p0 = time.process_time(), time.perf_counter(), time.thread_time()
    for k in range(n):
        emit(rec, k, t0_ns + k * 1_000_000)
    w1, p1 = time.perf_counter(), time.thread_time()
    size = 0
    if not null:
        final = rec.close("bench")
        assert final is not None, rec.stats.error
        assert rec.stats.dropped == 0, rec.stats
        size = final.stat().st_size
    c2, w2 = time.process_time(), time.perf_counter()
    return {"producer_cpu": p1 - p0, "loop_wall": w1 - w0, "cpu": c2 - c0, "wall": w2 - w0,
            "size": size}


def paced(log_dir: Path, seconds: float, null: bool) -> dict[str, Any]:
    """``seconds`` of the mix at RATE_HZ with real clock times; start and close included."""
    c0, w0 = time.process_time(), time.perf_counter()
    rec: Any = NullRecorder() if null else Recorder(log_dir, "bench paced")
    if not null:
        rec.start()
        declare_log_blocks(rec)
    now_ns = time.time_ns if null else rec.timebase.now_ns
    n = int(seconds * RATE_HZ)
    k = 0
    t0 = time.monotonic()
    while k < n:
        due = min(n, int((time.monotonic() - t0) * RATE_HZ) + 1)
        while k < due:
            emit(rec, k, now_ns())
            k += 1
        time.sleep(0.001)
    out: dict[str, Any] = {"duration": time.monotonic() - t0}
    if not null:
        final = rec.close("bench")
        assert final is not None, rec.stats.error
        s = rec.stats
        out.update(size=final.stat().st_size, written=s.written, dropped=s.dropped,
                   flush_ms=list(s.flush_ms), fsync_ms=list(s.fsync_ms))
    out.update(cpu=time.process_time() - c0, wall=time.perf_counter() - w0)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="paced run length")
    ap.add_argument("--burst", type=int, default=60_000, help="messages in the burst run")
    ap.add_argument("--runs", type=int, default=1, help="paced runs (and baselines)")
    ap.add_argument("--dir", type=Path, default=None, help="where to write (a temp folder)")
    args = ap.parse_args(argv)
    log_dir = Path(tempfile.mkdtemp(prefix="gs-bench-", dir=args.dir))
    try:
        report(args, log_dir)
    finally:
        shutil.rmtree(log_dir, ignore_errors=True)
    return 0


def report(args: argparse.Namespace, log_dir: Path) -> None:
    n = args.burst
    print(f"== recorder: writing to {log_dir} "
          f"(load average {', '.join(f'{x:.2f}' for x in os.getloadavg())}) ==")

    # (a) burst
    burst(log_dir / "warmup", 2000, null=False)  # imports, first zstd context, page cache
    base = burst(log_dir, n, null=True)
    rec = burst(log_dir / "burst", n, null=False)
    e2e_us = (rec["cpu"] - base["cpu"]) / n * 1e6
    producer_us = (rec["producer_cpu"] - base["producer_cpu"]) / n * 1e6
    print(f"(a) burst of {n} messages ({n / RATE_HZ:g} s of log time), then close():")
    print(f"    end to end, CPU per message (record + writer thread): {e2e_us:6.1f} us")
    print(f"    producer thread only, record() per message (CPU):     {producer_us:6.1f} us")
    print(f"    wall: loop {rec['loop_wall']:.2f} s + close {rec['wall'] - rec['loop_wall']:.2f} s"
          f" (baseline loop {base['loop_wall']:.2f} s); "
          f"{n / rec['wall']:,.0f} msg/s sustained")
    print(f"    file: {rec['size'] / 1e6:.2f} MB for {n / RATE_HZ:g} s of log time "
          f"= {rec['size'] / (n / RATE_HZ) * 60 / 1e6:.2f} MB/min, "
          f"{rec['size'] / n:.0f} B/msg")

    # (b) paced, interleaved with baselines
    runs, bases = [], []
    for i in range(args.runs):
        bases.append(paced(log_dir, args.seconds, null=True))
        runs.append(paced(log_dir / f"paced{i}", args.seconds, null=False))
    core_pct = [(r["cpu"] - b["cpu"]) / r["duration"] * 100 for r, b in zip(runs, bases,
                                                                               strict=True)]
    flush = [x for r in runs for x in r["flush_ms"]]
    fsync = [x for r in runs for x in r["fsync_ms"]]
    size_per_min = statistics.median(r["size"] / r["duration"] * 60 for r in runs)
    print(f"(b) paced, {args.seconds:g} s at {RATE_HZ} msg/s, real clock times, "
          f"{args.runs} run(s) + baseline(s):")
    for r, b, p in zip(runs, bases, core_pct, strict=True):
        print(f"    run: cpu {r['cpu']:.3f} s with recorder, {b['cpu']:.3f} s baseline, "
              f"over {r['duration']:.2f} s -> {p:.2f} % of one core; "
              f"written {r['written']}, dropped {r['dropped']}")
    print(f"    recorder cost, % of one core (median): {statistics.median(core_pct):5.2f} %"
          f"  (target <= {TARGET_CORE_PCT:g} %)")
    print(f"    file size: {size_per_min / 1e6:.2f} MB/min = {size_per_min * 60 / 1e6:.0f} MB/h,"
          f" {size_per_min * 7 / 1e6:.1f} MB per 7-min flight")
    print(f"    flush latency (n={len(flush)}): p50 {pct(flush, 50):.2f} ms, "
          f"p99 {pct(flush, 99):.2f} ms, max {max(flush, default=float('nan')):.2f} ms")
    print(f"    fsync latency (n={len(fsync)}): p50 {pct(fsync, 50):.2f} ms, "
          f"p99 {pct(fsync, 99):.2f} ms, max {max(fsync, default=float('nan')):.2f} ms")


if __name__ == "__main__":
    sys.exit(main())
