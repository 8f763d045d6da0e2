"""``groundstation fly``: a flight with a live progress line, Ctrl-C as the emergency stop,
and a summary at the end.

The runner is a face on the flight process, nothing more: it reads the shared state a few
times a second and prints it; the first Ctrl-C sets the e-stop event (the flight process also
sees SIGINT and does the same), a second, distinct one stops waiting and exits. One press
is one Ctrl-C however many times it is delivered (see :data:`DUPLICATE_SIGINT_S`).
"""

from __future__ import annotations

import math
import signal
import sys
import time
from typing import Any, TextIO

from groundstation.flight.process import FlightProcess
from groundstation.flight.status import FlightResult, FlightStatus
from groundstation.flight.summary_text import format_summary

REFRESH_S = 0.2
DUPLICATE_SIGINT_S = 0.3
"""A SIGINT this soon after the last one counted is the same Ctrl-C delivered twice, and is
ignored: under ``uv run`` (or any launcher that forwards signals) the terminal sends the
press to the whole process group and the launcher forwards it to its child again, a few
milliseconds apart. Two deliberate presses are further apart than this."""

__all__ = ["format_summary", "progress_line", "run_headless"]


def progress_line(st: FlightStatus) -> str:
    x, y, z = st.pos_m
    wall = f"{st.front_range_m:4.2f} m" if st.front_range_m >= 0 else "  -   "
    flags = ("perched" if st.perched else ("contact" if st.contact else "")).ljust(7)
    fs = f" FAILSAFE {st.failsafe}" if st.failsafe else ""
    return (f"{st.t_s:6.1f} s  {st.state:<8} {st.phase:<6} {st.step_name[:14]:<14} "
            f"{st.activity[:10]:<10} pos ({x:5.2f} {y:5.2f} {z:5.2f}) m  θ "
            f"{math.degrees(st.rpy_rad[1]):5.1f}°  wall {wall}  {flags} bat {st.battery_v:4.2f} V"
            f"  loop p99 {st.lateness_p99_ms:4.2f} ms overruns {st.overruns}{fs}")


def run_headless(mission_path: str, options: dict[str, Any], out: TextIO = sys.stdout,
                 live: bool | None = None, proc: FlightProcess | None = None) -> FlightResult:
    """Fly with a progress display; returns the result (the caller prints the summary).
    ``proc``: the flight's process if the caller started it already (``groundstation fly``
    does, so that it imports the flight stack while the mission is checked); it is closed
    here either way."""
    live = out.isatty() if live is None else live
    proc = proc or FlightProcess(mission_path, options)
    interrupts = 0
    last_press = -math.inf

    def on_sigint(_sig: int, _frame: Any) -> None:
        nonlocal interrupts, last_press
        now = time.monotonic()
        if now - last_press < DUPLICATE_SIGINT_S:  # the same press, delivered twice
            return
        last_press = now
        interrupts += 1
        if interrupts == 1:
            proc.estop("Ctrl-C", "SIGINT")
            out.write("\nEMERGENCY STOP sent (Ctrl-C). Press Ctrl-C again to exit.\n")
            out.flush()
        else:
            raise KeyboardInterrupt

    old = signal.signal(signal.SIGINT, on_sigint)
    last_state = ""
    last_step = ""
    try:
        if proc.process.pid is None:
            proc.start()
        while True:
            result = proc.poll_result(REFRESH_S)
            _, st = proc.status()
            if st is not None:
                if live:
                    out.write("\r" + progress_line(st)[:200] + "\x1b[K")
                    out.flush()
                elif st.state != last_state or st.step_name != last_step:
                    out.write(progress_line(st) + "\n")
                    out.flush()
                last_state, last_step = st.state, st.step_name
            if result is not None:
                break
            if not proc.alive and proc.poll_result(0.5) is None:
                break
        if live:
            out.write("\n")
        return proc.wait(10.0)
    except KeyboardInterrupt:  # the second press: the first sent the e-stop already
        out.write("\nexiting; the flight process was told to stop\n")
        time.sleep(0.2)
        return proc.poll_result(1.0) or FlightResult(False, 1, "interrupted (second Ctrl-C)")
    finally:
        signal.signal(signal.SIGINT, old)
        proc.close()
