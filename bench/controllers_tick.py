"""Cost of one controller tick (``update``), ChNN vs plain FL vs the PID baseline.

Each controller from ``make_controller(kind, {})`` is fed prebuilt noisy states (so building
the records is not timed) in three cases: free flight (translational: x, y, z channels, their
ChNNs and weight updates, the RPYT mapping and the shared output stage), perch in contact in
angle mode (θ, z, x channels, friction window) and the rate-mode hold on the wall (the pivot
law and the host's copy of the firmware's rate loop; the PID baseline has no rate mode and
flies its angle-mode perch there). Kinds are interleaved in rounds so that a neighbour taking
the shared core hurts all three alike. Printed per kind and case: median and p99 µs per tick,
then the ChNN/PID and FL/PID ratios of the medians, and the cost of ``internals()`` (the
recorder calls it at the loop rate too). Targets: ChNN ≤ 30 µs median in CPython and ≤ 3× PID.

The machine is shared and noisy: figures are printed, never asserted.

    uv run python bench/controllers_tick.py [--ticks 20000] [--rounds 4]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

from controllers import Controller, Reference, VehicleState, make_controller
from controllers.config import KINDS
from controllers.stages import Phase, Stage

PHASES = ("free", "perch", "hold")
"""The cases timed: free flight, the angle-mode perch in contact, the rate-mode hold."""
DT_S = 0.01


def _inputs(phase: str, n: int, seed: int) -> tuple[list[VehicleState], Reference]:
    rng = np.random.default_rng(seed)
    if phase == "free":
        ref = Reference(np.array([0.8, 0.5, 1.5]), np.array([0.1, 0.0, 0.0]))
        base, rpy, contact = np.array([0.75, 0.5, 1.5]), np.zeros(3), False
    else:
        stage = Stage.CONTACT_HOLD if phase == "hold" else Stage.NONE
        ref = Reference(np.array([1.0, 0.5, 1.5]), phase=Phase.PERCH, theta_d_rad=1.0,
                        stage=stage)
        base, rpy, contact = np.array([1.0, 0.5, 1.5]), np.array([0.0, 1.0, 0.0]), True
    states = [
        VehicleState(
            k * DT_S,
            base + rng.normal(0.0, 0.01, 3),
            rng.normal(0.0, 0.05, 3),
            rpy + rng.normal(0.0, 0.01, 3),
            rng.normal(0.0, 0.1, 3),
            contact=contact,
            front_range_m=0.093 if contact else None,
        )
        for k in range(n)
    ]
    return states, ref


def _time_ticks(ctrl: Controller, states: list[VehicleState], ref: Reference) -> list[float]:
    clock = time.perf_counter_ns
    update = ctrl.update
    out = []
    append = out.append
    for s in states:
        t0 = clock()
        update(s, ref, DT_S)
        append(clock() - t0)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=20000, help="timed ticks per kind and phase")
    ap.add_argument("--rounds", type=int, default=4, help="interleaving rounds")
    args = ap.parse_args(argv)
    per_round = max(1, args.ticks // args.rounds)

    print(f"# controller tick cost, Python {platform.python_version()} "
          f"({platform.python_implementation()}), {platform.machine()}, "
          f"{args.ticks} ticks per kind and phase in {args.rounds} rounds")
    results: dict[tuple[str, str], list[float]] = {}
    cpu: dict[tuple[str, str], float] = {}
    internals_ns: dict[str, list[float]] = {k: [] for k in KINDS}
    for phase in PHASES:
        states, ref = _inputs(phase, per_round, seed=1)
        ctrls = {k: make_controller(k, {}) for k in KINDS}
        for k in KINDS:  # warm-up: first-tick paths, caches, adapted weights
            _time_ticks(ctrls[k], states[:1000], ref)
        for r in range(args.rounds):
            order = KINDS[r % 3:] + KINDS[: r % 3]
            for k in order:
                c0 = time.process_time_ns()
                ticks = _time_ticks(ctrls[k], states, ref)
                cpu[(k, phase)] = cpu.get((k, phase), 0.0) + time.process_time_ns() - c0
                results.setdefault((k, phase), []).extend(ticks)
        for k in KINDS:
            for _ in range(2000):
                t0 = time.perf_counter_ns()
                ctrls[k].internals()
                internals_ns[k].append(time.perf_counter_ns() - t0)

    print(f"{'kind':6} {'phase':6} {'median µs':>10} {'p99 µs':>8} {'cpu µs/tick':>12}")
    medians: dict[tuple[str, str], float] = {}
    for phase in PHASES:
        for k in KINDS:
            xs = np.array(results[(k, phase)]) / 1000.0
            med = float(np.median(xs))
            medians[(k, phase)] = med
            p99 = float(np.percentile(xs, 99))
            cpu_us = cpu[(k, phase)] / 1000.0 / len(xs)
            print(f"{k:6} {phase:6} {med:10.2f} {p99:8.2f} {cpu_us:12.2f}")
    for phase in PHASES:
        chnn, fl, pid = (medians[(k, phase)] for k in KINDS)
        print(f"ratio {phase:6} ChNN/PID = {chnn / pid:.2f}   FL/PID = {fl / pid:.2f}   "
              f"(target ChNN ≤ 30 µs: {'yes' if chnn <= 30.0 else 'NO'}, "
              f"≤ 3× PID: {'yes' if chnn <= 3.0 * pid else 'NO'})")
    for k in KINDS:
        print(f"internals() {k:5} median {statistics.median(internals_ns[k]) / 1000.0:.2f} µs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
