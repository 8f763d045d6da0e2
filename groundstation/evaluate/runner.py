"""One run = one lockstep ``FlightSession`` on one scenario with one controller; many runs as
independent tasks on a local process pool or a Dask distributed scheduler.

A task and its result are plain JSON-able dicts, so that either engine can ship them:
``{"mission": path, "controller": "chnn", "scenario": {...}, "log_dir": path | None}`` in,
the run's summary (:func:`run_task`) out. A run that raises is a result with
``failure: "error"``, never a lost task.
"""

from __future__ import annotations

import logging
import math
import os
import shutil
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.evaluate.scenarios import Scenario

RECORD_MODES = ("none", "failures", "all")

Progress = Callable[[dict[str, Any]], None]


def make_tasks(mission_path: str | Path, controllers: Iterable[str], scenarios: list[Scenario],
               runs_dir: str | Path | None = None, record: str = "none") -> list[dict[str, Any]]:
    """Every (scenario, controller) pair, scenario-major: the controllers of one scenario
    run side by side, so a partial evaluation stays paired."""
    if record not in RECORD_MODES:
        raise ValueError(f"record must be one of {', '.join(RECORD_MODES)}, got {record!r}")
    tasks = []
    for sc in scenarios:
        for c in controllers:
            log_dir = None
            if record != "none" and runs_dir is not None:
                log_dir = str(Path(runs_dir) / f"{sc.index:04d}_{c}")
            tasks.append({"mission": str(mission_path), "controller": c,
                          "scenario": sc.to_dict(), "log_dir": log_dir, "record": record})
    return tasks


def _rmse(d: np.ndarray) -> float | None:
    if d.size == 0:
        return None
    if d.ndim == 1:
        return float(math.sqrt(float(np.mean(d * d))))
    return float(math.sqrt(float(np.mean(np.sum(d * d, axis=1)))))


def trace_metrics(mission: Any, trace: Any) -> dict[str, Any]:
    """Tracking and thrust figures from the session's per-tick trace (estimate vs reference,
    and the simulator's truth vs reference), in metres."""
    out: dict[str, Any] = {}
    if not trace.t_s:
        return out
    pos, ref = np.asarray(trace.pos), np.asarray(trace.ref)
    phase = np.asarray(trace.phase)
    kinds = [s.kind for s in mission.steps]
    step = np.asarray(trace.step)
    kind = np.asarray([kinds[i] if 0 <= i < len(kinds) else "" for i in step])
    free = phase == "free"
    approach = free & (kind == "approach")
    truth = np.asarray(trace.truth) if trace.truth else None
    out["rmse_free_m"] = _rmse(pos[free] - ref[free])
    out["rmse_z_m"] = _rmse(pos[free, 2] - ref[free, 2])
    out["rmse_approach_m"] = _rmse(pos[approach] - ref[approach])
    out["rmse_approach_z_m"] = _rmse(pos[approach, 2] - ref[approach, 2])
    if truth is not None and len(truth) == len(pos):
        out["truth_rmse_free_m"] = _rmse(truth[free, 0:3] - ref[free])
        out["truth_rmse_z_m"] = _rmse(truth[free, 2] - ref[free, 2])
        out["truth_rmse_approach_m"] = _rmse(truth[approach, 0:3] - ref[approach])
        tilt = np.degrees(np.arccos(np.clip(np.cos(truth[:, 6]) * np.cos(truth[:, 7]), -1, 1)))
        out["max_tilt_deg"] = float(tilt.max())
        perch = phase == "perch"
        if perch.any():
            out["perch_max_pitch_rad"] = float(truth[perch, 7].max())
            out["perch_contact_fraction"] = float(np.mean(truth[perch, 9] > 0.05))
            out["perch_sliding_fraction"] = float(np.mean(truth[perch, 12] > 0.5))
            out["perch_z_drop_m"] = float(truth[perch, 2][0] - truth[perch, 2].min())
    thrust = np.asarray(trace.thrust)
    cap = getattr(mission.vehicle, "thrust_cap_cmd", None) or 60000
    flying = phase != "ground"
    out["thrust_cap_fraction"] = (float(np.mean(thrust[flying] >= 0.995 * cap))
                                  if flying.any() else 0.0)
    if (phase == "perch").any():
        out["perch_thrust_cap_fraction"] = float(np.mean(thrust[phase == "perch"] >= 0.995 * cap))
    return out


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """Fly one task in this process and return its JSON-able summary."""
    from groundstation.evaluate.results import classify
    from groundstation.flight.session import FlightOptions, FlightSession
    from groundstation.mission import loader

    logging.getLogger("groundstation").setLevel(logging.ERROR)
    sc = Scenario.from_dict(task["scenario"])
    controller = task["controller"]
    record = task.get("record", "none")
    log_dir = task.get("log_dir")
    summary: dict[str, Any] = {"scenario": sc.to_dict(), "controller": controller,
                               "index": sc.index}
    t0 = time.perf_counter()
    try:
        mission = loader.load(task["mission"])
        uri = sc.uri(mission.vehicle.mass_kg)
        opts = FlightOptions(uri=uri, controller=controller, speed="max", seed=sc.sim_seed,
                             log_dir=log_dir or "logs", record=bool(log_dir),
                             max_duration_s=task.get("max_duration_s"))
        session = FlightSession(mission, opts)
        r = session.run()
        summary.update({
            "ok": bool(r.ok), "reason": r.reason, "uri": r.uri, "duration_s": r.duration_s,
            "perched": bool(r.perched), "perch_hold_s": float(r.perch_hold_s),
            "tracking_rmse_m": r.tracking_rmse_m,
            "failsafes": [f["cause"] for f in r.failsafes],
            "estop": r.estop, "steps": [{"name": s.name, "kind": s.kind, "outcome": s.outcome,
                                         "ok": s.ok} for s in r.steps],
            "truth": {k: v for k, v in (r.truth or {}).items()
                      if k != "fraction_of_perch_phase"},
            "truth_fractions": (r.truth or {}).get("fraction_of_perch_phase", {}),
            "loop": {k: r.loop.get(k) for k in ("ticks", "overruns", "setpoints_sent",
                                                "setpoints_skipped")},
            "metrics": trace_metrics(mission, session.trace),
            "log_path": r.log_path,
        })
        summary["has_perch"] = any(s.kind == "perch" for s in mission.steps)
    except Exception as exc:  # a broken run is a result, not a lost task
        summary.update({"ok": False, "reason": f"error: {exc!r}", "error": traceback.format_exc(),
                        "metrics": {}, "truth": {}, "failsafes": [], "steps": []})
    summary["failure"] = classify(summary)
    summary["wall_s"] = round(time.perf_counter() - t0, 3)
    if log_dir and record == "failures" and summary["failure"] == "ok":
        shutil.rmtree(log_dir, ignore_errors=True)
        summary["log_path"] = None
    return summary


