"""Soak: a long real-time hover on the in-process fake, recording on; does the flight
process's memory stay flat?

Flies ``missions/hover.yaml`` with its hover stretched to ``--minutes`` (the fake's battery
made to last: the simulator has no capacity setting, so this process gives its cells 100×
the charge) through the whole stack in this process, at real time, recording to a temporary
directory. Every minute of mission time it prints the process's resident memory (RSS), the
garbage collector's pauses (count, total, longest, via ``gc.callbacks``) and the loop's
overruns: all of them, and those the process caused itself (the control loop's thread used
more than a period of CPU since the tick before, or a collection of ≥ ``GC_BLAME_MS`` ran
just before), the rest being the machine's (the loop waiting for a core).

On a virtual machine a thread's CPU clock runs on while the hypervisor holds its virtual CPU
(no hardware counter is exposed to count instructions instead), so "more than a period of
CPU" alone blames the process for the machine's stalls. A canary process per CPU
(:class:`MachineStalls`: it sleeps 1 ms at a time, pinned to its CPU, and reports every
wake-up ``CANARY_STALL_MS`` late) tells them apart: an overrun whose interval holds a stall
of the CPU the loop ran on is the machine's, and is printed apart (a collection that took
``GC_BLAME_MS`` of wall time inside such a stall too). A burst of the process's
own cannot hide behind a canary: the kernel runs a woken task within a scheduling slice
(under 1 ms), far below the canary's threshold.

Acceptance (issue 20): RSS grows ≤ 5 MB from minute 1 to the last minute, 0 overruns from
the process. Exit 0 when both hold. ``--minutes 0.5`` is the short mode the test suite uses.

    uv run python bench/soak.py --minutes 30
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from groundstation.flight.session import FlightOptions, FlightSession  # noqa: E402
from groundstation.mission import loader  # noqa: E402
from groundstation.sim.sensors import battery  # noqa: E402

BATTERY_FACTOR = 100.0
"""The fake's cell: 100 × 250 mAh lasts days of hover (the real one: about 7 min)."""
GROWTH_LIMIT_MB = 5.0
GC_BLAME_MS = 5.0
"""A collection this long just before a late tick is the process's own doing."""
SHARED_MACHINE_FAILSAFES = {"link_timeout_s": 5.0, "overrun_limit": 1_000_000}
"""Without ``--strict``: a soak measures memory, and on a machine shared with other work the
fake's telemetry can be late by more than the 0.1 s link-loss limit (stalls of 2 s seen; the
flight would land early); its lateness and overruns are still counted and reported."""
PAGE = os.sysconf("SC_PAGE_SIZE")
CANARY_STALL_MS = 3.0
"""A canary's wake-up this late means its CPU was taken from it (the kernel's own scheduling
slice is under 1 ms: a busy neighbour in the guest cannot delay it this long)."""
CANARY = r"""
import os, sys, time
os.sched_setaffinity(0, {int(sys.argv[1])})
stall_ns = int(float(sys.argv[2]) * 1e6)
due = time.perf_counter_ns() + 1_000_000
while True:
    time.sleep(max(0.0, (due - time.perf_counter_ns()) / 1e9))
    now = time.perf_counter_ns()
    if now - due >= stall_ns:
        sys.stdout.write(f"{due} {now}\n")
        sys.stdout.flush()
    due = max(due + 1_000_000, now)
"""


class MachineStalls:
    """The machine's stalls per CPU, from one canary process pinned to each CPU: each stall
    is the interval (CLOCK_MONOTONIC ns, shared by every process) its canary should have run
    in but did not."""

    def __init__(self) -> None:
        self.stalls: dict[int, deque[tuple[int, int]]] = {}
        self.count = 0
        """Stalls seen over the run, every CPU."""
        self._procs: list[subprocess.Popen[str]] = []
        for cpu in sorted(os.sched_getaffinity(0)):
            proc = subprocess.Popen([sys.executable, "-c", CANARY, str(cpu),
                                     str(CANARY_STALL_MS)], stdout=subprocess.PIPE, text=True)
            self._procs.append(proc)
            self.stalls[cpu] = deque(maxlen=4096)
            threading.Thread(target=self._read, args=(proc, self.stalls[cpu]),
                             daemon=True).start()

    def _read(self, proc: subprocess.Popen[str], into: deque[tuple[int, int]]) -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            a, b = line.split()
            into.append((int(a), int(b)))
            self.count += 1

    def covers(self, cpus: set[int], a_ns: int, b_ns: int) -> bool:
        """Did the canary of any of ``cpus`` stall within [a_ns, b_ns]?"""
        return any(s0 < b_ns and s1 > a_ns
                   for cpu in cpus for s0, s1 in list(self.stalls.get(cpu, ())))

    def close(self) -> None:
        for proc in self._procs:
            proc.kill()
            proc.wait()


_libc = ctypes.CDLL(None)


def current_cpu() -> int:
    """The CPU this thread runs on now (glibc's ``sched_getcpu``)."""
    return int(_libc.sched_getcpu())


