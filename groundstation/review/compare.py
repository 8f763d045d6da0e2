"""Several flights side by side: one row per metric, one column per recording.

The rows are the numbers a controller comparison turns on: outcome (and which steps failed,
on what), tracking RMSE per phase and axis, the perch's figures, ‖Ŵ‖ at the end, saturation,
estimate error; the text shows each in a pilot's units (cm, °, s), as every summary does.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypedDict

from groundstation.criteria.criterion import Unit
from groundstation.criteria.display import label, shown
from groundstation.recording.reader import FlightLog
from groundstation.review.metrics import Metrics
from groundstation.review.summary import RecordingSummary, review


class Comparison(TypedDict):
    """The recordings compared; per metric row its value in each (None: absent), in the SI
    unit ``units`` gives it (m, rad, s; "" for counts, text and ‖Ŵ‖). The text table shows
    them in a pilot's units (cm, °, s: :mod:`groundstation.criteria.display`)."""

    files: list[str]
    rows: dict[str, list[Any]]
    units: dict[str, str]


def failed_steps(summary: RecordingSummary) -> str:
    """The steps that did not hold and why: ``4:perch: (y, z) error; 6:land: timeout``
    (a criterion by its label, else the step's outcome), ``-`` if none."""
    parts = []
    for st in summary["steps"]:
        if not st["ok"]:
            why = [label(c) for c in st["failed_criteria"]] or [st["outcome"]]
            parts.append(f"{st['name']}: {', '.join(why)}")
    return "; ".join(parts) or "-"


def rows_of(summary: RecordingSummary, metrics: Metrics) -> tuple[dict[str, Any],
                                                                  dict[str, str]]:
    """The flat metric rows of one flight (name → value) and their units (name → unit)."""
    r: dict[str, Any] = {
        "mission": summary["mission"], "controller": summary["controller"],
        "ok": summary["ok"], "duration": summary["duration_s"],
        "steps ok": f"{sum(s['ok'] for s in summary['steps'])}/{len(summary['steps'])}",
        "failed": failed_steps(summary),
        "events": len(summary["events"]), "overruns": summary["loop"]["overruns"],
    }
    u: dict[str, str] = {"duration": Unit.S}
    for phase, g in metrics["tracking"]["by_phase"].items():
        for ax in ("x", "y", "z", "pitch"):
            if ax in g and g[ax]["rmse"] is not None:
                r[f"rmse {phase} {ax}"] = g[ax]["rmse"]
                u[f"rmse {phase} {ax}"] = Unit.RAD if ax == "pitch" else Unit.M
    for p in metrics["perch"]:
        s = p["step"]
        for key, name, unit in _PERCH_ROWS:
            r[f"{s} {name}"] = p[key]
            u[f"{s} {name}"] = unit
        r[f"{s} pitch error rms"] = (p["pitch_error_rad"] or {}).get("rms")
        u[f"{s} pitch error rms"] = Unit.RAD
    for name, ch in (metrics.get("controller") or {}).get("channels", {}).items():
        r[f"|W| last {name}"] = ch["w_norm_last"]
        r[f"saturated {name}"] = ch["saturated_s"]
        u[f"saturated {name}"] = Unit.S
    truth = metrics.get("estimate_vs_truth")
    if truth:
        for ax in ("x", "y", "z"):
            r[f"est-truth rmse {ax}"] = truth[ax]["rmse"]
            u[f"est-truth rmse {ax}"] = Unit.M
    return r, {k: str(v) for k, v in u.items()}


_PERCH_ROWS = (("time_to_contact_s", "time to contact", Unit.S), ("hold_s", "hold", Unit.S),
               ("slip_m", "slip", Unit.M), ("slip_truth_m", "slip (truth)", Unit.M),
               ("contact_losses", "contact losses", ""))
"""A perch step's rows: the metric's key, the row's name, its unit."""


def compare(logs: list[FlightLog]) -> Comparison:
    """``{"files": [...], "rows": {metric: [value per file]}, "units": {metric: unit}}``."""
    per = [rows_of(*review(log)) for log in logs]
    names: dict[str, None] = {}
    units: dict[str, str] = {}
    for rows, u in per:
        names.update(dict.fromkeys(rows))
        units.update(u)
    return {"files": [str(log.path) for log in logs],
            "rows": {n: [rows.get(n) for rows, _ in per] for n in names},
            "units": {n: units.get(n, "") for n in names}}


def _cell(v: Any, unit: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return shown(unit)(v) if unit else f"{v:.4g}"
    return str(v)


def format_compare(table: Comparison) -> str:
    """The table as terminal text: the files numbered, then one line per metric."""
    heads = [f"[{i + 1}]" for i in range(len(table["files"]))]
    width = max([len(n) for n in table["rows"]] + [6])
    units = table.get("units", {})
    cells = {n: [_cell(v, units.get(n, "")) for v in vals] for n, vals in table["rows"].items()}
    cols = [max([len(h)] + [len(c[i]) for c in cells.values()]) for i, h in enumerate(heads)]
    lines = [f"[{i + 1}] {Path(f).name}" for i, f in enumerate(table["files"])]
    lines.append(" " * width + "  " + "  ".join(h.rjust(c) for h, c in zip(heads, cols,
                                                                            strict=True)))
    for name, row in cells.items():
        lines.append(name.ljust(width) + "  " + "  ".join(
            c.rjust(w) for c, w in zip(row, cols, strict=True)))
    return "\n".join(lines)
