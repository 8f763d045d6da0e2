"""The operator console's figures (issue 7): key press → emergency-stop packet while the
flight screen renders, the console's CPU while flying, and the flight loop's lateness with
the console running.

    uv run python bench/tui_estop.py [--presses 150] [--stops 10]

The real App runs headless (the full render pipeline, output discarded) at 140×44 against the
real flight process on sim:// in real time. Two phases:

1. **Hover with the console**: missions/hover.yaml armed by key presses; while it flies, a
   thread posts ``f12`` key events to the App (the driver's thread-safe path) every 50-100 ms;
   the e-stop is probed (timed, not forwarded), so the flight completes. Gives the key → stop
   latency under rendering (when the inter-process event would be set: the key's fast path,
   or on a console without one the binding's action), the key → binding's action latency (the
   event loop's share), the UI process's CPU (process time over wall time while flying) and
   the flight's own lateness p50 / p99 / max / overruns from its result, in the same run.
2. **Real stops**: ``--stops`` flights taken off by keys, then one ``f12`` posted from a thread:
   key → stop packet = key → event set (this process) + event → ``send_emergency_stop()``
   returned (the flight process, measured from the same monotonic clock).

The machine's load average is printed before and after: the console runs at ``SCHED_IDLE``,
so on a machine whose cores are busy with other work its latencies measure that work too.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import random
import statistics
import tempfile
import threading
import time
from pathlib import Path

from textual import events

from groundstation.tui.app import GroundStationApp

ROOT = Path(__file__).resolve().parents[1]
HOVER = str(ROOT / "missions" / "hover.yaml")
SIZE = (140, 44)


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, round(q / 100 * (len(s) - 1)))] if s else float("nan")


async def _until(pilot, cond, timeout_s: float = 40.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise TimeoutError("bench: timed out")
        await pilot.pause(0.05)


async def _take_off(app: GroundStationApp, pilot) -> None:
    await pilot.pause()
    await pilot.press("ctrl+g")
    await _until(pilot, lambda: app.flight_state() == "ready")
    await pilot.press("s")
    await pilot.pause()
    await pilot.press("y")
    await _until(pilot, lambda: app.monitor.status is not None
                 and app.monitor.status.state == "flying" and app.monitor.status.pos_m[2] > 0.2)


class Probe:
    """Replaces the App's e-stop for phase 1: records when the motors' part ran (``stopped``:
    the inter-process event would have been set) and when the binding's action ran on the
    event loop (``ran``). A console without the key's fast path has only the action, which
    sets the event first: there both are the same moment."""

    def __init__(self) -> None:
        self.sent: list[int] = []
        self.ran: list[int] = []
        self.stopped: list[int] = []

    def install(self, app: GroundStationApp) -> None:
        def action(source: str = "key") -> None:
            self.ran.append(time.monotonic_ns())
            if not hasattr(app, "estop_now"):
                self.stopped.append(self.ran[-1])

        app.action_estop = action  # type: ignore[method-assign]
        if hasattr(app, "estop_now"):
            app.estop_now = lambda source: self.stopped.append(time.monotonic_ns())  # type: ignore[method-assign]

    def post(self, app: GroundStationApp, stop: threading.Event, lo: float, hi: float,
             limit: int) -> None:
        while not stop.is_set() and len(self.sent) < limit:
            time.sleep(random.uniform(lo, hi))
            self.sent.append(time.monotonic_ns())
            app.post_message(events.Key("f12", None))


def mission_file(log_dir: str, link_timeout_s: float | None) -> str:
    """missions/hover.yaml, or a copy of it in ``log_dir`` with a longer link-loss timeout
    (a loaded machine starves the fake in the flight process; tests/conftest.py does the
    same for the real-time tests)."""
    if link_timeout_s is None:
        return HOVER
    text = Path(HOVER).read_text(encoding="utf-8")
    line = f"  link_timeout_s: {link_timeout_s}\n"
    text = text.replace("\nsafety:\n", "\nsafety:\n" + line, 1)
    assert line in text, f"{HOVER} has no top-level safety: section"
    path = Path(log_dir) / "hover.yaml"
    path.write_text(text, encoding="utf-8")
    return str(path)


async def phase_hover(mission: str, presses: int, log_dir: str) -> dict[str, float]:
    app = GroundStationApp(mission, "sim://", log_dir=log_dir)
    probe = Probe()
    probe.install(app)
    stop = threading.Event()
    async with app.run_test(size=SIZE) as pilot:
        await _take_off(app, pilot)
        poster = threading.Thread(target=probe.post, args=(app, stop, 0.05, 0.1, presses),
                                  daemon=True)
        cpu0, wall0 = time.process_time(), time.monotonic()
        poster.start()
        await _until(pilot, lambda: app.result is not None, 60)
        cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
        stop.set()
        poster.join(2)
        result = app.result
        await pilot.press("q")
    n = min(len(probe.sent), len(probe.ran), len(probe.stopped))
    lat = [(probe.ran[i] - probe.sent[i]) / 1e6 for i in range(n)]
    stop = [(probe.stopped[i] - probe.sent[i]) / 1e6 for i in range(n)]
    return {"presses": n, "key_to_action_p50_ms": pct(lat, 50),
            "key_to_action_p99_ms": pct(lat, 99), "key_to_action_max_ms": max(lat),
            "key_to_stop_p50_ms": pct(stop, 50), "key_to_stop_p99_ms": pct(stop, 99),
            "key_to_stop_max_ms": max(stop),
            "ui_cpu_pct_of_core": 100 * cpu / wall, "flying_s": wall,
            "loop_lateness_p50_ms": result.loop.get("lateness_p50_ms", float("nan")),
            "loop_lateness_p99_ms": result.loop.get("lateness_p99_ms", float("nan")),
            "loop_lateness_max_ms": result.loop.get("lateness_max_ms", float("nan")),
            "overruns": result.loop.get("overruns", -1), "ok": result.ok,
            "reason": result.reason}


async def one_stop(mission: str, log_dir: str) -> float:
    app = GroundStationApp(mission, "sim://", log_dir=log_dir)
    ran: list[int] = []
    name = "estop_now" if hasattr(app, "estop_now") else "action_estop"  # the motors' part
    real = getattr(app, name)

    def timed(source: str = "key") -> None:
        ran.append(time.monotonic_ns())
        real(source)

    setattr(app, name, timed)
    async with app.run_test(size=SIZE) as pilot:
        await _take_off(app, pilot)
        await pilot.pause(0.5)
        t_key = time.monotonic_ns()
        threading.Thread(target=app.post_message, args=(events.Key("f12", None),)).start()
        await _until(pilot, lambda: app.result is not None, 20)
        result = app.result
        await pilot.press("q")
    assert result.estop is not None, result.reason
    return (ran[0] - t_key) / 1e6 + float(result.estop["latency_ms"])


async def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presses", type=int, default=150)
    ap.add_argument("--stops", type=int, default=10)
    ap.add_argument("--same-priority", action="store_true",
                    help="leave the console at the flight's CPU priority (the baseline)")
    ap.add_argument("--link-timeout", type=float, default=None, metavar="S",
                    help="the mission's link-loss timeout (default: hover.yaml's own); "
                         "0.5 on a loaded machine, as the real-time tests use")
    args = ap.parse_args()
    from groundstation.tui.priority import console_policy, lower_console_priority
    if not args.same_priority:
        method = lower_console_priority()
        print(f"console at {console_policy()}, flights started by {method}")
    else:
        print(f"console at {console_policy()} (same as the flights)")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as log_dir:
        mission = mission_file(log_dir, args.link_timeout)
        h = await phase_hover(mission, args.presses, log_dir)
        print(f"phase 1, hover with the console ({h['flying_s']:.1f} s flying; "
              f"{h['reason']}):")
        print(f"  f12 key -> e-stop event set, {h['presses']} presses: p50 "
              f"{h['key_to_stop_p50_ms']:.2f} / p99 {h['key_to_stop_p99_ms']:.2f} / max "
              f"{h['key_to_stop_max_ms']:.2f} ms")
        print(f"  f12 key -> the binding's action on the event loop: p50 "
              f"{h['key_to_action_p50_ms']:.2f} / p99 {h['key_to_action_p99_ms']:.2f} / max "
              f"{h['key_to_action_max_ms']:.2f} ms")
        print(f"  console CPU while flying: {h['ui_cpu_pct_of_core']:.0f} % of one core")
        print(f"  flight loop lateness: p50 {h['loop_lateness_p50_ms']:.2f} / p99 "
              f"{h['loop_lateness_p99_ms']:.2f} / max {h['loop_lateness_max_ms']:.2f} ms, "
              f"{h['overruns']} overruns")
        totals = [await one_stop(mission, log_dir) for _ in range(args.stops)]
        if not totals:
            return
        print(f"phase 2, {len(totals)} real stops in flight: f12 key -> stop packet sent: "
              f"p50 {statistics.median(totals):.2f} / p99 {pct(totals, 99):.2f} / max "
              f"{max(totals):.2f} ms")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    asyncio.run(main())
