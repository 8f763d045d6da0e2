"""The control loop in real time: lateness, overruns and telemetry-to-setpoint latency of a
60 s flight with the recorder on, against a naive ``time.sleep(0.01)`` loop flying the same
mission in the same run; and the downlink packets per second of the packed log blocks.

    uv run python bench/flight_loop.py [--seconds 60]

The flight is a hover mission on the built-in fake (sim://, real time) flown by the
FlightSession exactly as the flight process runs it; the naive baseline replaces the
deadline/telemetry-locked pacing by ``sleep(period)`` after each tick. Targets (issue 6):
lateness p99 ≤ 1 ms, zero overruns, host latency p99 ≤ 1 ms, ≤ 400 packets/s.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from groundstation.flight.session import FlightOptions, FlightSession, TickTiming  # noqa: E402
from groundstation.mission import loader  # noqa: E402


def mission_text(seconds: float) -> str:
    text = (ROOT / "missions" / "hover.yaml").read_text()
    hover = "  - hover:\n      duration_s: "
    return text.replace(hover + "5", f"{hover}{seconds:g}")


def run(seconds: float, pacing: str, log_dir: str) -> dict[str, float]:
    mission, problems = loader.check_text(mission_text(seconds), "bench-hover.yaml")
    assert mission is not None, problems
    t: list[TickTiming] = []  # every tick's (the session keeps only the recent ones)
    session = FlightSession(mission, FlightOptions(speed=1, seed=1, log_dir=log_dir,
                                                   pacing=pacing,
                                                   on_tick=lambda s, _: t.append(s.timings[-1])))
    result = session.run()
    # only the steady part: from the end of the takeoff to the start of the landing
    sel = [x for x in t if 3.0 <= (x.scheduled_ns - t[0].scheduled_ns) / 1e9 <= seconds + 2.0]
    late = np.array([(x.start_ns - x.scheduled_ns) / 1e6 for x in sel])
    host = np.array([x.telemetry_age_ms + x.compute_ns / 1e6 for x in sel])
    span_s = (sel[-1].start_ns - sel[0].start_ns) / 1e9 if len(sel) > 1 else 1.0
    return {
        "ok": float(result.ok), "ticks": len(sel), "rate_hz": (len(sel) - 1) / span_s,
        "late_p50": float(np.percentile(late, 50)), "late_p99": float(np.percentile(late, 99)),
        "late_max": float(late.max()), "overruns": float(session.overruns),
        "host_p50": float(np.percentile(host, 50)), "host_p99": float(np.percentile(host, 99)),
        "pps": float(result.link.get("downlink_packets_per_s", 0.0)),
        "dropped": float(result.loop.get("nan_guards", 0)),
        "spikes": [(round((x.scheduled_ns - t[0].scheduled_ns) / 1e9, 2),
                    round((x.start_ns - x.scheduled_ns) / 1e6, 1))
                   for x in t if x.start_ns - x.scheduled_ns > 5_000_000],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        ours = run(args.seconds, "deadline", tmp)
        naive = run(args.seconds, "naive", tmp)
    print(f"# flight loop, {args.seconds:g} s hover in real time on sim://, recorder on")
    print("| loop | rate Hz | lateness p50 / p99 / max ms | overruns | host latency p50 / p99 ms |")
    print("|---|---|---|---|---|")
    for name, r in (("deadline + telemetry-locked", ours), ("naive sleep(0.01)", naive)):
        print(f"| {name} | {r['rate_hz']:.2f} | {r['late_p50']:.3f} / {r['late_p99']:.3f} / "
              f"{r['late_max']:.3f} | {r['overruns']:.0f} | {r['host_p50']:.3f} / "
              f"{r['host_p99']:.3f} |")
    print(f"ratio naive/ours: lateness p99 {naive['late_p99'] / max(ours['late_p99'], 1e-6):.0f}×,"
          f" host latency p99 {naive['host_p99'] / max(ours['host_p99'], 1e-6):.1f}×")
    print(f"downlink packets/s of the packed log blocks: {ours['pps']:.0f} (target ≤ 400)")
    print(f"ticks more than 5 ms late (flight time s, ms): {ours['spikes'] or 'none'}")
    print(f"missions completed: ours {bool(ours['ok'])}, naive {bool(naive['ok'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
