"""The whole ground station in lockstep against the bare cflib flight: how much does it cost?

    uv run python bench/full_stack_rate.py [--runs 3] [--mission missions/perch_fixed.yaml]

Interleaved, in one process, ``--runs`` times each:

- **bare**: ``bench/lockstep_flight.py``'s flight (cflib over ``sim://`` in lockstep, a
  100 Hz RPYT altitude hold, four 100 Hz log blocks of up to 26 bytes), 30 s simulated;
- **full stack**: one lockstep flight of the mission through
  :class:`~groundstation.flight.session.FlightSession` with everything on (the mission
  executor, the controller, the failsafes, the recorder writing an MCAP file into a temporary
  directory), timed from its first control tick to its last, so that connecting, the preflight
  and closing the recording are not in the rate (they are printed apart).

Printed: simulated seconds per wall second (and per CPU second) of each, the median, and the
full stack's rate as a fraction of the bare one (the issue's target: at least 75 %). The two
run on the same machine in the same minute, so the fraction holds where the absolute rates
do not.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import lockstep_flight

import groundstation.sim
from groundstation.flight.session import FlightOptions, FlightSession
from groundstation.mission import loader

TARGET_FRACTION = 0.75


@dataclass
class Rate:
    sim_s: float
    wall_s: float
    cpu_s: float
    setup_s: float = 0.0

    @property
    def rtf(self) -> float:
        return self.sim_s / self.wall_s

    @property
    def cpu_rtf(self) -> float:
        return self.sim_s / self.cpu_s


def full_stack(mission_path: str, seed: int) -> Rate:
    """One lockstep flight of the mission with recording on; the rate between its first and
    its last control tick."""
    mission = loader.load(mission_path)
    marks: list[tuple[float, float, float]] = []

    def on_tick(_session: FlightSession, t_s: float) -> None:
        marks.append((t_s, time.perf_counter(), time.process_time()))
        if len(marks) > 2:
            del marks[1]  # keep the first and the latest

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        opts = FlightOptions(speed="max", seed=seed, log_dir=tmp, record=True, on_tick=on_tick)
        FlightSession(mission, opts).run()
    (ts0, w0, c0), (ts1, w1, c1) = marks[0], marks[-1]
    return Rate(sim_s=ts1 - ts0, wall_s=w1 - w0, cpu_s=c1 - c0,
                setup_s=(time.perf_counter() - t0) - (w1 - w0))


def bare(tag: str) -> Rate:
    r = lockstep_flight.fly(tag, 30.0, True)
    return Rate(sim_s=r.sim_s, wall_s=r.wall_s, cpu_s=r.cpu_s, setup_s=r.connect_s)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--mission", default="missions/perch_fixed.yaml")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    groundstation.sim.register()
    logging.getLogger("cflib").setLevel(logging.ERROR)
    logging.getLogger("groundstation").setLevel(logging.ERROR)

    full_stack(args.mission, args.seed)  # warm: imports, numba's kernels, the TOC cache
    bares: list[Rate] = []
    fulls: list[Rate] = []
    for i in range(max(1, args.runs)):  # interleaved, so a noisy neighbour hits both alike
        bares.append(bare(f"rate{i}"))
        fulls.append(full_stack(args.mission, args.seed))

    def show(label: str, runs: list[Rate]) -> float:
        med = statistics.median(r.rtf for r in runs)
        cpu = statistics.median(r.cpu_rtf for r in runs)
        setup = statistics.median(r.setup_s for r in runs)
        each = ", ".join(f"{r.rtf:.1f}" for r in runs)
        print(f"  {label:<34} {med:6.1f}x real time (runs {each}; cpu-time {cpu:.1f}x; "
              f"setup {setup:.2f} s)")
        return med

    print(f"== full_stack_rate: {Path(args.mission).stem} seed {args.seed}, "
          f"{args.runs} runs each, interleaved ==")
    b = show("bare cflib flight, 4 x 100 Hz blocks", bares)
    f = show("full stack, recording on", fulls)
    cpu_frac = (statistics.median(r.cpu_rtf for r in fulls)
                / statistics.median(r.cpu_rtf for r in bares))
    print(f"  full stack / bare: {f / b:.0%} of the rate (cpu-time {cpu_frac:.0%}; "
          f"target >= {TARGET_FRACTION:.0%})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
