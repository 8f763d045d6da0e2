"""``groundstation evaluate``: sample, fly, reduce, report."""

from __future__ import annotations

import os
import shlex
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypedDict

from groundstation.evaluate import runner
from groundstation.evaluate.scenarios import RANGES, sample

if TYPE_CHECKING:  # imported where used, after the pool's fork server started (main)
    from groundstation.evaluate import results
    from groundstation.evaluate.feasibility import ScenarioFeasibility

CONTROLLERS = ("chnn", "fl", "pid")


class Evaluation(TypedDict):
    """What :func:`evaluate` returns; ``files``: the paths written, by kind."""

    meta: results.Meta
    controllers: dict[str, results.ControllerStats]
    runs: list[runner.RunSummary]
    feasibility: list[ScenarioFeasibility]
    """Every scenario's verdict, in index order."""
    files: dict[str, str]


def evaluate(mission: str | Path, controllers: list[str], runs: int, seed: int = 0,
             jobs: int | None = None, out: str | Path | None = None, cluster: Any = None,
             record: str = "failures", progress: runner.Progress | None = None,
             command: str = "", started: runner.Started | None = None,
             skip_infeasible: bool = False) -> Evaluation:
    """The API behind the command: sample ``runs`` scenarios from ``seed``, judge each one's
    feasibility on its truth (:mod:`groundstation.evaluate.feasibility`), fly each with every
    controller (the infeasible ones too, unless ``skip_infeasible``), reduce over the feasible
    ones, and write the report to ``out`` if given. ``progress`` and ``started``: see
    :func:`runner.run_tasks`."""
    from groundstation.evaluate import feasibility, report, results
    from groundstation.mission import loader

    checked = loader.load(mission)  # bad input fails here, once, not in every worker
    scenarios = sample(runs, seed)
    verdicts = feasibility.judge_scenarios(checked, scenarios)
    flown = [sc for sc in scenarios if verdicts[sc.index]["feasible"] or not skip_infeasible]
    out_dir = Path(out) if out is not None else None
    tasks = runner.make_tasks(mission, controllers, flown,
                              runs_dir=out_dir / "runs" if out_dir else None,
                              record=record if out_dir else "none")
    workers = 1 if cluster is not None else min(jobs or os.cpu_count() or 1, max(1, len(tasks)))
    t0 = time.perf_counter()
    run_list = runner.run_tasks(tasks, jobs=workers, cluster=cluster, progress=progress,
                                started=started)
    wall = time.perf_counter() - t0
    feasible_runs = [r for r in run_list if verdicts[r["index"]]["feasible"]]
    stats = results.aggregate(feasible_runs, controllers)
    paired: dict[str, results.PairedRatio] = {}
    for a, b in (("chnn", "fl"), ("chnn", "pid")):
        if a in stats and b in stats:
            for metric in ("rmse_z_m", "rmse_approach_m"):
                paired[f"{metric} {a}/{b}"] = results.paired_ratio(feasible_runs, metric, a, b)
    meta: results.Meta = {
            "mission": str(mission), "controllers": controllers, "runs": runs, "seed": seed,
            "jobs": "dask" if cluster is not None else workers, "wall_s": round(wall, 1),
            "tasks": len(tasks), "command": command, "paired": paired,
            "ranges": {k: list(v) for k, v in RANGES.items()},
            "feasibility": results.feasibility_stats(
                {sc.index: sc.label() for sc in scenarios}, verdicts, run_list, controllers,
                skip_infeasible)}
    judged = [verdicts[sc.index] for sc in scenarios]
    files = report.write(out_dir, stats, run_list, meta, judged) if out_dir else {}
    return {"meta": meta, "controllers": stats, "runs": run_list, "feasibility": judged,
            "files": {k: str(v) for k, v in files.items()}}


def main(args: Any) -> int:
    controllers = [c.strip() for c in args.controllers.split(",") if c.strip()]
    bad = [c for c in controllers if c not in CONTROLLERS]
    if bad or not controllers:
        print(f"groundstation evaluate: unknown controller {bad[0] if bad else '(none)'!r}; "
              f"choose from {', '.join(CONTROLLERS)}", file=sys.stderr)
        return 2
    if args.runs < 1 or (args.jobs is not None and args.jobs < 1):
        print("groundstation evaluate: --runs and --jobs must be >= 1", file=sys.stderr)
        return 2
    if args.cluster is None and min(args.jobs or os.cpu_count() or 1,
                                    args.runs * len(controllers)) > 1:
        # the workers' imports in the fork server overlap this process's own (the mission
        # model, the report's figure) and the mission's check
        runner.start_pool_server()
    from groundstation.evaluate import report
    from groundstation.evaluate.progress import EvaluateProgress
    from groundstation.mission.loader import MissionError

    if args.out:
        _load_figure_backend()
    parts = [str(args.mission), "--controllers", ",".join(controllers), "--runs",
             str(args.runs), "--seed", str(args.seed)]
    if args.jobs:
        parts += ["--jobs", str(args.jobs)]
    if args.out:
        parts += ["--out", str(args.out)]
    if getattr(args, "skip_infeasible", False):
        parts += ["--skip-infeasible"]
    command = "groundstation evaluate " + " ".join(shlex.quote(a) for a in parts)
    display = EvaluateProgress(sys.stderr, quiet=args.quiet)
    try:
        res = evaluate(args.mission, controllers, args.runs, seed=args.seed, jobs=args.jobs,
                       out=args.out, cluster=args.cluster, record=args.record,
                       progress=display.finished, started=display.started, command=command,
                       skip_infeasible=getattr(args, "skip_infeasible", False))
    except MissionError as exc:
        display.close()
        print(str(exc), file=sys.stderr)
        return 2
    except (OSError, ValueError, RuntimeError) as exc:
        display.close()
        print(f"groundstation evaluate: {exc}", file=sys.stderr)
        return 2
    finally:
        display.close()
    print(report.markdown(res["controllers"], res["meta"]))
    for kind, path in res["files"].items():
        print(f"{kind}: {path}")
    return 0


def _load_figure_backend() -> None:
    """Import matplotlib's Agg backend for the report's figure now, while the pool's fork
    server imports the flight stack and a core is free, rather than after the last run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot
