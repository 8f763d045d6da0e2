"""Real-time factor of the bare simulated vehicle (no link, no host).

One ``SimVehicle`` in lockstep takes off with the high-level commander (TAKEOFF_2 to 1 m in
2 s) and hovers; everything the firmware does at 1 kHz runs: physics, IMU/flow/ToF sensors,
the onboard estimator, the PID cascade and the mixer. Printed:

* simulated seconds per wall second (median of 3 runs) and µs per 1 ms tick;
* as a same-process baseline, the cost of just the rigid-body integrator (the compiled
  ``physics_kernel.step`` called through ``RigidBodyPhysics.step``)
  (``physics.step(0.001, f, f, f, f)`` at hover force f = m·g/4), and the share of the tick it is;
* with ``--profile``, a cProfile top-10 (by own time) of one run.

The machine is shared and noisy: figures are printed, never asserted. CPU time (process time)
is printed next to wall time; when the two differ a lot, another process took the core.

    uv run python bench/physics_rtf.py [--sim-s 30] [--runs 3] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import struct
import time

from groundstation.sim.config import parse_sim_uri
from groundstation.sim.physics import G_MPS2
from groundstation.sim.vehicle import SimVehicle

URI = "sim://bench?speed=lockstep&seed=1"
TARGET_RTF = 200.0
HL_TAKEOFF = 0x80  # port 8 (high-level commander), channel 0
TAKEOFF_2 = bytes([7, 0]) + struct.pack("<ff?f", 1.0, 0.0, True, 2.0)


def new_hovering_vehicle() -> SimVehicle:
    _, cfg = parse_sim_uri(URI)
    v = SimVehicle(cfg)
    v.host_packet(HL_TAKEOFF, TAKEOFF_2)
    return v


def run_vehicle(sim_s: float) -> tuple[float, float, SimVehicle]:
    """(wall s, cpu s, vehicle) for ``sim_s`` of takeoff + hover."""
    v = new_hovering_vehicle()
    w0, c0 = time.perf_counter(), time.process_time()
    v.advance(sim_s, sync=False)
    return time.perf_counter() - w0, time.process_time() - c0, v


def run_physics_only(sim_s: float) -> tuple[float, float]:
    """(wall s, cpu s) for ``sim_s`` of bare integrator steps at hover force, airborne."""
    _, cfg = parse_sim_uri(URI)
    v = SimVehicle(cfg)
    ph = v.physics
    ph.pz = 1.0  # airborne, as in the hover above (no floor contact branch)
    f = v.profile.mass_kg * G_MPS2 / 4.0
    n = round(sim_s * 1000)
    step = ph.step
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n):
        step(0.001, f, f, f, f)
    return time.perf_counter() - w0, time.process_time() - c0


TICK_PARTS = (
    ("inner_loop.py", "run_ticks", "compiled: IMU, attitude PID, mixer, physics"),
    ("loops.py", "loop_100hz", "100 Hz: estimator, flow, battery, position PID"),
    ("loops.py", "measure_zrange", "40 Hz: z-ranger + ToF update"),
    ("loops.py", "loop_10hz", "10 Hz: multi-ranger + link stats"),
)


def profile_run(sim_s: float, top: int = 10) -> str:
    v = new_hovering_vehicle()
    prof = cProfile.Profile()
    prof.enable()
    v.advance(sim_s, sync=False)
    prof.disable()
    out = io.StringIO()
    stats = pstats.Stats(prof, stream=out)
    stats.strip_dirs().sort_stats("tottime").print_stats(top)
    raw = stats.stats  # {(file, line, func): (cc, nc, tt, ct, callers)}
    total = sum(tt for (_cc, _nc, tt, _ct, _callers) in raw.values())
    out.write("  cumulative time of the tick's parts (share of the profiled total):\n")
    for filename, func, label in TICK_PARTS:
        ct = sum(
            entry[3] for (fn, _line, name), entry in raw.items() if fn == filename and name == func
        )
        out.write(f"    {label:<48} {ct:7.3f} s  {ct / total:6.1%}\n")
    return out.getvalue()


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-s", type=float, default=30.0, help="simulated seconds per run")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--profile", action="store_true", help="also print a cProfile top-10")
    args = ap.parse_args(argv)
    sim_s, runs = args.sim_s, max(1, args.runs)
    ticks = round(sim_s * 1000)

    print(f"== physics_rtf: bare vehicle, HL takeoff to 1 m + hover, {sim_s:g} s simulated ==")
    walls, cpus = [], []
    last: SimVehicle | None = None
    for i in range(runs):
        wall, cpu, last = run_vehicle(sim_s)
        walls.append(wall)
        cpus.append(cpu)
        print(
            f"  run {i + 1}: wall {wall:6.3f} s  cpu {cpu:6.3f} s  "
            f"RTF {sim_s / wall:7.1f}x  ({wall / ticks * 1e6:6.1f} us/tick)"
        )
    assert last is not None
    tr = last.truth()
    print(
        f"  sanity: final truth z {tr.z_m:.3f} m, x {tr.x_m:+.3f} m, y {tr.y_m:+.3f} m, "
        f"supervisor {last.supervisor.state!r}"
    )
    wall_med, cpu_med = statistics.median(walls), statistics.median(cpus)
    rtf = sim_s / wall_med
    us_tick = wall_med / ticks * 1e6

    pw, pc = [], []
    for _ in range(runs):
        wall, cpu = run_physics_only(sim_s)
        pw.append(wall)
        pc.append(cpu)
    phys_wall = statistics.median(pw)
    phys_us = phys_wall / ticks * 1e6

    print()
    print(f"  full vehicle   RTF (median of {runs}): {rtf:8.1f}x  (target >= {TARGET_RTF:.0f}x)")
    print(f"                 cpu-time RTF (median): {sim_s / cpu_med:8.1f}x")
    print(f"                 per 1 ms tick:         {us_tick:8.1f} us")
    print(f"  physics.step   RTF (median of {runs}): {sim_s / phys_wall:8.1f}x")
    print(f"                 per step:              {phys_us:8.1f} us")
    print(f"  ratio physics / total tick:           {phys_us / us_tick:8.1%}")
    print(f"  everything else per tick:             {us_tick - phys_us:8.1f} us")

    if args.profile:
        prof_s = min(sim_s, 10.0)
        print()
        print(f"== cProfile, {prof_s:g} s simulated, top 10 by own time (profiling slows it) ==")
        print(profile_run(prof_s))


if __name__ == "__main__":
    main()
