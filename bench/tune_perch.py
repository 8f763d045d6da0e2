"""Tune the perch's few parameters with Optuna (TPE) over randomised scenarios, and judge the
result on held-out scenarios the tuning never saw.

    uv run python bench/tune_perch.py [--trials 30] [--timeout-s S] [--jobs 2]
        [--missions missions/perch_fixed.yaml,missions/perch_pose_change.yaml]
        [--controllers chnn] [--param NAME=LO:HI[:log]] ...
        [--train-seed 1000] [--train-runs 60] [--test-seed 2000] [--test-runs 200]
        [--sampler-seed 0] [--prune] [--batch 10] [--storage sqlite:///tune.db]
        [--out tune.json] [--list-params]

The tunables are the fields of :class:`controllers.config.PerchConfig` (a mission's
``controller.perch.<name>``) whose ``json_schema_extra`` carries ``{"tune": [lo, hi]}``
(``"log": true``: log-uniform; an ``int`` field is tuned over integers); ``--param
NAME=LO:HI`` adds a field's range or overrides its mark (``:log`` after it: log-uniform).
``--list-params`` prints them and exits.

A trial writes its values into every mission's text (``controller.perch.<name>: value``, the
rest of the mission as it was, its comments aside), checks the result through the mission
loader (a value the loader refuses stops the study with the loader's message) and flies every
training scenario (``groundstation.evaluate.scenarios.sample(train_runs, train_seed)``) with
every mission and controller, through the evaluate runner's tasks on one pool of warmed
workers kept for the whole study. Its value, maximised, is over those runs::

    value = ok fraction + wall_weight × on-the-wall fraction − tumble_weight × tumble-cut fraction

(the truth's on the wall at θ_d "but y", and the tumble-cut failure mode of evaluate: the
tie-breaker counts a perch that held in truth although the mission failed, the penalty
makes a cut cost more than any other failure). The running value after each ``--batch``
scenarios is reported to Optuna, so ``--prune`` (Optuna's MedianPruner) can stop a trial
whose first batches are worse than the median of the trials before it. Trial 0 is the
current defaults (the missions' values, else the field defaults): the baseline. The best
trial is the highest value, the earliest among equals (the baseline wins a tie).

After the study it prints, in Markdown: the best parameters (and the same as a YAML snippet
to paste under ``controller.perch``), the top five trials, and the held-out comparison on
``--test-runs`` scenarios of ``--test-seed`` (which must differ from the train seed):
the missions as they are against the missions with the best parameters, the same scenarios,
per mission and controller: mission ok with its Wilson 95 % interval, the truth on the wall,
tumble cuts and the failure modes. ``--out FILE.json`` gets all of it (every trial with its
counts and intermediate values, the held-out runs' verdicts), and ``FILE.yaml`` beside it the
best parameters' snippet.

``--storage sqlite:///FILE.db`` keeps the study in a database: the same command again resumes
it (``--trials`` more), refused if the missions, controllers, training scenarios or ranges
differ from the stored study's (their values would not compare). A resumed sampler is seeded
with ``--sampler-seed`` plus the trials already stored, so it does not redraw them.

Cost: one trial is train_runs × missions × controllers flights (about a second of a core
each at ``--speed max``); the held-out comparison twice test_runs × missions × controllers.
Nothing is recorded (no MCAP files). The parts (the tunables, the injection, the score, the
pool, the report) are ``bench/tune_parts.py``.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import shlex
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from tune_parts import (
    ROOT,
    TUMBLE_WEIGHT,
    WALL_WEIGHT,
    Display,
    Flyer,
    Param,
    ParamError,
    Tally,
    check_ranges,
    checked,
    current_values,
    inject,
    make_tasks,
    markdown,
    param_space,
    snippet,
    tally,
    trial_record,
)

from groundstation.evaluate import runner
from groundstation.evaluate.command import CONTROLLERS
from groundstation.evaluate.results import wilson
from groundstation.evaluate.scenarios import Scenario, sample
from groundstation.mission import loader

DEFAULT_MISSIONS = ("missions/perch_fixed.yaml", "missions/perch_pose_change.yaml")

# -------------------------------------------------------------------------------- the study


@dataclass
class Weights:
    """The objective's weights (:meth:`Tally.value`)."""

    wall: float = WALL_WEIGHT
    tumble: float = TUMBLE_WEIGHT


