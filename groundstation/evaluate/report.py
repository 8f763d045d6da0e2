"""The evaluation's outputs: a Markdown table, the JSON of every number, and a figure."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from groundstation.evaluate.failure_modes import FailureMode
from groundstation.evaluate.results import ControllerStats, Dist, Meta, Rate
from groundstation.evaluate.runner import RunSummary


def _pct(rate: Rate) -> str:
    if not rate.get("n"):
        return "–"
    lo, hi = rate["ci95"]
    return f"{100 * rate['rate']:.0f} % ({rate['k']}/{rate['n']}; {100 * lo:.0f}–{100 * hi:.0f})"


def _cm(d: Dist, key: str = "median") -> str:
    return f"{100 * d[key]:.1f}" if d.get("n") else "–"  # type: ignore[literal-required]


def _feasibility_line(f: Mapping[str, Any]) -> str:
    what = ("skipped" if f["skipped"] else "flown, outside the rates")
    return (f"Feasibility (the pivot model on each scenario's truth): {f['feasible']} feasible, "
            f"{f['infeasible']} infeasible ({what}); the rates are over the feasible ones.")


def _infeasible_list(f: Mapping[str, Any]) -> list[str]:
    if not f["infeasible_scenarios"]:
        return []
    lines = ["", f"Infeasible scenarios ({f['infeasible']}):", ""]
    for s in f["infeasible_scenarios"]:
        outcomes = ", ".join(f"{c} {o}" for c, o in s["outcomes"].items())
        lines.append(f"- s{s['index']} ({s['label']}): {s['reason']} — {outcomes}")
    return lines


def markdown(stats: Mapping[str, ControllerStats], meta: Mapping[str, Any]) -> str:
    lines = [f"`{meta.get('command', '')}`", "",
             f"{meta.get('runs')} scenarios × {len(stats)} controllers, seed {meta.get('seed')}, "
             f"{meta.get('wall_s', 0):.0f} s wall on {meta.get('jobs')} workers", ""]
    feas = meta.get("feasibility")
    judged = bool(feas and feas.get("judged"))
    if judged:
        lines += [_feasibility_line(feas), ""]
    perch = any(s.get("has_perch") for s in stats.values())
    head = ["controller"]
    if judged:
        head += ["scenarios feasible / infeasible"]
    head += ["mission ok (95 % CI)"]
    if perch:
        head += ["truth perched", "truth on wall (but y)"]
    head += ["free RMSE cm median / p90", "z RMSE cm median / p90"]
    if perch:
        head += ["approach RMSE cm median", "hold s median / p90"]
    head += ["failure modes"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c, s in stats.items():
        m = s["metrics"]
        row = [c]
        if judged:
            row += [f"{feas['feasible']} / {feas['infeasible']}"]
        row += [_pct(s["mission_ok"])]
        if perch:
            row += [_pct(s["truth_perched"]), _pct(s["truth_perched_but_y"])]
        row += [f"{_cm(m['rmse_free_m'])} / {_cm(m['rmse_free_m'], 'p90')}",
                f"{_cm(m['rmse_z_m'])} / {_cm(m['rmse_z_m'], 'p90')}"]
        if perch:
            h = s["hold_s"]
            row += [_cm(m["rmse_approach_m"]),
                    f"{h['median']:.1f} / {h['p90']:.1f}" if h.get("n") else "–"]
        modes = s["failure_modes"]
        row += [", ".join(f"{k} {v}" for k, v in modes.items() if k != FailureMode.OK) or "none"]
        lines.append("| " + " | ".join(row) + " |")
    ratio = meta.get("paired")
    if ratio:
        lines += [""]
        for key, r in ratio.items():
            if r.get("n"):
                lines.append(f"- {key}: median ratio {r['median_ratio']:.2f} over {r['n']} "
                             f"paired scenarios, lower in {r['a_lower']}")
    if judged:
        lines += _infeasible_list(feas)
    lines += ["", "RMSE: estimate − reference over the free-flight phase (cm); truth perched: "
              "the perched state of docs/perch-physics.md on the simulator's truth for ≥ 2 s; "
              "CI: Wilson 95 %.", ""]
    return "\n".join(lines)


SUCCESS_COLOURS = {"mission_ok": "#2ca02c", "truth_perched": "#1f77b4",
                   "truth_perched_but_y": "#9ecae1"}
"""The success bars: the mission's verdict green (as an ``ok`` run below), the truth's blues."""
MODE_COLOURS = {
    FailureMode.OK: "#2ca02c", FailureMode.TUMBLE_CUT: "#d62728",
    FailureMode.GEOFENCE: "#ff7f0e", FailureMode.WATCHDOG: "#8c564b",
    FailureMode.SLIDE_DOWN: "#e377c2", FailureMode.BOUNCE_OFF: "#bcbd22",
    FailureMode.THRUST_SATURATION: "#9467bd", FailureMode.TIMEOUT: "#7f7f7f",
    FailureMode.CRITERIA: "#17becf", FailureMode.ERROR: "#000000", FailureMode.OTHER: "#c7c7c7",
}
"""One colour per outcome, none of them a success bar's blue: a colour means one thing in
the figure (the default cycle gave "truth perched" and the second outcome the same)."""


def figure(stats: Mapping[str, ControllerStats], runs: Sequence[RunSummary], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ctl = list(stats)
    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    # success rates with their intervals
    keys = [("mission_ok", "mission ok"), ("truth_perched", "truth perched"),
            ("truth_perched_but_y", "on wall (but y)")]
    if not any(s.get("has_perch") for s in stats.values()):
        keys = keys[:1]
    width = 0.8 / len(keys)
    for j, (k, label) in enumerate(keys):
        xs, ys, lo, hi = [], [], [], []
        for i, c in enumerate(ctl):
            r = stats[c][k]
            xs.append(i + (j - (len(keys) - 1) / 2) * width)
            ys.append(100 * (r["rate"] or 0.0))
            # the rate and its interval are stored rounded: never a negative bar
            lo.append(max(0.0, 100 * ((r["rate"] or 0.0) - r["ci95"][0])))
            hi.append(max(0.0, 100 * (r["ci95"][1] - (r["rate"] or 0.0))))
        ax[0, 0].bar(xs, ys, width, yerr=[lo, hi], capsize=3, label=label,
                     color=SUCCESS_COLOURS[k])
    ax[0, 0].set_xticks(range(len(ctl)), ctl)
    ax[0, 0].set_ylabel("success, % (95 % Wilson CI)")
    ax[0, 0].set_ylim(0, 105)
    ax[0, 0].legend(fontsize=8)
    # RMSE distributions
    for a, key, title in ((ax[0, 1], "rmse_free_m", "free-flight RMSE, cm"),
                          (ax[1, 0], "rmse_z_m", "altitude RMSE, cm")):
        data = [[100 * r["metrics"][key] for r in runs
                 if r["controller"] == c and (r.get("metrics") or {}).get(key) is not None]
                for c in ctl]
        if any(data):
            a.boxplot([d or [float("nan")] for d in data],
                      medianprops={"color": "#111111"})  # not an outcome's orange
            a.set_xticks(range(1, len(ctl) + 1), ctl)
        a.set_title(title)
        a.set_yscale("log")
    # failure modes, stacked
    bottom = [0] * len(ctl)
    for mode in FailureMode:
        counts = [stats[c]["failure_modes"].get(mode, 0) for c in ctl]
        if any(counts):
            ax[1, 1].bar(ctl, counts, bottom=bottom, label=mode, color=MODE_COLOURS[mode])
            bottom = [b + n for b, n in zip(bottom, counts, strict=True)]
    ax[1, 1].set_title("outcome of each run")
    ax[1, 1].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write(out: Path, stats: Mapping[str, ControllerStats], runs: Sequence[RunSummary],
          meta: Meta, feasibility: Sequence[Mapping[str, Any]] = ()) -> dict[str, Path]:
    """evaluation.md, evaluation.json (meta, controllers, feasibility: every scenario's
    verdict, runs: every run flown, the infeasible ones' too) and evaluation.png (of the
    feasible runs) in ``out``; their paths by kind."""
    out.mkdir(parents=True, exist_ok=True)
    md = out / "evaluation.md"
    md.write_text(markdown(stats, meta))
    js = out / "evaluation.json"
    js.write_text(json.dumps({"meta": meta, "controllers": stats,
                              "feasibility": list(feasibility), "runs": runs}, indent=1,
                             default=str))
    feas = meta.get("feasibility") or {}
    apart = {s["index"] for s in feas.get("infeasible_scenarios", ())}
    png = figure(stats, [r for r in runs if r["index"] not in apart], out / "evaluation.png")
    return {"markdown": md, "json": js, "figure": png}
