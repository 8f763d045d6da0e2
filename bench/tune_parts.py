"""The parts of the perch's tuning study (``bench/tune_perch.py``, whose docstring says how it
is run): the tunables and their ranges, their injection into a mission's text, the score of a
set of runs, the pool that flies them, the progress display and the Markdown report.
"""

from __future__ import annotations

import math
import sys
import types
import typing
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import yaml
from pydantic import BaseModel

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from controllers.config import PerchConfig, load_config  # noqa: E402
from groundstation.evaluate import runner  # noqa: E402
from groundstation.evaluate.failure_modes import FailureMode  # noqa: E402
from groundstation.evaluate.scenarios import Scenario  # noqa: E402
from groundstation.mission import loader  # noqa: E402

WALL_WEIGHT = 0.05
"""The tie-breaker's weight: every run on the wall in truth is worth a twentieth of a
completed mission, so it ranks trials that complete as many missions and never outweighs
more than a few of them."""
TUMBLE_WEIGHT = 0.1
"""The tumble cut's penalty: a cut run counts a tenth of a run below any other failure (a cut
is the airframe past the tumble limit, the failure that costs hardware)."""
SIGNIFICANT_DIGITS = 4
"""A trial flies its values rounded to this many significant digits: what it reports is what
flew, and what a mission file gets is short."""
TOP = 5
"""Trials in the report's ranking."""

class ParamError(ValueError):
    """A tunable's range that cannot be tuned (the message names the parameter and why)."""


# ------------------------------------------------------------------------- the parameters


@dataclass(frozen=True)
class Param:
    """One tunable: ``controller.perch.<name>`` over ``[lo, hi]`` (log-uniform if ``log``;
    integers if ``integer``)."""

    name: str
    lo: float
    hi: float
    log: bool = False
    integer: bool = False

    def __post_init__(self) -> None:
        where = f"controller.perch.{self.name}"
        if not (math.isfinite(self.lo) and math.isfinite(self.hi)) or self.lo >= self.hi:
            raise ParamError(f"{where}: the range must be finite with lo < hi, got "
                             f"[{self.lo}, {self.hi}]")
        if self.log and self.lo <= 0:
            raise ParamError(f"{where}: a log-uniform range needs lo > 0, got {self.lo}")
        if self.integer and (self.lo != int(self.lo) or self.hi != int(self.hi)):
            raise ParamError(f"{where} is an integer: its range needs integer ends, got "
                             f"[{self.lo}, {self.hi}]")

    def suggest(self, trial: Any, exact: bool = False) -> float | int:
        """The trial's value: Optuna's suggestion, rounded (:data:`SIGNIFICANT_DIGITS`) as it
        will fly unless ``exact`` (an enqueued value, e.g. the baseline's, flies as given)."""
        if self.integer:
            return int(trial.suggest_int(self.name, int(self.lo), int(self.hi), log=self.log))
        value = float(trial.suggest_float(self.name, self.lo, self.hi, log=self.log))
        return value if exact else rounded(value)

    def describe(self) -> str:
        kind = "int" if self.integer else "float"
        return f"{self.name} ∈ [{self.lo:g}, {self.hi:g}] {kind}{' log' if self.log else ''}"


def rounded(value: float) -> float:
    """``value`` to :data:`SIGNIFICANT_DIGITS` significant digits."""
    return float(f"{value:.{SIGNIFICANT_DIGITS}g}")


def _numeric_kind(name: str, annotation: Any) -> bool:
    """True for an int field, False for a float one (``X | None`` counts as X); anything
    else cannot be tuned."""
    if isinstance(annotation, types.UnionType) or typing.get_origin(annotation) is typing.Union:
        inner = [a for a in typing.get_args(annotation) if a is not type(None)]
        annotation = inner[0] if len(inner) == 1 else annotation
    if annotation is int:
        return True
    if annotation is float:
        return False
    raise ParamError(f"controller.perch.{name} is not a number field ({annotation}): it "
                     f"cannot be tuned")


def marked_params(model: type[BaseModel] = PerchConfig) -> dict[str, Param]:
    """The fields of ``model`` marked ``json_schema_extra={"tune": [lo, hi]}`` (optional
    ``"log": True``), as :class:`Param`, in field order."""
    out: dict[str, Param] = {}
    for name, info in model.model_fields.items():
        extra = info.json_schema_extra
        if not isinstance(extra, Mapping) or "tune" not in extra:
            continue
        rng = extra["tune"]
        if (not isinstance(rng, Sequence) or len(rng) != 2
                or not all(isinstance(v, int | float) and not isinstance(v, bool)
                           for v in rng)):
            raise ParamError(f"controller.perch.{name}: its mark 'tune' must be [lo, hi], "
                             f"got {rng!r}")
        out[name] = Param(name, float(rng[0]), float(rng[1]), log=bool(extra.get("log", False)),
                          integer=_numeric_kind(name, info.annotation))
    return out