class Objective:
    """One trial: the suggested values into every mission, every training run flown, the
    running value reported to Optuna after each batch of scenarios (and the trial pruned
    there if the pruner says so)."""

    def __init__(self, texts: Mapping[str, str], controllers: Sequence[str],
                 space: Mapping[str, Param], scenarios: Sequence[Scenario], batch: int,
                 flyer: Flyer, display: Display, weights: Weights) -> None:
        self.texts, self.controllers, self.space = dict(texts), list(controllers), dict(space)
        self.scenarios, self.batch, self.flyer = list(scenarios), batch, flyer
        self.display, self.weights = display, weights

    def __call__(self, trial: Any) -> float:
        import optuna

        exact = bool(trial.user_attrs.get("baseline"))
        values = {name: p.suggest(trial, exact) for name, p in self.space.items()}
        trial.set_user_attr("flown", values)
        texts = {path: inject(text, values) for path, text in self.texts.items()}
        for path, text in texts.items():
            checked(text, path, values)  # a value the loader refuses stops the study here
        tasks = make_tasks(texts, self.controllers, self.scenarios)
        step_runs = self.batch * len(texts) * len(self.controllers)
        ends = [min(k + step_runs, len(tasks)) for k in range(0, len(tasks), step_runs)]
        results: list[runner.RunSummary | None] = [None] * len(tasks)
        contiguous = step = 0
        t0 = time.perf_counter()
        self.display.phase(f"trial {trial.number}", len(tasks))
        stream = self.flyer.fly(tasks)
        try:
            for i, summary in stream:
                results[i] = summary
                self.display.run_done()
                while contiguous < len(tasks) and results[contiguous] is not None:
                    contiguous += 1
                while step < len(ends) and contiguous >= ends[step]:
                    t = tally(results[:ends[step]])  # type: ignore[arg-type]
                    trial.report(t.value(self.weights.wall, self.weights.tumble), step)
                    step += 1
                    if step < len(ends) and trial.should_prune():
                        self._finish(trial, t, values, t0, pruned=True)
                        raise optuna.TrialPruned(f"pruned after {t.runs} runs")
        finally:
            stream.close()
        t = tally(results)  # type: ignore[arg-type]
        return self._finish(trial, t, values, t0, pruned=False)

    def _finish(self, trial: Any, t: Tally, values: Mapping[str, Any], t0: float,
                pruned: bool) -> float:
        wall = time.perf_counter() - t0
        value = t.value(self.weights.wall, self.weights.tumble)
        trial.set_user_attr("tally", asdict(t))
        trial.set_user_attr("wall_s", round(wall, 1))
        shown = " ".join(f"{k}={v}" for k, v in values.items())
        state = f"pruned after {t.runs} runs" if pruned else f"{value:.4f}"
        self.display.line(f"trial {trial.number:>3}  {state:<22} ok {t.ok}/{t.runs}  "
                          f"wall {t.on_wall}  tumble {t.tumble}  {shown}  {wall:.0f} s")
        return value


def study_identity(args: argparse.Namespace, space: Mapping[str, Param],
                   texts: Mapping[str, str] | None = None) -> dict[str, Any]:
    """What makes two studies' values comparable: a stored study resumes only with these
    (the missions' texts by their SHA-256; the code flown is the tree's, see the report's
    ``commit``)."""
    digest = {m: hashlib.sha256(t.encode()).hexdigest() for m, t in (texts or {}).items()}
    return {"missions": list(args.missions), "mission_sha256": digest,
            "controllers": list(args.controllers),
            "train_seed": args.train_seed, "train_runs": args.train_runs,
            "wall_weight": args.wall_weight, "tumble_weight": args.tumble_weight,
            "space": {n: asdict(p) for n, p in space.items()}}


