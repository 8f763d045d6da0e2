"""Fly a mission from a script and use its result: the smallest useful example.

    uv run python examples/fly_and_report.py [MISSION.yaml] [--uri URI] [--speed 1|max]

The flight runs in its own process (as `groundstation fly` does) and the result comes back as
a :class:`groundstation.FlightResult`: each step's success criteria, the tracking RMSE, the
perch, failsafes, loop timing and the path of the recording.
"""

from __future__ import annotations

import argparse
import sys

import groundstation


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mission", nargs="?", default="missions/hover.yaml")
    ap.add_argument("--uri", default=None, help="default: $CFLIB_URI, else sim://")
    ap.add_argument("--speed", default="max", help="1 = real time, max = lockstep (sim:// only)")
    ap.add_argument("--seed", type=int, default=None)
    args = ap.parse_args()

    result = groundstation.fly(args.mission, uri=args.uri, speed=args.speed, seed=args.seed)
    print(f"{'completed' if result.ok else 'FAILED'}: {result.reason}")
    for step in result.steps:
        marks = ", ".join(f"{k}={c['value']}" for k, c in step.criteria.items())
        print(f"  {step.name:<14} {step.outcome:<10} {marks}")
    if result.tracking_rmse_m is not None:
        print(f"tracking RMSE {result.tracking_rmse_m * 100:.1f} cm; log {result.log_path}")
    return result.exit_code


if __name__ == "__main__":
    sys.exit(main())