def parse_param(text: str, model: type[BaseModel] = PerchConfig) -> Param:
    """``NAME=LO:HI`` or ``NAME=LO:HI:log`` for a field of ``model``."""
    name, eq, spec = text.partition("=")
    name = name.strip()
    parts = [p.strip() for p in spec.split(":")]
    log = len(parts) == 3 and parts[2].lower() == "log"
    if not eq or len(parts) not in (2, 3) or (len(parts) == 3 and not log):
        raise ParamError(f"--param {text!r}: expected NAME=LO:HI or NAME=LO:HI:log")
    if name not in model.model_fields:
        known = ", ".join(model.model_fields)
        raise ParamError(f"--param {text!r}: controller.perch.{name} is not a field of "
                         f"PerchConfig (its fields: {known})")
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise ParamError(f"--param {text!r}: LO and HI must be numbers") from None
    return Param(name, lo, hi, log=log,
                 integer=_numeric_kind(name, model.model_fields[name].annotation))


def param_space(overrides: Sequence[str] = (),
                model: type[BaseModel] = PerchConfig) -> dict[str, Param]:
    """The marked fields, with ``--param`` ranges added or overriding."""
    space = marked_params(model)
    for text in overrides:
        p = parse_param(text, model)
        space[p.name] = p
    if not space:
        raise ParamError("nothing to tune: no PerchConfig field is marked "
                         "json_schema_extra={'tune': [lo, hi]}; pass --param NAME=LO:HI")
    return space


# ----------------------------------------------------------------------------- the missions


def inject(text: str, values: Mapping[str, float | int]) -> str:
    """The mission ``text`` with ``controller.perch.<name>: value`` for each value, every
    other key as it was (the YAML is re-emitted: its comments are not kept)."""
    data = yaml.safe_load(text)
    if not isinstance(data, dict):
        raise ValueError("the mission is not a YAML mapping")
    controller = data.get("controller")
    if controller is None:
        controller = data["controller"] = {}
    if not isinstance(controller, dict):
        raise ValueError("the mission's controller: is not a mapping")
    perch = controller.get("perch")
    if perch is None:
        perch = controller["perch"] = {}
    if not isinstance(perch, dict):
        raise ValueError("the mission's controller.perch: is not a mapping")
    perch.update(values)
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=100)


def checked(text: str, path: str, values: Mapping[str, Any] | None = None) -> Any:
    """The mission the loader makes of ``text`` (``path``'s text, with ``values`` injected
    if given: the messages say so, their lines are the injected text's);
    :class:`loader.MissionError` if it refuses."""
    source = path if not values else (
        f"{path} with " + ", ".join(f"controller.perch.{k}={v}" for k, v in values.items()))
    mission, problems = loader.check_text(text, source)
    if mission is None:
        raise loader.MissionError(problems)
    return mission


def current_values(texts: Mapping[str, str], space: Mapping[str, Param]
                   ) -> dict[str, dict[str, Any]]:
    """Per mission, each tunable as it flies today (its ``controller.perch``, else the
    field's default)."""
    out: dict[str, dict[str, Any]] = {}
    for path, text in texts.items():
        perch = load_config(checked(text, path).controller).perch
        out[path] = {name: getattr(perch, name) for name in space}
    return out


def check_ranges(texts: Mapping[str, str], space: Mapping[str, Param],
                 base: Mapping[str, Any]) -> None:
    """Both ends of every range, one parameter at a time (the others at ``base``), through
    the loader in every mission: a range the mission cannot take stops the study before it
    flies (:class:`loader.MissionError`)."""
    for p in space.values():
        for end in (p.lo, p.hi):
            value = int(end) if p.integer else end
            values = {**base, p.name: value}
            for path, text in texts.items():
                checked(inject(text, values), path, values)


# -------------------------------------------------------------------------------- the score