def make_study(args: argparse.Namespace, space: Mapping[str, Param],
               base: Mapping[str, Any], texts: Mapping[str, str] | None = None) -> Any:
    """The Optuna study (new, or resumed from ``--storage``), its TPE sampler seeded, the
    baseline enqueued as its first trial."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    pruner = (optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=1)
              if args.prune else optuna.pruners.NopPruner())
    study = optuna.create_study(study_name=args.study_name, storage=args.storage,
                                direction="maximize", pruner=pruner, load_if_exists=True)
    identity = study_identity(args, space, texts)
    stored = study.user_attrs.get("identity")
    if stored is not None and stored != identity:
        differ = ", ".join(k for k in identity if stored.get(k) != identity[k])
        raise ValueError(f"the stored study {args.study_name!r} was run with other settings "
                         f"({differ}): its values do not compare; use another --study-name")
    if stored is None:
        study.set_user_attr("identity", identity)
    existing = len(study.trials)
    study.sampler = optuna.samplers.TPESampler(seed=args.sampler_seed + existing)
    if existing == 0:
        study.enqueue_trial(dict(base), user_attrs={"baseline": True})
    return study


# ---------------------------------------------------------------------------- the held-out


def held_out(texts: Mapping[str, str], best: Mapping[str, Any] | None,
             controllers: Sequence[str], scenarios: Sequence[Scenario], flyer: Flyer,
             display: Display) -> dict[str, Any]:
    """The missions as they are (``defaults``) and with ``best`` injected, on the same
    scenarios; per variant, mission and controller the counts with Wilson intervals, and the
    scenarios one completes and the other does not. ``best`` None: the baseline won (the
    same flights: flown once)."""
    variants = {"defaults": dict(texts)}
    if best is not None:
        variants["best"] = {p: inject(t, best) for p, t in texts.items()}
    tasks: list[runner.Task] = []
    labels: list[tuple[str, str]] = []
    for variant, vtexts in variants.items():
        for path, text in vtexts.items():
            for t in make_tasks({path: text}, controllers, scenarios):
                tasks.append(t)
                labels.append((variant, path))
    results: list[dict[str, Any]] = [{}] * len(tasks)
    display.line(f"held-out: {len(tasks)} runs ({', '.join(variants)} on {len(scenarios)} "
                 f"scenarios × {len(texts)} missions × {len(controllers)} controllers)")
    display.phase("held-out", len(tasks))
    t0 = time.perf_counter()
    for i, summary in flyer.fly(tasks):
        results[i] = {"variant": labels[i][0], "mission": labels[i][1],
                      "controller": summary["controller"], "index": summary["index"],
                      "ok": bool(summary.get("ok")), "failure": str(summary.get("failure")),
                      "truth": {"perched_but_y": bool((summary.get("truth") or {})
                                                      .get("perched_but_y"))}}
        display.run_done()
    wall = time.perf_counter() - t0
    display.line(f"held-out: {len(tasks)} runs in {wall:.0f} s")
    rows = []
    for variant in variants:
        for path in [*texts, "all"]:
            for c in controllers:
                rs = [r for r in results if r["variant"] == variant and r["controller"] == c
                      and path in ("all", r["mission"])]
                if path == "all" and len(texts) == 1:
                    continue
                rows.append(_row(variant, path, c, rs))
    paired: dict[str, int] = {}
    if best is not None:
        by = {(r["variant"], r["mission"], r["controller"], r["index"]): r["ok"]
              for r in results}
        keys = [k[1:] for k in by if k[0] == "defaults"]
        paired = {"best_only": sum(by[("best", *k)] and not by[("defaults", *k)] for k in keys),
                  "defaults_only": sum(by[("defaults", *k)] and not by[("best", *k)]
                                       for k in keys)}
    return {"scenarios": len(scenarios), "wall_s": round(wall, 1),
            "best_is_baseline": best is None, "rows": rows, "paired": paired,
            "runs": results}


def _row(variant: str, mission: str, controller: str, runs: Sequence[Mapping[str, Any]]
         ) -> dict[str, Any]:
    t = tally(runs)
    lo, hi = wilson(t.ok, t.runs)
    wlo, whi = wilson(t.on_wall, t.runs)
    return {"variant": variant, "mission": mission, "controller": controller, "runs": t.runs,
            "ok": t.ok, "ok_ci95": [lo, hi], "on_wall": t.on_wall, "on_wall_ci95": [wlo, whi],
            "tumble": t.tumble, "modes": t.modes}



# ------------------------------------------------------------------------ the command line


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="bench/tune_perch.py", description=__doc__.splitlines()[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--missions", default=",".join(DEFAULT_MISSIONS),
                    help="comma-separated mission files (default: both perch missions)")
    ap.add_argument("--controllers", default="chnn", help="comma-separated, of "
                    + ", ".join(CONTROLLERS))
    ap.add_argument("--param", action="append", default=[], metavar="NAME=LO:HI[:log]",
                    help="tune controller.perch.NAME over [LO, HI] (adds or overrides a mark)")
    ap.add_argument("--trials", type=int, default=30, help="trials to run (this invocation)")
    ap.add_argument("--timeout-s", type=float, default=None,
                    help="start no trial after this long (a trial under way finishes)")
    ap.add_argument("--train-seed", type=int, default=1000)
    ap.add_argument("--train-runs", type=int, default=60, help="training scenarios per trial")
    ap.add_argument("--test-seed", type=int, default=2000)
    ap.add_argument("--test-runs", type=int, default=200,
                    help="held-out scenarios (0: no held-out comparison)")
    ap.add_argument("--sampler-seed", type=int, default=0, help="the TPE sampler's seed")
    ap.add_argument("--prune", action="store_true",
                    help="stop hopeless trials early (Optuna's MedianPruner)")
    ap.add_argument("--batch", type=int, default=10,
                    help="scenarios between two intermediate values")
    ap.add_argument("--wall-weight", type=float, default=WALL_WEIGHT)
    ap.add_argument("--tumble-weight", type=float, default=TUMBLE_WEIGHT)
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: cores)")
    ap.add_argument("--storage", default=None, help="e.g. sqlite:///tune.db: keep, resume")
    ap.add_argument("--study-name", default="perch")
    ap.add_argument("--out", default=None, help="FILE.json: everything; FILE.yaml: the best")
    ap.add_argument("--list-params", action="store_true", help="print the tunables and exit")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = ap.parse_args(argv)
    args.missions = [m.strip() for m in args.missions.split(",") if m.strip()]
    args.controllers = [c.strip() for c in args.controllers.split(",") if c.strip()]
    return args


def _refusal(args: argparse.Namespace) -> str | None:
    """Why these arguments cannot run a study, or None."""
    if args.test_seed == args.train_seed:
        return (f"--test-seed must differ from --train-seed (both {args.train_seed}): the "
                f"held-out scenarios must be ones the tuning never saw")
    bad = [c for c in args.controllers if c not in CONTROLLERS]
    if bad or not args.controllers:
        return (f"unknown controller {bad[0] if bad else '(none)'!r}; choose from "
                f"{', '.join(CONTROLLERS)}")
    if not args.missions:
        return "--missions names no mission"
    if min(args.trials, args.train_runs, args.batch) < 1 or args.test_runs < 0 or (
            args.jobs is not None and args.jobs < 1):
        return "--trials, --train-runs, --batch and --jobs must be >= 1, --test-runs >= 0"
    return None


def _commit() -> str | None:
    """The tree's commit (``+dirty`` if it has changes), or None outside a git checkout."""
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain"],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+dirty" if dirty else "")


