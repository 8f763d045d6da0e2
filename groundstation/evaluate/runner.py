"""One run = one lockstep ``FlightSession`` on one scenario with one controller; many runs as
independent tasks on a local process pool or a Dask distributed scheduler.

A task (:class:`Task`) and its result (:class:`RunSummary`) are JSON-able dicts (typed as
:class:`typing.TypedDict`), so that either engine can ship them. A run that raises is a
result with failure mode ``error``, never a lost task.
"""

from __future__ import annotations

import logging
import os
import shutil
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path
from typing import Any, TypedDict

from groundstation.evaluate.failure_modes import FailureMode
from groundstation.evaluate.scenarios import Scenario
from groundstation.mission.model import StepKind

RECORD_MODES = ("none", "failures", "all")


class Task(TypedDict, total=False):
    """One flight to fly: the mission file, the controller, the scenario
    (:meth:`Scenario.to_dict`), where to record (None: nowhere) and which recordings to
    keep (one of :data:`RECORD_MODES`); ``max_duration_s`` optional."""

    mission: str
    controller: str
    scenario: dict[str, Any]
    log_dir: str | None
    record: str
    max_duration_s: float | None


class StepSummary(TypedDict):
    name: str
    kind: str
    outcome: str
    ok: bool


class RunSummary(TypedDict, total=False):
    """What one run returns. Always: ``scenario``, ``controller``, ``index``, ``ok``,
    ``reason``, ``metrics``, ``truth``, ``failsafes``, ``steps``, ``failure``, ``wall_s``;
    a run that flew adds its result's figures; one that raised adds ``error`` (the
    traceback)."""

    scenario: dict[str, Any]
    controller: str
    index: int
    ok: bool
    reason: str
    uri: str
    duration_s: float
    perched: bool
    perch_hold_s: float
    tracking_rmse_m: float | None
    failsafes: list[str]
    """The failsafe causes, in order."""
    estop: dict[str, Any] | None
    steps: list[StepSummary]
    truth: dict[str, Any]
    """The truth perch check (``FlightResult.truth``) but its per-condition fractions."""
    truth_fractions: dict[str, float]
    """The truth check's ``fraction_of_perch_phase``."""
    loop: dict[str, Any]
    metrics: dict[str, float | None]
    """:meth:`TraceFigures.as_dict <groundstation.criteria.tracking.TraceFigures.as_dict>`."""
    log_path: str | None
    has_perch: bool
    error: str
    failure: FailureMode
    wall_s: float


Progress = Callable[[RunSummary], None]


def make_tasks(mission_path: str | Path, controllers: Iterable[str], scenarios: list[Scenario],
               runs_dir: str | Path | None = None, record: str = "none") -> list[Task]:
    """Every (scenario, controller) pair, scenario-major: the controllers of one scenario
    run side by side, so a partial evaluation stays paired."""
    if record not in RECORD_MODES:
        raise ValueError(f"record must be one of {', '.join(RECORD_MODES)}, got {record!r}")
    tasks: list[Task] = []
    for sc in scenarios:
        for c in controllers:
            log_dir = None
            if record != "none" and runs_dir is not None:
                log_dir = str(Path(runs_dir) / f"{sc.index:04d}_{c}")
            tasks.append({"mission": str(mission_path), "controller": c,
                          "scenario": sc.to_dict(), "log_dir": log_dir, "record": record})
    return tasks


def run_task(task: Task) -> RunSummary:
    """Fly one task in this process and return its JSON-able summary."""
    from groundstation.criteria.tracking import trace_figures
    from groundstation.evaluate.failure_modes import classify
    from groundstation.flight.session import FlightOptions, FlightSession
    from groundstation.mission import loader

    logging.getLogger("groundstation").setLevel(logging.ERROR)
    sc = Scenario.from_dict(task["scenario"])
    controller = task["controller"]
    record = task.get("record", "none")
    log_dir = task.get("log_dir")
    summary: RunSummary = {"scenario": sc.to_dict(), "controller": controller,
                               "index": sc.index}
    t0 = time.perf_counter()
    try:
        mission = loader.load(task["mission"])
        uri = sc.uri(mission.vehicle.mass_kg)
        opts = FlightOptions(uri=uri, controller=controller, speed="max", seed=sc.sim_seed,
                             log_dir=log_dir or "logs", record=bool(log_dir),
                             keep_recording=_failed if record == "failures" else None,
                             max_duration_s=task.get("max_duration_s"))
        session = FlightSession(mission, opts)
        r = session.run()
        figures = trace_figures(mission, session.trace)
        truth = r.truth or {}
        summary.update({
            "ok": bool(r.ok), "reason": r.reason, "uri": r.uri, "duration_s": r.duration_s,
            "perched": bool(r.perched), "perch_hold_s": float(r.perch_hold_s),
            "tracking_rmse_m": r.tracking_rmse_m,
            "failsafes": [f["cause"] for f in r.failsafes],
            "estop": r.estop, "steps": [{"name": s.name, "kind": s.kind, "outcome": s.outcome,
                                         "ok": s.ok} for s in r.steps],
            "truth": {k: v for k, v in truth.items() if k != "fraction_of_perch_phase"},
            "truth_fractions": truth.get("fraction_of_perch_phase", {}),
            "loop": {k: r.loop.get(k) for k in ("ticks", "overruns", "setpoints_sent",
                                                "setpoints_skipped")},
            "metrics": figures.as_dict() if figures is not None else {},
            "log_path": r.log_path,
        })
        summary["has_perch"] = any(s.kind == StepKind.PERCH for s in mission.steps)
    except Exception as exc:  # a broken run is a result, not a lost task
        summary.update({"ok": False, "reason": f"error: {exc!r}", "error": traceback.format_exc(),
                        "metrics": {}, "truth": {}, "failsafes": [], "steps": []})
    summary["failure"] = classify(summary)
    summary["wall_s"] = round(time.perf_counter() - t0, 3)
    if log_dir and record == "failures" and summary["failure"] == FailureMode.OK:
        shutil.rmtree(log_dir, ignore_errors=True)
        summary["log_path"] = None
    return summary


def _failed(result: Any) -> bool:
    """``--record failures``: keep a flight's recording when it did not succeed (the runner's
    verdict ``ok`` is the flight's, :func:`~groundstation.evaluate.failure_modes.classify`)."""
    return not result.ok


def _pool_run(tasks: list[Task], jobs: int, progress: Progress | None,
              ) -> list[RunSummary]:
    results: list[RunSummary | None] = [None] * len(tasks)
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


def _dask_run(tasks: list[Task], cluster: Any, progress: Progress | None,
              ) -> list[RunSummary]:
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
        results: list[RunSummary | None] = [None] * len(tasks)
        for f in dask_completed(futures):
            results[index[f.key]] = f.result()
            if progress:
                progress(results[index[f.key]])  # type: ignore[arg-type]
        return results  # type: ignore[return-value]
    finally:
        if own:
            client.close()


def run_tasks(tasks: list[Task], jobs: int | None = None, cluster: Any = None,
              progress: Progress | None = None) -> list[RunSummary]:
    """Run every task; results in task order. ``cluster``: a Dask scheduler address (or a
    ``Client`` / ``LocalCluster``); otherwise a local pool of ``jobs`` processes (default:
    all cores; 1 = in this process)."""
    if cluster is not None:
        return _dask_run(tasks, cluster, progress)
    jobs = jobs or os.cpu_count() or 1
    return _pool_run(tasks, min(jobs, max(1, len(tasks))), progress)
