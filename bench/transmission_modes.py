"""Event-triggered against periodic setpoints: the packets saved and what they cost in
tracking. Each mission is flown in lockstep through the real flight session over the same
seeds with ``transmission.mode: periodic`` (a setpoint every tick) and with ``event`` at a few
thresholds (deg, or per cent of the thrust range; ``max_interval_s`` 0.1 s), and one table per
mission is printed (Markdown):

- setpoint packets per second of flight (the RPYT commander only; the e-stop watchdog
  keepalives and the log blocks are the same in every mode) and the saving against periodic;
- the free-flight tracking RMSE the ground station reports (estimate against reference,
  ``FlightResult.tracking_rmse_m``), mean ± sd over the seeds, and its ratio to periodic;
- the same RMSE on the simulator's ground truth (truth position against the reference, free
  phase), which also contains the onboard estimate's drift, so it is the error a bystander
  would measure;
- perched (ground-station detection / the simulator's ground-truth check, docs/perch-physics.md,
  the stages) and mission-ok counts.

    uv run python bench/transmission_modes.py [--missions hover,perch_fixed] [--seeds 0-9]
                                              [--thresholds 0.25,0.5,1,2] [--max-interval 0.1]
                                              [--jobs 2]

Hover takes about 0.7 s a flight and the perch about 3-4 s; nothing is recorded, nothing
asserts. The periodic baseline is always flown in the same run, on the same seeds.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from groundstation.flight.session import FlightOptions, FlightSession  # noqa: E402
from groundstation.mission import loader  # noqa: E402
from groundstation.mission.model import Mission, Transmission  # noqa: E402

sys.path.insert(0, str(ROOT / "bench"))
from perch_seeds import _seeds  # noqa: E402  (the same "0-9,12" seed lists)


def with_transmission(mission: Mission, mode: str, threshold: float = 0.5,
                      max_interval_s: float = 0.1) -> Mission:
    """The mission with its ``transmission:`` section replaced (the rest untouched)."""
    return mission.model_copy(update={"transmission": Transmission(
        mode=mode, threshold=threshold, max_interval_s=max_interval_s)})


def free_rmse_m(session: FlightSession, before_step: int | None = None,
                truth: bool = False) -> float | None:
    """RMSE against the reference over the free phase (only the steps before ``before_step``
    if given), of the estimate or of the simulator's true position."""
    tr = session.trace
    pos = tr.truth if truth else tr.pos
    if not len(pos) or len(pos) != len(tr.ref):
        return None
    acc, n = 0.0, 0
    for phase, step, ref, p in zip(tr.phase, tr.step, tr.ref, pos, strict=True):
        if phase != "free" or (before_step is not None and step >= before_step):
            continue
        acc += sum((p[i] - ref[i]) ** 2 for i in range(3))
        n += 1
    return math.sqrt(acc / n) if n else None


def fly_one(mission_path: str, mode: str, threshold: float, max_interval_s: float,
            seed: int) -> dict[str, Any]:
    """One lockstep flight; a picklable summary (runs in a worker process)."""
    logging.getLogger("groundstation").setLevel(logging.ERROR)
    mission = with_transmission(loader.load(mission_path), mode, threshold, max_interval_s)
    with tempfile.TemporaryDirectory() as tmp:
        session = FlightSession(mission, FlightOptions(speed="max", seed=seed, log_dir=tmp,
                                                       record=False))
        r = session.run()
    truth = r.truth or {}
    perch = next((i for i, s in enumerate(mission.steps) if s.kind == "perch"), None)
    return {
        "seed": seed, "mode": mode, "threshold": threshold, "ok": bool(r.ok),
        "reason": r.reason, "duration_s": float(r.duration_s),
        "sent": int(r.loop.get("setpoints_sent", 0)),
        "ticks": int(r.loop.get("ticks", 0)),
        "rmse_m": r.tracking_rmse_m,
        "approach_rmse_m": free_rmse_m(session, perch),
        "approach_truth_rmse_m": free_rmse_m(session, perch, truth=True),
        "perched": bool(r.perched), "truth_perched": bool(truth.get("perched")),
        "truth_wall_but_y": bool(truth.get("perched_but_y")),
        "failsafe": bool(r.failsafes or r.estop),
    }


def _mean_sd(xs: list[float]) -> tuple[float, float]:
    if not xs:
        return math.nan, math.nan
    return statistics.fmean(xs), (statistics.stdev(xs) if len(xs) > 1 else 0.0)


def _cm(xs: list[float]) -> str:
    m, s = _mean_sd(xs)
    return "n/a" if math.isnan(m) else f"{100 * m:.2f} ± {100 * s:.2f}"


def _ratio(a: float, b: float) -> str:
    return "n/a" if not (b and math.isfinite(a) and math.isfinite(b)) else f"{a / b:.2f}"


