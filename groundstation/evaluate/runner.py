"""One run = one lockstep ``FlightSession`` on one scenario with one controller; many runs as
independent tasks on a local process pool or a Dask distributed scheduler.

A task (:class:`Task`) and its result (:class:`RunSummary`) are JSON-able dicts (typed as
:class:`typing.TypedDict`), so that either engine can ship them. A run that raises is a
result with failure mode ``error``, never a lost task.

Every worker process is warmed once when it starts (:func:`warm_up`: the flight stack, cflib's
drivers, the simulator and its compiled kernels), by the pool's initializer or by a Dask worker
plugin, so that its first run costs what the others do; the workers' own log lines (an
e-stop's critical line, cflib's errors) are swallowed, the run's summary says what happened.
"""

from __future__ import annotations

import gc
import logging
import os
import shutil
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypedDict

from groundstation.evaluate.scenarios import Scenario

if TYPE_CHECKING:  # imported where used: this module loads before the pool's fork server starts
    from groundstation.evaluate.failure_modes import FailureMode

RECORD_MODES = ("none", "failures", "all")


class Task(TypedDict, total=False):
    """One flight to fly: the mission file and its text (a worker on another machine needs
    no copy of the file), the controller, the scenario (:meth:`Scenario.to_dict`), where to
    record (None: nowhere) and which recordings to keep (one of :data:`RECORD_MODES`);
    ``mission_text`` (None or absent: the file is read) and ``max_duration_s`` optional."""

    mission: str
    mission_text: str | None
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
Started = Callable[[int, str], None]
"""Told once before the first run: the number of tasks and the workers, e.g. ``2 local
processes`` or ``4 Dask threads on 2 workers``."""

QUIET_LOGGERS = ("groundstation", "cflib")
"""Loggers whose records a worker does not print (each gets a ``NullHandler``, so Python's
last-resort handler stays silent; a handler the caller configured still gets them)."""


def warm_up() -> None:
    """Import and initialise in this process what every run needs, once: the flight session,
    cflib's drivers with the ``sim://`` one, the simulator (whose import loads its compiled
    kernels), the criteria and the mission loader; and silence the run's log lines."""
    import cflib.crtp

    import groundstation.criteria.tracking
    import groundstation.evaluate.failure_modes
    import groundstation.flight.session
    import groundstation.mission.loader
    import groundstation.sim  # noqa: F401  (registers sim:// and warms its kernels)

    cflib.crtp.init_drivers()
    for name in QUIET_LOGGERS:
        logger = logging.getLogger(name)
        if not any(isinstance(h, logging.NullHandler) for h in logger.handlers):
            logger.addHandler(logging.NullHandler())


