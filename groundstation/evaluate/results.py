"""From run summaries to numbers: success rates with 95 % Wilson intervals, RMSE and hold
distributions, and the count of each failure mode (:mod:`groundstation.evaluate.failure_modes`).

The records are :class:`typing.TypedDict`: they are the evaluation's JSON as it is written,
and they travel between processes as plain dicts.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, TypedDict

import numpy as np

from groundstation.evaluate.failure_modes import FailureMode

Z95 = 1.959963984540054


class Rate(TypedDict):
    """k successes of n, the rate (None for n = 0) and its 95 % Wilson interval."""

    k: int
    n: int
    rate: float | None
    ci95: list[float]


class Dist(TypedDict, total=False):
    """A distribution: ``n`` always, the rest when n > 0."""

    n: int
    mean: float
    median: float
    p10: float
    p90: float
    max: float


class ControllerStats(TypedDict):
    """One controller's reduction over its runs."""

    runs: int
    mission_ok: Rate
    truth_perched: Rate
    truth_perched_but_y: Rate
    metrics: dict[str, Dist]
    hold_s: Dist
    truth_hold_s: Dist
    failure_modes: dict[FailureMode, int]
    """Only the modes that occurred, in :class:`FailureMode` order."""
    has_perch: bool


class PairedRatio(TypedDict, total=False):
    n: int
    median_ratio: float
    a_lower: int
    """Scenarios in which the first controller's metric was the lower."""


class InfeasibleScenario(TypedDict):
    """An infeasible scenario, listed apart: its index and label, the reason line
    (:meth:`~groundstation.mission.feasibility.Verdict.describe`) and each controller's
    outcome (a failure mode, or ``not flown`` under ``--skip-infeasible``)."""

    index: int
    label: str
    reason: str
    outcomes: dict[str, str]


class FeasibilityStats(TypedDict):
    """How many scenarios the pivot model judged feasible on their truth (the rates are over
    these), how many not, whether those were flown, and the infeasible ones in index order;
    ``judged`` False for a mission without a perch (every scenario counts as feasible)."""

    judged: bool
    feasible: int
    infeasible: int
    skipped: bool
    infeasible_scenarios: list[InfeasibleScenario]


NOT_FLOWN = "not flown"
"""The outcome of an infeasible scenario skipped by ``--skip-infeasible``."""


class Meta(TypedDict):
    """How the evaluation was run: its inputs, its cost, the paired ratios, the ranges
    sampled and the scenarios' feasibility."""

    mission: str
    controllers: list[str]
    runs: int
    seed: int
    jobs: int | str
    """Local workers, or ``dask``."""
    wall_s: float
    tasks: int
    command: str
    paired: dict[str, PairedRatio]
    ranges: dict[str, list[float]]
    feasibility: FeasibilityStats


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of k successes in n trials (95 % by default)."""
    if n <= 0:
        return 0.0, 1.0
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # exact at the ends (k = 0 or n), where rounding would leave the bound a hair inside
    lo = 0.0 if k == 0 else max(0.0, min(p, centre - half))
    hi = 1.0 if k == n else min(1.0, max(p, centre + half))
    return lo, hi


def _dist(values: Iterable[float | None]) -> Dist:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0}
    return {"n": int(v.size), "mean": float(v.mean()), "median": float(np.median(v)),
            "p10": float(np.percentile(v, 10)), "p90": float(np.percentile(v, 90)),
            "max": float(v.max())}


def _rate(k: int, n: int) -> Rate:
    lo, hi = wilson(k, n)
    return {"k": k, "n": n, "rate": k / n if n else None, "ci95": [lo, hi]}


METRICS = ("rmse_free_m", "rmse_z_m", "rmse_approach_m", "rmse_approach_z_m",
           "truth_rmse_free_m", "truth_rmse_z_m", "truth_rmse_approach_m")
"""The trace figures (:class:`~groundstation.criteria.tracking.TraceFigures`) reduced to
distributions."""


def aggregate(runs: Sequence[Mapping[str, Any]], controllers: Sequence[str] = ()
              ) -> dict[str, ControllerStats]:
    """Per controller: rates (mission ok; truth perched; truth perched but y), metric
    distributions, hold distributions and failure-mode counts. Each of ``controllers`` has
    an entry (of no runs if it has none here), in that order, before any other."""
    by: dict[str, list[Mapping[str, Any]]] = {c: [] for c in controllers}
    for r in runs:
        by.setdefault(r["controller"], []).append(r)
    out: dict[str, ControllerStats] = {}
    for c, rs in by.items():
        n = len(rs)
        truth = [r.get("truth") or {} for r in rs]
        modes = Counter(r.get("failure", FailureMode.OTHER) for r in rs)
        out[c] = {
            "runs": n,
            "mission_ok": _rate(sum(bool(r.get("ok")) for r in rs), n),
            "truth_perched": _rate(sum(bool(t.get("perched")) for t in truth), n),
            "truth_perched_but_y": _rate(sum(bool(t.get("perched_but_y")) for t in truth), n),
            "metrics": {k: _dist([(r.get("metrics") or {}).get(k) for r in rs])
                        for k in METRICS},
            "hold_s": _dist([float(r.get("perch_hold_s") or 0.0) for r in rs]),
            "truth_hold_s": _dist([float(t.get("hold_but_y_s") or 0.0) for t in truth]),
            "failure_modes": {m: modes[m] for m in FailureMode if modes[m]},
            "has_perch": any(r.get("has_perch") for r in rs),
        }
    return out


def feasibility_stats(labels: Mapping[int, str], verdicts: Mapping[int, Mapping[str, Any]],
                      runs: Sequence[Mapping[str, Any]], controllers: Sequence[str],
                      skipped: bool) -> FeasibilityStats:
    """The feasibility counts over the scenarios ``labels`` names (index → label) and their
    ``verdicts`` (index → :class:`~groundstation.evaluate.feasibility.ScenarioFeasibility`),
    with each infeasible one's outcome per controller from ``runs``."""
    outcome = {(r["index"], r["controller"]): str(r.get("failure", "other")) for r in runs}
    bad = sorted(i for i in labels if not verdicts[i]["feasible"])
    listed: list[InfeasibleScenario] = [
        {"index": i, "label": labels[i], "reason": str(verdicts[i]["reason"]),
         "outcomes": {c: outcome.get((i, c), NOT_FLOWN) for c in controllers}}
        for i in bad]
    return {"judged": any(v["judged"] for v in verdicts.values()),
            "feasible": len(labels) - len(bad), "infeasible": len(bad), "skipped": skipped,
            "infeasible_scenarios": listed}


def paired_ratio(runs: Sequence[Mapping[str, Any]], metric: str, a: str, b: str
                 ) -> PairedRatio:
    """Median over the scenarios both flew of ``metric(a) / metric(b)``, and how often a < b."""
    va = {r["index"]: (r.get("metrics") or {}).get(metric) for r in runs if r["controller"] == a}
    vb = {r["index"]: (r.get("metrics") or {}).get(metric) for r in runs if r["controller"] == b}
    pairs = [(va[i], vb[i]) for i in va if i in vb and va[i] and vb[i]]
    if not pairs:
        return {"n": 0}
    ratios = np.asarray([x / y for x, y in pairs])
    return {"n": len(pairs), "median_ratio": float(np.median(ratios)),
            "a_lower": int(np.sum(ratios < 1.0))}