def table(name: str, runs: list[dict[str, Any]], configs: list[tuple[str, float]],
          has_perch: bool) -> list[str]:
    """Markdown rows for one mission; ratios against the periodic rows of the same run.

    Without a perch step the free flight is the whole flight and one RMSE pair is shown; with
    one, the whole free flight (``tracking_rmse_m``: it includes the release and any flight a
    failsafe ended, so its mean is carried by the failures; the median is shown too) and the
    free flight before the perch step (takeoff and approaches), estimate and truth."""
    def rows(cfg: tuple[str, float]) -> list[dict[str, Any]]:
        return [r for r in runs if (r["mode"], r["threshold"]) == cfg]

    def rate(rs: list[dict[str, Any]]) -> float:
        return sum(r["sent"] for r in rs) / max(1e-9, sum(r["duration_s"] for r in rs))

    def vals(rs: list[dict[str, Any]], key: str) -> list[float]:
        return [r[key] for r in rs if r[key] is not None]

    def mean(rs: list[dict[str, Any]], key: str) -> float:
        return _mean_sd(vals(rs, key))[0]

    def median(rs: list[dict[str, Any]], key: str) -> float:
        xs = vals(rs, key)
        return statistics.median(xs) if xs else math.nan

    base = rows(configs[0])
    base_rate = rate(base)
    if has_perch:
        head = ("| mode | setpoints/s | saving | free-flight RMSE cm (estimate) | median "
                "| × periodic (median) | approach RMSE cm (estimate) | × periodic "
                "| approach RMSE cm (truth) | × periodic | perched GS / truth / wall but y "
                "| failsafe | mission ok |")
    else:
        head = ("| mode | setpoints/s | saving | free-flight RMSE cm (estimate) | × periodic "
                "| free-flight RMSE cm (truth) | × periodic | failsafe | mission ok |")
    out = [f"**{name}** ({len(base)} seeds)", "", head,
           "|" + "---|" * (head.count("|") - 1)]
    for cfg in configs:
        rs = rows(cfg)
        label = "periodic" if cfg[0] == "periodic" else f"event {cfg[1]:g}"
        rt = rate(rs)
        truth_ratio = _ratio(mean(rs, "approach_truth_rmse_m"),
                             mean(base, "approach_truth_rmse_m"))
        line = f"| {label} | {rt:.1f} | {100 * (1 - rt / base_rate):.0f} % | "
        if has_perch:
            line += (f"{_cm(vals(rs, 'rmse_m'))} | {100 * median(rs, 'rmse_m'):.2f} "
                     f"| {_ratio(median(rs, 'rmse_m'), median(base, 'rmse_m'))} "
                     f"| {_cm(vals(rs, 'approach_rmse_m'))} "
                     f"| {_ratio(mean(rs, 'approach_rmse_m'), mean(base, 'approach_rmse_m'))} "
                     f"| {_cm(vals(rs, 'approach_truth_rmse_m'))} "
                     f"| {truth_ratio} "
                     f"| {sum(r['perched'] for r in rs)} / {sum(r['truth_perched'] for r in rs)}"
                     f" / {sum(r['truth_wall_but_y'] for r in rs)} |")
        else:
            line += (f"{_cm(vals(rs, 'rmse_m'))} "
                     f"| {_ratio(mean(rs, 'rmse_m'), mean(base, 'rmse_m'))} "
                     f"| {_cm(vals(rs, 'approach_truth_rmse_m'))} "
                     f"| {truth_ratio} |")
        line += f" {sum(r['failsafe'] for r in rs)} | {sum(r['ok'] for r in rs)}/{len(rs)} |"
        out.append(line)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", default="hover,perch_fixed",
                    help="names in missions/ or paths, comma-separated")
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--thresholds", default="0.25,0.5,1,2")
    ap.add_argument("--max-interval", type=float, default=0.1)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--json", default=None, help="also write every flight's summary here")
    args = ap.parse_args()
    seeds = _seeds(args.seeds)
    configs: list[tuple[str, float]] = [("periodic", 0.0)] + [
        ("event", float(x)) for x in args.thresholds.split(",")]
    t0 = time.perf_counter()
    every: dict[str, list[dict[str, Any]]] = {}
    print(f"seeds {args.seeds} ({len(seeds)}), event max_interval_s {args.max_interval:g}, "
          f"lockstep, {args.jobs} jobs\n")
    for spec in args.missions.split(","):
        path = Path(spec)
        if not path.exists():
            path = ROOT / "missions" / f"{spec}.yaml"
        mission = loader.load(path)
        has_perch = any(s.kind == "perch" for s in mission.steps)
        tasks = [(str(path), mode, th, args.max_interval, seed)
                 for mode, th in configs for seed in seeds]
        t1 = time.perf_counter()
        if args.jobs > 1:
            with ProcessPoolExecutor(args.jobs) as pool:
                runs = list(pool.map(fly_one, *zip(*tasks, strict=True)))
        else:
            runs = [fly_one(*t) for t in tasks]
        every[mission.name] = runs
        for line in table(mission.name, runs, configs, has_perch):
            print(line)
        print(f"\n({len(runs)} flights, {time.perf_counter() - t1:.0f} s wall)\n", flush=True)
    print(f"total {time.perf_counter() - t0:.0f} s wall")
    if args.json:
        Path(args.json).write_text(json.dumps(every, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
