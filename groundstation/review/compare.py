"""Several flights side by side: one row per metric, one column per recording.

The rows are the numbers a controller comparison turns on: outcome, tracking RMSE per phase
and axis, the perch's figures, ‖Ŵ‖ at the end, saturation, estimate error.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypedDict

from groundstation.recording.reader import FlightLog
from groundstation.review.metrics import Metrics
from groundstation.review.summary import RecordingSummary, review


class Comparison(TypedDict):
    """The recordings compared, and per metric row its value in each (None: absent)."""

    files: list[str]
    rows: dict[str, list[Any]]


def rows_of(summary: RecordingSummary, metrics: Metrics) -> dict[str, Any]:
    """The flat metric rows of one flight (name → value)."""
    r: dict[str, Any] = {
        "mission": summary["mission"], "controller": summary["controller"],
        "ok": summary["ok"], "duration_s": summary["duration_s"],
        "steps ok": f"{sum(s['ok'] for s in summary['steps'])}/{len(summary['steps'])}",
        "events": len(summary["events"]), "overruns": summary["loop"]["overruns"],
    }
    for phase, g in metrics["tracking"]["by_phase"].items():
        for ax in ("x", "y", "z", "pitch"):
            if ax in g and g[ax]["rmse"] is not None:
                r[f"rmse {phase} {ax}"] = g[ax]["rmse"]
    for p in metrics["perch"]:
        s = p["step"]
        for k in ("time_to_contact_s", "hold_s", "slip_m", "slip_truth_m", "contact_losses"):
            r[f"{s} {k}"] = p[k]
        r[f"{s} pitch_err_rms"] = (p["pitch_error_rad"] or {}).get("rms")
    for name, ch in (metrics.get("controller") or {}).get("channels", {}).items():
        r[f"|W| last {name}"] = ch["w_norm_last"]
        r[f"saturated_s {name}"] = ch["saturated_s"]
    truth = metrics.get("estimate_vs_truth")
    if truth:
        for ax in ("x", "y", "z"):
            r[f"est-truth rmse {ax}"] = truth[ax]["rmse"]
    return r


def compare(logs: list[FlightLog]) -> Comparison:
    """``{"files": [...], "rows": {metric: [value per file]}}``."""
    per = [rows_of(*review(log)) for log in logs]
    names: dict[str, None] = {}
    for p in per:
        names.update(dict.fromkeys(p))
    return {"files": [str(log.path) for log in logs],
            "rows": {n: [p.get(n) for p in per] for n in names}}


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def format_compare(table: Comparison) -> str:
    """The table as terminal text: the files numbered, then one line per metric."""
    heads = [f"[{i + 1}]" for i in range(len(table["files"]))]
    width = max([len(n) for n in table["rows"]] + [6])
    cols = [max([len(h)] + [len(_cell(v[i])) for v in table["rows"].values()])
            for i, h in enumerate(heads)]
    lines = [f"[{i + 1}] {Path(f).name}" for i, f in enumerate(table["files"])]
    lines.append(" " * width + "  " + "  ".join(h.rjust(c) for h, c in zip(heads, cols,
                                                                            strict=True)))
    for name, vals in table["rows"].items():
        lines.append(name.ljust(width) + "  " + "  ".join(
            _cell(v).rjust(c) for v, c in zip(vals, cols, strict=True)))
    return "\n".join(lines)
