"""Run every benchmark, one after the other, each in a fresh interpreter, and print all figures.

A fresh process per benchmark keeps them apart: no leftover cflib threads, sim vehicles or
sockets from one skew the next. Each has a time limit; nothing here asserts a timing.

    uv run python bench/run_all.py [--profile]
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent
ROOT = BENCH_DIR.parent
BENCHMARKS = (
    "physics_rtf.py", "link_echo.py", "lockstep_flight.py", "recorder.py", "controllers_tick.py",
    "flight_loop.py",
)
TIME_LIMIT_S = 240.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", action="store_true", help="pass --profile to physics_rtf.py")
    args = ap.parse_args(argv)

    print(
        f"# groundstation sim benchmarks, {dt.datetime.now().isoformat(timespec='seconds')}, "
        f"Python {platform.python_version()}, {platform.machine()}, "
        f"{os.cpu_count()} CPUs, load average {', '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    failures = 0
    for name in BENCHMARKS:
        cmd = [sys.executable, str(BENCH_DIR / name)]
        if args.profile and name == "physics_rtf.py":
            cmd.append("--profile")
        print(f"\n$ python bench/{name}{' --profile' if len(cmd) > 2 else ''}", flush=True)
        t0 = time.perf_counter()
        try:
            rc = subprocess.run(cmd, cwd=ROOT, timeout=TIME_LIMIT_S, check=False).returncode
        except subprocess.TimeoutExpired:
            print(f"!! bench/{name} did not finish within {TIME_LIMIT_S:.0f} s")
            rc = -1
        took = time.perf_counter() - t0
        print(f"-- bench/{name}: exit {rc}, {took:.1f} s wall", flush=True)
        failures += rc != 0
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
