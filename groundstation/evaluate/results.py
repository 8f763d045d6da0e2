"""From run summaries to numbers: success rates with 95 % Wilson intervals, RMSE and hold
distributions, and each failed run's failure mode."""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np

Z95 = 1.959963984540054

FAILURE_MODES = ("ok", "tumble cut", "geofence", "watchdog", "slide-down", "bounce-off",
                 "thrust saturation", "timeout", "criteria", "error", "other")
"""In precedence order: the first that applies names the run's failure.

- *tumble cut*: the tumble failsafe (or an e-stop, or the firmware's tumble lock);
- *geofence*: the geofence failsafe;
- *watchdog*: the link-loss / NaN / overrun failsafes, or the firmware's setpoint or
  e-stop watchdog (whatever leaves the loop without telemetry or commands in time);
- *slide-down*: the perch touched the wall, then the bumper slid (truth: sliding over
  a fifth of the perch phase, or ≥ 5 cm of height lost in it);
- *bounce-off*: it touched but stayed in contact for under half the perch phase;
- *thrust saturation*: the pitch-up stalled (truth pitch never within 0.1 rad of θd) with
  the thrust at the cap for over a third of the perch phase;
- *timeout*: a step timed out (anything else not perched in time);
- *criteria*: the mission finished but a success criterion failed (e.g. the 3 cm position);
- *error*: the run raised; *other*: none of these.
"""

_WATCHDOG_CAUSES = {"link_loss", "nan", "overruns", "ui_loss", "low_battery"}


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


def classify(s: dict[str, Any]) -> str:
    """The failure mode of one run summary (``ok`` if it succeeded); see FAILURE_MODES."""
    if s.get("error"):
        return "error"
    if s.get("ok"):
        return "ok"
    causes = set(s.get("failsafes") or [])
    reason = str(s.get("reason", "")).lower()
    estop = s.get("estop") or {}
    if "tumble" in causes or "tumble" in reason or estop:
        return "tumble cut"
    if "geofence" in causes:
        return "geofence"
    if causes & _WATCHDOG_CAUSES or "watchdog" in reason:
        return "watchdog"
    truth = s.get("truth") or {}
    frac = s.get("truth_fractions") or {}
    m = s.get("metrics") or {}
    perch_reached = "perch_contact_fraction" in m
    touched = bool(truth.get("peak_normal_n", 0.0) > 0.05)
    if perch_reached and touched and not truth.get("perched_but_y"):
        if m.get("perch_sliding_fraction", 0.0) > 0.2 or m.get("perch_z_drop_m", 0.0) >= 0.05:
            return "slide-down"
        if m.get("perch_contact_fraction", 1.0) < 0.5:
            return "bounce-off"
        theta_d_miss = frac.get("|θ-θd| < 0.1", 1.0) < 0.05
        if theta_d_miss and m.get("perch_thrust_cap_fraction", 0.0) > 1 / 3:
            return "thrust saturation"
    outcomes = [st.get("outcome") for st in s.get("steps") or []]
    if "timeout" in outcomes:
        return "timeout"
    if "success criteria not met" in reason:
        return "criteria"
    return "other"


def _dist(values: list[float]) -> dict[str, Any]:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0}
    return {"n": int(v.size), "mean": float(v.mean()), "median": float(np.median(v)),
            "p10": float(np.percentile(v, 10)), "p90": float(np.percentile(v, 90)),
            "max": float(v.max())}


def _rate(k: int, n: int) -> dict[str, Any]:
    lo, hi = wilson(k, n)
    return {"k": k, "n": n, "rate": k / n if n else None, "ci95": [lo, hi]}


METRICS = ("rmse_free_m", "rmse_z_m", "rmse_approach_m", "rmse_approach_z_m",
           "truth_rmse_free_m", "truth_rmse_z_m", "truth_rmse_approach_m")


def aggregate(runs: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per controller: rates (mission ok; truth perched; truth perched but y), metric
    distributions, hold distributions and failure-mode counts."""
    by: dict[str, list[dict[str, Any]]] = {}
    for r in runs:
        by.setdefault(r["controller"], []).append(r)
    out: dict[str, dict[str, Any]] = {}
    for c, rs in by.items():
        n = len(rs)
        truth = [r.get("truth") or {} for r in rs]
        modes = Counter(r.get("failure", "other") for r in rs)
        out[c] = {
            "runs": n,
            "mission_ok": _rate(sum(bool(r.get("ok")) for r in rs), n),
            "truth_perched": _rate(sum(bool(t.get("perched")) for t in truth), n),
            "truth_perched_but_y": _rate(sum(bool(t.get("perched_but_y")) for t in truth), n),
            "metrics": {k: _dist([(r.get("metrics") or {}).get(k) for r in rs])
                        for k in METRICS},
            "hold_s": _dist([float(r.get("perch_hold_s") or 0.0) for r in rs]),
            "truth_hold_s": _dist([float(t.get("hold_but_y_s") or 0.0) for t in truth]),
            "failure_modes": {m: modes[m] for m in FAILURE_MODES if modes[m]},
            "has_perch": any(r.get("has_perch") for r in rs),
        }
    return out


def paired_ratio(runs: list[dict[str, Any]], metric: str, a: str, b: str) -> dict[str, Any]:
    """Median over the scenarios both flew of ``metric(a) / metric(b)``, and how often a < b."""
    va = {r["index"]: (r.get("metrics") or {}).get(metric) for r in runs if r["controller"] == a}
    vb = {r["index"]: (r.get("metrics") or {}).get(metric) for r in runs if r["controller"] == b}
    pairs = [(va[i], vb[i]) for i in va if i in vb and va[i] and vb[i]]
    if not pairs:
        return {"n": 0}
    ratios = np.asarray([x / y for x, y in pairs])
    return {"n": len(pairs), "median_ratio": float(np.median(ratios)),
            "a_lower": int(np.sum(ratios < 1.0))}