@dataclass
class Tally:
    """Counts over a set of runs."""

    runs: int = 0
    ok: int = 0
    on_wall: int = 0
    tumble: int = 0
    modes: dict[str, int] = field(default_factory=dict)
    """Runs per failure mode (``ok`` included), in :class:`FailureMode` order."""

    def value(self, wall_weight: float = WALL_WEIGHT, tumble_weight: float = TUMBLE_WEIGHT
              ) -> float:
        """The objective (see the module's docstring); 0 for no runs."""
        if not self.runs:
            return 0.0
        return (self.ok + wall_weight * self.on_wall - tumble_weight * self.tumble) / self.runs


def tally(runs: Sequence[Mapping[str, Any]]) -> Tally:
    """The counts of ``runs`` (run summaries, or the held-out's records of them)."""
    modes = Counter(str(r.get("failure", FailureMode.OTHER)) for r in runs)
    order = [str(m) for m in FailureMode]
    return Tally(runs=len(runs), ok=sum(bool(r.get("ok")) for r in runs),
                 on_wall=sum(bool((r.get("truth") or {}).get("perched_but_y")) for r in runs),
                 tumble=modes.get(str(FailureMode.TUMBLE_CUT), 0),
                 modes=dict(sorted(modes.items(), key=lambda kv: (
                     order.index(kv[0]) if kv[0] in order else len(order), kv[0]))))


# ------------------------------------------------------------------------------ the flights


def make_tasks(texts: Mapping[str, str], controllers: Sequence[str],
               scenarios: Sequence[Scenario]) -> list[runner.Task]:
    """Scenario-major tasks (a batch of scenarios is a contiguous slice): each scenario with
    every mission (its text as given) and every controller; nothing recorded."""
    tasks: list[runner.Task] = []
    for sc in scenarios:
        for path, text in texts.items():
            for t in runner.make_tasks(path, controllers, [sc]):
                tasks.append({**t, "mission_text": text})
    return tasks


