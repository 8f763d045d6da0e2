"""Metrics as terminal text (kept apart from their computation), in the units every summary
uses (:mod:`groundstation.criteria.display`): lengths in cm, angles in degrees, times in s."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from groundstation.criteria.display import CM, DEG
from groundstation.review.metrics import Metrics

DEG_PER_RAD = DEG.factor
CM_PER_M = CM.factor


def _cm(stat: Mapping[str, Any] | None, scale: float = CM_PER_M) -> str:
    if not stat or stat.get("rmse") is None:
        return "      -"
    return f"{stat['rmse'] * scale:5.1f}/{stat['max'] * scale:<5.1f}"


def _deg(stat: Mapping[str, Any] | None) -> str:
    return _cm(stat, DEG_PER_RAD)


def format_metrics(m: Metrics) -> str:
    lines = ["tracking (reference − estimate), RMSE/max: x y z in cm, pitch in °:"]
    for name, g in m["tracking"]["by_phase"].items():
        lines.append(f"  phase {name:<8} x {_cm(g['x'])} y {_cm(g['y'])} z {_cm(g['z'])}"
                     + (f" pitch {_deg(g.get('pitch'))}" if "pitch" in g else "")
                     + f"  ({g['n']} ticks)")
    for name, g in m["tracking"]["by_step"].items():
        lines.append(f"  step  {name:<14} x {_cm(g['x'])} y {_cm(g['y'])} z {_cm(g['z'])}"
                     + (f" pitch {_deg(g.get('pitch'))}" if "pitch" in g else ""))
    for p in m["perch"]:
        pe = p["pitch_error_rad"] or {}
        lines.append(
            f"perch {p['step']} ({p['outcome']}): contact after {_s(p['time_to_contact_s'])}, "
            f"touch after {_s(p['time_to_touch_s'])}, "
            f"{'perched' if p['perched'] else 'never perched'}, hold {_s(p['hold_s'])}, "
            f"slip {CM(p['slip_m'])} (truth {CM(p['slip_truth_m'])}), "
            f"pitch error rms {DEG(pe.get('rms'))} / max {DEG(pe.get('max'))} / last "
            f"{DEG(pe.get('last'))}, {p['contact_losses']} contact losses")
    c = m.get("controller") or {}
    if c:
        lines.append(f"controller {c['controller']} ({c['samples']} samples):")
        for name, ch in c["channels"].items():
            lines.append(f"  {name:<6} ‖Ŵ‖ first {ch['w_norm_first']} last {ch['w_norm_last']} "
                         f"max {ch['w_norm_max']}; saturated {ch['saturated_s']} s, frozen "
                         f"{ch['frozen_s']} s")
    t = m.get("estimate_vs_truth")
    if t:
        lines.append(f"estimate − truth, RMSE/max: x {_cm(t['x'])} y {_cm(t['y'])} z "
                     f"{_cm(t['z'])} cm, pitch {_deg(t['pitch']).rstrip()} °")
    return "\n".join(lines)


def _s(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f} s"