def _read(path: str) -> str:
    """A mission's text: the path as given, else the repository's (the defaults are)."""
    p = Path(path)
    if not p.is_file() and not p.is_absolute() and (ROOT / p).is_file():
        p = ROOT / p
    return p.read_text(encoding="utf-8")


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    refusal = _refusal(args)
    if refusal:
        print(f"tune_perch: {refusal}", file=sys.stderr)
        return 2
    try:
        space = param_space(args.param)
    except ParamError as exc:
        print(f"tune_perch: {exc}", file=sys.stderr)
        return 2
    if args.list_params:
        for p in space.values():
            print(p.describe())
        return 0
    command = "uv run python bench/tune_perch.py " + shlex.join(
        sys.argv[1:] if argv is None else list(argv))
    try:
        texts = {m: _read(m) for m in args.missions}
        current = current_values(texts, space)
        base = current[args.missions[0]]
        check_ranges(texts, space, base)
    except loader.MissionError as exc:
        print(f"tune_perch: a mission or a range end the loader refuses:\n{exc}",
              file=sys.stderr)
        return 2
    except (OSError, ValueError) as exc:
        print(f"tune_perch: {exc}", file=sys.stderr)
        return 2
    per_trial = args.train_runs * len(texts) * len(args.controllers)
    jobs = min(args.jobs or os.cpu_count() or 1, per_trial)
    display = Display(quiet=args.quiet)
    flyer = Flyer(jobs)
    try:
        return _run(args, command, space, texts, current, base, flyer, display)
    except loader.MissionError as exc:
        display.close()
        print(f"tune_perch: a trial's values the loader refuses:\n{exc}", file=sys.stderr)
        return 2
    except ValueError as exc:
        display.close()
        print(f"tune_perch: {exc}", file=sys.stderr)
        return 2
    finally:
        display.close()
        flyer.close()