class Flyer:
    """Flies tasks on one pool of ``jobs`` warmed worker processes kept for the study (a
    worker's warm-up costs seconds; a study flies thousands of runs), or in this process
    for ``jobs`` 1 unless ``pool`` is asked for."""

    def __init__(self, jobs: int, pool: bool | None = None) -> None:
        self.jobs = jobs
        self._pool: ProcessPoolExecutor | None = None
        if pool if pool is not None else jobs > 1:
            runner.start_pool_server()  # forks from a server that imported the flight stack
            import multiprocessing as mp

            method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
            self._pool = ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context(method),
                                             initializer=runner.warm_up)
            self.workers = f"{jobs} local processes"
        else:
            runner.warm_up()
            self.workers = "1 process (this one)"

    def fly(self, tasks: Sequence[runner.Task]) -> Iterator[tuple[int, runner.RunSummary]]:
        """(task index, summary) as each run finishes; closing the iterator early cancels
        the runs not started."""
        if self._pool is None:
            for i, t in enumerate(tasks):
                yield i, runner.run_task(t)
            return
        futures: dict[Future[runner.RunSummary], int] = {
            self._pool.submit(runner.run_task, t): i for i, t in enumerate(tasks)}
        try:
            for f in as_completed(futures):
                yield futures[f], f.result()
        finally:
            for f in futures:
                f.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class Display:
    """Progress on ``stream``: at a terminal a rich bar of the current phase's runs with the
    trial lines printed above it; elsewhere the trial lines only, plain."""

    def __init__(self, stream: TextIO | None = None, live: bool | None = None,
                 quiet: bool = False) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.live = (self.stream.isatty() if live is None else live) and not quiet
        self._bar: Any = None
        self._task: Any = None

    def phase(self, label: str, total: int) -> None:
        if not self.live:
            return
        if self._bar is None:
            from groundstation.evaluate.progress import runs_bar

            self._bar = runs_bar(self.stream)
            self._task = self._bar.add_task(label, total=total)
        else:
            self._bar.reset(self._task, total=total, description=label)

    def run_done(self) -> None:
        if self._bar is not None:
            self._bar.advance(self._task)

    def line(self, text: str) -> None:
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.console.print(text, highlight=False, markup=False)
        else:
            print(text, file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None



# ----------------------------------------------------------------------------- the report


def trial_record(t: Any) -> dict[str, Any]:
    return {"number": t.number, "state": t.state.name, "value": t.value,
            "params": t.user_attrs.get("flown", t.params),
            "baseline": bool(t.user_attrs.get("baseline")),
            "tally": t.user_attrs.get("tally"), "wall_s": t.user_attrs.get("wall_s"),
            "intermediate": {str(k): v for k, v in sorted(t.intermediate_values.items())}}


def snippet(values: Mapping[str, Any], nested: bool = False) -> str:
    """The values as YAML: the keys to paste under ``controller.perch`` (``nested``: with
    ``controller:`` and ``perch:`` above them)."""
    data: Any = {"controller": {"perch": dict(values)}} if nested else dict(values)
    return yaml.safe_dump(data, sort_keys=False)


def _pct(k: int, n: int, ci: Sequence[float]) -> str:
    if not n:
        return "–"
    return f"{100 * k / n:.0f} % ({k}/{n}; {100 * ci[0]:.0f}–{100 * ci[1]:.0f})"


def markdown(report: Mapping[str, Any]) -> str:
    meta, trials = report["meta"], report["trials"]
    done = [t for t in trials if t["state"] == "COMPLETE"]
    states = Counter(t["state"].lower() for t in trials)
    resumed = (f" ({meta['stored_trials']} stored before, {meta['new_trials']} new)"
               if meta["stored_trials"] else "")
    lines = [f"`{meta['command']}`" + (f" at {meta['commit']}" if meta.get("commit") else ""),
             "",
             f"{len(trials)} trials{resumed}: "
             f"{', '.join(f'{n} {s}' for s, n in states.items())}; this run's in "
             f"{meta['study_wall_s']:.0f} s on {meta['workers']}, "
             f"{meta['s_per_complete_trial']:.0f} s per complete trial. Training: "
             f"{meta['train_runs']} scenarios of seed {meta['train_seed']} × "
             f"{len(meta['missions'])} missions × {len(meta['controllers'])} controllers "
             f"({', '.join(meta['controllers'])}). Value: mission ok + {meta['wall_weight']} "
             f"× on the wall − {meta['tumble_weight']} × tumble cuts, per run.", ""]
    best, space = report.get("best"), report["space"]
    if best is None:
        return "\n".join([*lines, "No trial completed.", ""])
    base = next((t for t in trials if t["baseline"]), None)
    lines += [f"## Best: trial {best['number']}, value {best['value']:.4f}"
              + (f" (baseline, trial {base['number']}: {base['value']:.4f})"
                 if base and base["value"] is not None else ""), "",
              "| parameter | baseline | best | range |", "|---|---|---|---|"]
    for name, p in space.items():
        b = base["params"].get(name, "–") if base else "–"
        rng = f"[{p['lo']:g}, {p['hi']:g}]{' log' if p['log'] else ''}"
        lines.append(f"| {name} | {b} | {best['params'][name]} | {rng} |")
    lines += ["", "```yaml", snippet(best["params"], nested=True).rstrip(), "```", "",
              f"## Top {TOP} trials", "",
              "| trial | value | mission ok | on the wall | tumble cuts | "
              + " | ".join(space) + " |", "|" + "---|" * (5 + len(space))]
    for t in sorted(done, key=lambda t: -t["value"])[:TOP]:
        c = t["tally"] or {}
        lines.append(f"| {t['number']}{' (baseline)' if t['baseline'] else ''} | "
                     f"{t['value']:.4f} | {c.get('ok')}/{c.get('runs')} | {c.get('on_wall')} "
                     f"| {c.get('tumble')} | "
                     + " | ".join(str(t["params"].get(n)) for n in space) + " |")
    ho = report.get("held_out")
    if ho:
        lines += ["", f"## Held out: {ho['scenarios']} scenarios of seed {meta['test_seed']}",
                  "", "| mission | controller | variant | mission ok (95 % CI) | "
                  "on the wall in truth (95 % CI) | tumble cuts | failure modes |",
                  "|---|---|---|---|---|---|---|"]
        for r in ho["rows"]:
            modes = ", ".join(f"{k} {v}" for k, v in r["modes"].items() if k != "ok")
            lines.append(f"| {Path(r['mission']).stem} | {r['controller']} | {r['variant']} | "
                         f"{_pct(r['ok'], r['runs'], r['ok_ci95'])} | "
                         f"{_pct(r['on_wall'], r['runs'], r['on_wall_ci95'])} | {r['tumble']} "
                         f"| {modes or 'none'} |")
        if ho["best_is_baseline"]:
            lines += ["", "The baseline is the best trial: one set of flights."]
        else:
            lines += ["", f"Paired over the same runs: the best completes "
                      f"{ho['paired']['best_only']} the defaults fail, the defaults "
                      f"{ho['paired']['defaults_only']} the best fails."]
    lines += ["", "CI: Wilson 95 %. On the wall: the truth's perched state but y "
              "(docs/perch-physics.md).", ""]
    return "\n".join(lines)