def make_tasks(mission_path: str | Path, controllers: Iterable[str], scenarios: list[Scenario],
               runs_dir: str | Path | None = None, record: str = "none") -> list[Task]:
    """Every (scenario, controller) pair, scenario-major: the controllers of one scenario
    run side by side, so a partial evaluation stays paired."""
    if record not in RECORD_MODES:
        raise ValueError(f"record must be one of {', '.join(RECORD_MODES)}, got {record!r}")
    try:
        text: str | None = Path(mission_path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        text = None  # each run then reads the file, and reports what is wrong with it
    tasks: list[Task] = []
    for sc in scenarios:
        for c in controllers:
            log_dir = None
            if record != "none" and runs_dir is not None:
                log_dir = str(Path(runs_dir) / f"{sc.index:04d}_{c}")
            tasks.append({"mission": str(mission_path), "mission_text": text,
                          "controller": c, "scenario": sc.to_dict(), "log_dir": log_dir,
                          "record": record})
    return tasks


MISSIONS_KEPT = 4
"""Checked missions a worker keeps (an evaluation flies one): checking one costs tens of
milliseconds of every run otherwise. A :class:`Mission` is frozen, so runs can share it."""
_missions: dict[tuple[str, str | None], Any] = {}


def _mission(path: str, text: str | None) -> Any:
    """The checked mission of ``path`` (from ``text`` if given), once per worker."""
    from groundstation.mission import loader

    key = (path, text)
    if key not in _missions:
        if text is None:
            mission = loader.load(path)
        else:
            mission, problems = loader.check_text(text, path)
            if mission is None:
                raise loader.MissionError(problems)
        if len(_missions) >= MISSIONS_KEPT:
            _missions.clear()
        _missions[key] = mission
    return _missions[key]


UNFREEZE_EVERY_RUNS = 8
"""A flight freezes what it allocated before take-off (``gc.freeze`` in
:meth:`FlightSession.fly <groundstation.flight.session.FlightSession.fly>`: the link, the
TOCs, the simulator), so the collector skips it while it flies; once the run ends most of it
is cyclic garbage that no collection reaches, about 7 MB a run. A worker unfreezes every this
many runs, and the next flight's collection before take-off frees them all. It is not done
every run because that collection then walks every object of the worker (about 50 ms of CPU
at 130 000 objects), where a frozen heap costs it nothing: every eighth run pays it, and a
worker holds at most eight runs' garbage (about 60 MB)."""
_runs_frozen = 0


def _release_frozen() -> None:
    """Count a finished run; every :data:`UNFREEZE_EVERY_RUNS` runs unfreeze the heap."""
    global _runs_frozen
    _runs_frozen += 1
    if _runs_frozen >= UNFREEZE_EVERY_RUNS:
        _runs_frozen = 0
        gc.unfreeze()


def run_task(task: Task) -> RunSummary:
    """Fly one task in this process and return its JSON-able summary."""
    from groundstation.criteria.tracking import trace_figures
    from groundstation.evaluate.failure_modes import FailureMode, classify
    from groundstation.flight.session import FlightOptions, FlightSession
    from groundstation.mission.model import StepKind

    logging.getLogger("groundstation").setLevel(logging.ERROR)
    sc = Scenario.from_dict(task["scenario"])
    controller = task["controller"]
    record = task.get("record", "none")
    log_dir = task.get("log_dir")
    summary: RunSummary = {"scenario": sc.to_dict(), "controller": controller,
                               "index": sc.index}
    t0 = time.perf_counter()
    try:
        mission = _mission(task["mission"], task.get("mission_text"))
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
    _release_frozen()
    return summary


WARM_MODULES = ("groundstation.evaluate.runner", "groundstation.flight.session",
                "groundstation.sim", "groundstation.criteria.tracking",
                "groundstation.mission.loader")
"""What the fork server imports once for all the pool's workers (:func:`warm_up` finds it
there): the flight stack, and the simulator, whose import loads its compiled kernels."""


def _pool_context() -> Any:
    """The pool's start method: a fork server that has imported :data:`WARM_MODULES` (one
    import of the flight stack and the simulator for all the workers, each forked from it in
    milliseconds; the server is single-threaded and has opened no link, so a fork copies no
    cflib or numba thread), or ``spawn`` where there is no fork server (each worker then
    imports everything itself, in its initializer)."""
    import multiprocessing as mp

    if "forkserver" not in mp.get_all_start_methods():
        return get_context("spawn")
    ctx = get_context("forkserver")
    ctx.set_forkserver_preload(list(WARM_MODULES))
    return ctx


def start_pool_server() -> None:
    """Start the local pool's fork server now, without waiting for it: it imports
    :data:`WARM_MODULES` (about a second of one core) in its own process while this one
    goes on (the evaluate command's own imports, checking the mission, sampling), and the pool
    forks its workers from it later. Nothing to do where there is no fork server."""
    ctx = _pool_context()
    if ctx.get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()


def _failed(result: Any) -> bool:
    """``--record failures``: keep a flight's recording when it did not succeed (the runner's
    verdict ``ok`` is the flight's, :func:`~groundstation.evaluate.failure_modes.classify`)."""
    return not result.ok


def _pool_run(tasks: list[Task], jobs: int, progress: Progress | None,
              started: Started | None) -> list[RunSummary]:
    results: list[RunSummary | None] = [None] * len(tasks)
    if jobs <= 1:
        warm_up()
        if started:
            started(len(tasks), "1 process (this one)")
        for i, t in enumerate(tasks):
            results[i] = run_task(t)
            if progress:
                progress(results[i])  # type: ignore[arg-type]
        return results  # type: ignore[return-value]
    with ProcessPoolExecutor(max_workers=jobs, mp_context=_pool_context(),
                             initializer=warm_up) as pool:
        futures = {pool.submit(run_task, t): i for i, t in enumerate(tasks)}
        if started:
            started(len(tasks), f"{jobs} local processes")
        for f in as_completed(futures):
            results[futures[f]] = f.result()
            if progress:
                progress(results[futures[f]])  # type: ignore[arg-type]
    return results  # type: ignore[return-value]


def _dask_run(tasks: list[Task], cluster: Any, progress: Progress | None,
              started: Started | None) -> list[RunSummary]:
    try:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed

        from groundstation.evaluate.dask_warm import WarmWorkers
    except ImportError:
        raise RuntimeError(
            "--cluster needs dask.distributed, an optional extra: "
            "uv sync --extra evaluate (or pip install 'dask[distributed]')") from None
    own = not hasattr(cluster, "submit")
    client = Client(cluster) if own else cluster
    try:
        client.register_plugin(WarmWorkers(), name=WarmWorkers.name)  # also later workers
        futures = client.map(run_task, tasks, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        if started:
            threads = client.nthreads()
            started(len(tasks), f"{sum(threads.values())} Dask threads on {len(threads)} "
                    f"workers")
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
              progress: Progress | None = None, started: Started | None = None,
              ) -> list[RunSummary]:
    """Run every task; results in task order. ``cluster``: a Dask scheduler address (or a
    ``Client`` / ``LocalCluster``); otherwise a local pool of ``jobs`` processes (default:
    all cores; 1 = in this process). ``progress`` is called with each run as it finishes,
    ``started`` once before (the task count and the workers)."""
    if cluster is not None:
        return _dask_run(tasks, cluster, progress, started)
    jobs = jobs or os.cpu_count() or 1
    return _pool_run(tasks, min(jobs, max(1, len(tasks))), progress, started)