def _run(args: argparse.Namespace, command: str, space: Mapping[str, Param],
         texts: Mapping[str, str], current: Mapping[str, Mapping[str, Any]],
         base: Mapping[str, Any], flyer: Flyer, display: Display) -> int:
    import optuna

    study = make_study(args, space, base, texts)
    objective = Objective(texts, args.controllers, space, sample(args.train_runs,
                          args.train_seed), args.batch, flyer, display,
                          Weights(args.wall_weight, args.tumble_weight))
    started = datetime.now(UTC).isoformat(timespec="seconds")
    stored = sum(t.state != optuna.trial.TrialState.WAITING for t in study.trials)
    t0 = time.perf_counter()
    interrupted = False
    try:
        study.optimize(objective, n_trials=args.trials, timeout=args.timeout_s)
    except KeyboardInterrupt:
        interrupted = True
        display.line("interrupted: the report covers the trials that completed, no held-out")
    study_wall = time.perf_counter() - t0
    trials = [trial_record(t) for t in study.trials]
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    best = max(complete, key=lambda t: t.value) if complete else None
    best_values = dict(best.user_attrs["flown"]) if best else None
    held: dict[str, Any] | None = None
    if best_values is not None and args.test_runs and not interrupted:
        same = all(dict(v) == best_values for v in current.values())
        held = held_out(texts, None if same else best_values, args.controllers,
                        sample(args.test_runs, args.test_seed), flyer, display)
    display.close()
    walls = [t.user_attrs["wall_s"] for t in complete if "wall_s" in t.user_attrs]
    report: dict[str, Any] = {
        "meta": {"command": command, "started_utc": started, "commit": _commit(),
                 "missions": args.missions,
                 "controllers": args.controllers, "train_seed": args.train_seed,
                 "train_runs": args.train_runs, "test_seed": args.test_seed,
                 "test_runs": args.test_runs, "sampler": "TPE", "sampler_seed":
                 args.sampler_seed, "prune": args.prune, "batch": args.batch,
                 "wall_weight": args.wall_weight, "tumble_weight": args.tumble_weight,
                 "workers": flyer.workers, "storage": args.storage,
                 "study_name": args.study_name, "optuna": optuna.__version__,
                 "stored_trials": stored, "new_trials": len(study.trials) - stored,
                 "study_wall_s": round(study_wall, 1),
                 "s_per_complete_trial": sum(walls) / len(walls) if walls else 0.0,
                 "runs_per_trial": args.train_runs * len(texts) * len(args.controllers)},
        "space": {n: asdict(p) for n, p in space.items()},
        "current": {m: dict(v) for m, v in current.items()},
        "trials": trials,
        "best": ({"number": best.number, "value": best.value, "params": best_values}
                 if best else None),
        "best_yaml": snippet(best_values) if best_values is not None else None,
        "held_out": held,
    }
    print(markdown(report))
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(report, indent=1, default=str), encoding="utf-8")
        print(f"json: {out}")
        if best_values is not None:
            side = out.with_suffix(".yaml" if out.suffix != ".yaml" else ".best.yaml")
            side.write_text(f"# {command}\n# best trial {best.number} (value "  # type: ignore[union-attr]
                            f"{best.value:.4f}); paste under controller.perch:\n"  # type: ignore[union-attr]
                            + snippet(best_values), encoding="utf-8")
            print(f"yaml: {side}")
    return 130 if interrupted else 0


if __name__ == "__main__":
    sys.exit(main())