def _pool_run(tasks: list[dict[str, Any]], jobs: int, progress: Progress | None,
              ) -> list[dict[str, Any]]:
    results: list[dict[str, Any] | None] = [None] * len(tasks)
    if jobs <= 1:
        for i, t in enumerate(tasks):
            results[i] = run_task(t)
            if progress:
                progress(results[i])  # type: ignore[arg-type]
        return results  # type: ignore[return-value]
    # spawn: each worker imports the simulator afresh (no forked cflib/numba threads)
    with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(run_task, t): i for i, t in enumerate(tasks)}
        for f in as_completed(futures):
            results[futures[f]] = f.result()
            if progress:
                progress(results[futures[f]])  # type: ignore[arg-type]
    return results  # type: ignore[return-value]


def _dask_run(tasks: list[dict[str, Any]], cluster: Any, progress: Progress | None,
              ) -> list[dict[str, Any]]:
    try:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed
    except ImportError:
        raise RuntimeError(
            "--cluster needs dask.distributed, an optional extra: "
            "uv sync --extra evaluate (or pip install 'dask[distributed]')") from None
    own = not hasattr(cluster, "submit")
    client = Client(cluster) if own else cluster
    try:
        futures = client.map(run_task, tasks, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        results: list[dict[str, Any] | None] = [None] * len(tasks)
        for f in dask_completed(futures):
            results[index[f.key]] = f.result()
            if progress:
                progress(results[index[f.key]])  # type: ignore[arg-type]
        return results  # type: ignore[return-value]
    finally:
        if own:
            client.close()


def run_tasks(tasks: list[dict[str, Any]], jobs: int | None = None, cluster: Any = None,
              progress: Progress | None = None) -> list[dict[str, Any]]:
    """Run every task; results in task order. ``cluster``: a Dask scheduler address (or a
    ``Client`` / ``LocalCluster``); otherwise a local pool of ``jobs`` processes (default:
    all cores; 1 = in this process)."""
    if cluster is not None:
        return _dask_run(tasks, cluster, progress)
    jobs = jobs or os.cpu_count() or 1
    return _pool_run(tasks, min(jobs, max(1, len(tasks))), progress)