def rss_mb() -> float:
    """This process's resident set, MB (from /proc: no allocation worth the name)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 1e6


class GcPauses:
    """The collector's pauses, timed by ``gc.callbacks``."""

    def __init__(self) -> None:
        self.count = 0
        self.total_ms = 0.0
        self.max_ms = 0.0
        self.last_end_ns = 0
        self.last_ms = 0.0
        self._t0 = 0

    def __call__(self, phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            self._t0 = time.perf_counter_ns()
            return
        now = time.perf_counter_ns()
        ms = (now - self._t0) / 1e6
        self.count += 1
        self.total_ms += ms
        self.max_ms = max(self.max_ms, ms)
        self.last_end_ns, self.last_ms = now, ms


def mission_text(minutes: float, strict: bool) -> str:
    """The hover mission, its hover ``minutes`` long; without ``strict`` its fence's floor
    half a metre down (a stall of the shared machine can let the fake sink to the floor)."""
    text = (ROOT / "missions" / "hover.yaml").read_text()
    hover = "  - hover:\n      duration_s: "
    text = text.replace(hover + "5", f"{hover}{minutes * 60 + 1:g}")
    return text if strict else text.replace("z_m: [0.0, 1.5]", "z_m: [-0.5, 1.5]")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--every-s", type=float, default=60.0, help="sampling interval, s")
    ap.add_argument("--strict", action="store_true",
                    help="the mission's own fence, link-loss and overrun failsafes")
    args = ap.parse_args()
    cap = battery.Battery.__init__.__defaults__
    assert cap is not None
    battery.Battery.__init__.__defaults__ = (cap[0] * BATTERY_FACTOR, *cap[1:])
    mission, problems = loader.check_text(mission_text(args.minutes, args.strict), "soak.yaml")
    assert mission is not None, problems
    pauses = GcPauses()
    gc.callbacks.append(pauses)
    rows: list[tuple[float, float]] = []
    own = {"overruns": 0, "seen": 0, "cpu_ns": 0, "stalled": 0, "prev_ns": 0, "cpu": -1}
    period_ns = round(1e9 / mission.loop_rate_hz)
    machine = MachineStalls()

    def on_tick(s: FlightSession, t_s: float) -> None:
        if not own["seen"]:  # the flight's own pauses only (not the collection before it)
            own["seen"], own["cpu_ns"] = 1, time.thread_time_ns()
            pauses.count, pauses.total_ms, pauses.max_ms = 0, 0.0, 0.0
        cpu_ns = time.thread_time_ns()  # the control loop's thread: on_tick runs in it
        busy_ns, own["cpu_ns"] = cpu_ns - own["cpu_ns"], cpu_ns
        now_ns, cpu = time.perf_counter_ns(), current_cpu()
        prev_ns, prev_cpu = own["prev_ns"] or now_ns - period_ns, own["cpu"]
        own["prev_ns"], own["cpu"] = now_ns, cpu
        if s.timings[-1].overrun:
            gc_near = (pauses.last_ms >= GC_BLAME_MS
                       and now_ns - pauses.last_end_ns < 2 * period_ns)
            if gc_near or busy_ns > period_ns:  # a long collection or a busy loop thread
                if machine.covers({cpu, prev_cpu}, prev_ns, now_ns):
                    own["stalled"] += 1  # ... while the machine held its CPU
                else:
                    own["overruns"] += 1
                    tt = s.timings[-1]
                    print(f"  own overrun at {t_s:.2f} s: the loop thread's CPU "
                          f"{busy_ns / 1e6:.1f} ms since the tick before, this tick's compute "
                          f"{tt.compute_ns / 1e6:.1f} ms, late "
                          f"{(tt.start_ns - tt.scheduled_ns) / 1e6:.1f} ms, last collection "
                          f"{pauses.last_ms:.1f} ms", flush=True)
        if t_s >= (len(rows) + 1) * args.every_s:
            rows.append((t_s, rss_mb()))
            print(f"{t_s / 60:6.1f} min  RSS {rows[-1][1]:7.1f} MB  gc {pauses.count:5d} "
                  f"pauses, {pauses.total_ms:7.1f} ms total, max {pauses.max_ms:5.1f} ms  "
                  f"overruns {s.overruns} (own {own['overruns']}, "
                  f"busy in a stall {own['stalled']})", flush=True)

    print(f"# soak: {args.minutes:g} min real-time hover on sim://, recording on, "
          f"pid {os.getpid()}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        failsafe = {} if args.strict else SHARED_MACHINE_FAILSAFES
        session = FlightSession(mission, FlightOptions(speed=1, seed=1, log_dir=tmp,
                                                       on_tick=on_tick, failsafe=failsafe))
        try:
            result = session.run()
        finally:
            machine.close()
    print(f"result: {result.reason}; {result.loop.get('ticks')} ticks, lateness p50 "
          f"{result.loop.get('lateness_p50_ms', 0):.2f} / p99 "
          f"{result.loop.get('lateness_p99_ms', 0):.2f} / max "
          f"{result.loop.get('lateness_max_ms', 0):.2f} ms, {session.overruns} overruns "
          f"({own['overruns']} the process's own; {own['stalled']} more were busy or collecting "
          f"while a canary saw their CPU stall > {CANARY_STALL_MS:g} ms: the machine's; "
          f"the canaries saw {machine.count} stalls)")
    if len(rows) < 2:
        print("too short for a growth figure (needs two samples)")
        return 0 if result.ok else 1
    growth = rows[-1][1] - rows[0][1]
    print(f"RSS growth {rows[0][0] / 60:.1f} → {rows[-1][0] / 60:.1f} min: {growth:+.1f} MB "
          f"(limit {GROWTH_LIMIT_MB:g})")
    ok = result.ok and growth <= GROWTH_LIMIT_MB and own["overruns"] == 0
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
