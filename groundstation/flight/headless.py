"""``groundstation fly``: a flight with a live progress line, Ctrl-C as the emergency stop,
and a summary at the end.

The runner is a face on the flight process, nothing more: it reads the shared state a few
times a second and prints it; the first Ctrl-C sets the e-stop event (the flight process also
sees SIGINT and does the same), a second one stops waiting and exits.
"""

from __future__ import annotations

import math
import signal
import sys
import time
from typing import Any, TextIO

from groundstation.flight.process import FlightProcess
from groundstation.flight.status import FlightResult, FlightStatus
from groundstation.mission.model import StepKind

REFRESH_S = 0.2


def progress_line(st: FlightStatus) -> str:
    x, y, z = st.pos_m
    wall = f"{st.front_range_m:4.2f} m" if st.front_range_m >= 0 else "  -   "
    flags = ("perched" if st.perched else ("contact" if st.contact else "")).ljust(7)
    fs = f" FAILSAFE {st.failsafe}" if st.failsafe else ""
    return (f"{st.t_s:6.1f} s  {st.state:<8} {st.phase:<6} {st.step_name[:14]:<14} "
            f"{st.activity[:10]:<10} pos ({x:5.2f} {y:5.2f} {z:5.2f}) m  θ "
            f"{math.degrees(st.rpy_rad[1]):5.1f}°  wall {wall}  {flags} bat {st.battery_v:4.2f} V"
            f"  loop p99 {st.lateness_p99_ms:4.2f} ms overruns {st.overruns}{fs}")


def format_summary(r: FlightResult) -> str:
    lines = [f"{'OK' if r.ok else 'FAILED'}: {r.reason}",
             f"mission {r.mission} on {r.uri} with {r.controller}; {r.duration_s:.1f} s flown"]
    for s in r.steps:
        crit = ", ".join(
            f"{k} {c['value']} {c.get('unit', '')} {'≤' if c['ok'] else '>'} {c['limit']}"
            + ("" if c["ok"] else " ✗")
            for k, c in s.criteria.items())
        mark = "ok " if s.ok else "NO "
        lines.append(f"  {mark} {s.name:<14} {s.outcome:<11} {crit}")
    if r.tracking_rmse_m is not None:
        lines.append(f"  tracking RMSE (free flight, estimate vs reference): "
                     f"{r.tracking_rmse_m * 100:.1f} cm")
    if any(s.kind == StepKind.PERCH for s in r.steps):
        lines.append(f"  perch: {'achieved' if r.perched else 'not achieved'}, held "
                     f"{r.perch_hold_s:.1f} s"
                     + (f", θ error {r.perch_theta_error_rad:.3f} rad"
                        if r.perch_theta_error_rad is not None else "")
                     + (f", position error {r.perch_position_error_m * 100:.1f} cm"
                        if r.perch_position_error_m is not None else ""))
    t = r.truth
    if t and not t.get("reached", True):
        lines.append("  simulator truth (the perch check of docs/perch-physics.md): the perch "
                     "phase was never reached")
    elif t:
        if t.get("perched"):
            verdict = f"perched for {t.get('hold_s', 0):.1f} s"
        elif t.get("perched_but_y"):
            verdict = (f"NOT perched (on the wall, all but y, for {t.get('hold_but_y_s', 0):.1f}"
                       " s)")
        else:
            verdict = "NOT perched"
        lines.append(
            f"  simulator truth (the perch check of docs/perch-physics.md): {verdict} at θ "
            f"{t.get('theta_rad', 0):.3f} rad, "
            f"y {t.get('y_error_m', 0) * 100:+.1f} cm, z {t.get('z_error_m', 0) * 100:+.1f} cm "
            f"from the target, peak wall force {t.get('peak_normal_n', 0):.2f} N")
    for f in r.failsafes:
        lines.append(f"  failsafe at {f['t_s']:.2f} s: {f['cause']} -> {f['policy']} "
                     f"({f['detail']})")
    if r.estop:
        lines.append(f"  emergency stop ({r.estop['source']}): {r.estop['reason']}; sent "
                     f"{r.estop['latency_ms']:.1f} ms after the request")
    lp = r.loop
    if lp:
        lines.append(f"  loop: {lp.get('ticks', 0)} ticks, lateness p50 "
                     f"{lp.get('lateness_p50_ms', 0):.2f} / p99 {lp.get('lateness_p99_ms', 0):.2f}"
                     f" / max {lp.get('lateness_max_ms', 0):.2f} ms, {lp.get('overruns', 0)} "
                     f"overruns, {lp.get('setpoints_sent', 0)} setpoints sent")
    if r.link.get("downlink_packets_per_s"):
        lines.append(f"  telemetry: {r.link.get('log_blocks', 0)} log blocks, "
                     f"{r.link['downlink_packets_per_s']:.0f} packets/s")
    firmware = next((ln.split(": ", 1)[1] for ln in r.preflight
                     if ln.startswith("ok   firmware: ")), None)
    if firmware:  # the firmware the flight ran on
        lines.append(f"  firmware: {firmware}")
    for line in r.preflight:
        if not line.startswith("ok"):
            lines.append(f"  preflight: {line}")
    if r.log_path:
        lines.append(f"log: {r.log_path}")
    return "\n".join(lines)


def run_headless(mission_path: str, options: dict[str, Any], out: TextIO = sys.stdout,
                 live: bool | None = None, proc: FlightProcess | None = None) -> FlightResult:
    """Fly with a progress display; returns the result (the caller prints the summary).
    ``proc``: the flight's process if the caller started it already (``groundstation fly``
    does, so that it imports the flight stack while the mission is checked); it is closed
    here either way."""
    live = out.isatty() if live is None else live
    proc = proc or FlightProcess(mission_path, options)
    interrupts = 0

    def on_sigint(_sig: int, _frame: Any) -> None:
        nonlocal interrupts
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
    except KeyboardInterrupt:
        out.write("\nexiting; the flight process was told to stop\n")
        proc.estop("second Ctrl-C", "SIGINT")
        time.sleep(0.2)
        return proc.poll_result(1.0) or FlightResult(False, 1, "interrupted (second Ctrl-C)")
    finally:
        signal.signal(signal.SIGINT, old)
        proc.close()
