"""How often the perch works: fly a mission over many seeds in lockstep through the real
flight session and print, per seed, the mission's verdict and the simulator's ground truth
(the "perched" check of docs/perch-physics.md, the stages), then the counts.

    uv run python bench/perch_seeds.py [--mission missions/perch_fixed.yaml] [--seeds 0-19]
                                       [--uri "sim://?loss=0.1"] [--controller chnn|fl|pid]

About 3 s per seed. Nothing is recorded (no MCAP files); nothing asserts.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from groundstation.flight.session import FlightOptions, FlightSession  # noqa: E402
from groundstation.mission import loader  # noqa: E402


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", default=str(ROOT / "missions" / "perch_fixed.yaml"))
    ap.add_argument("--seeds", default="0-19")
    ap.add_argument("--uri", default=None)
    ap.add_argument("--controller", default=None)
    args = ap.parse_args()
    mission = loader.load(args.mission)
    ok = perched = wall = 0
    seeds = _seeds(args.seeds)
    t0 = time.perf_counter()
    print("| seed | mission | truth perched | on wall but y | hold s | θ rad | y err cm "
          "| est y drift cm | z err cm | peak N | why |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds:
            opts = FlightOptions(uri=args.uri, speed="max", seed=seed, log_dir=tmp, record=False,
                                 controller=args.controller)
            r = FlightSession(mission, opts).run()
            t = r.truth or {}
            ok += r.ok
            perched += bool(t.get("perched"))
            wall += bool(t.get("perched_but_y"))
            print(f"| {seed} | {'ok' if r.ok else 'FAILED'} | {bool(t.get('perched'))} | "
                  f"{bool(t.get('perched_but_y'))} | "
                  f"{t.get('hold_but_y_s', 0):.1f} | {t.get('theta_rad', 0):.2f} | "
                  f"{100 * t.get('y_error_m', 0):+.1f} | "
                  f"{100 * (t.get('estimate_y_drift_m') or 0):+.1f} | "
                  f"{100 * t.get('z_error_m', 0):+.1f} | "
                  f"{t.get('peak_normal_n', 0):.2f} | {'' if r.ok else r.reason[:70]} |",
                  flush=True)
    n = len(seeds)
    print(f"\nmission ok {ok}/{n}, truth perched {perched}/{n}, on the wall but for y "
          f"{wall}/{n} "
          f"({time.perf_counter() - t0:.0f} s wall)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
