"""Metrics as terminal text (kept apart from their computation)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from groundstation.review.metrics import Metrics


def _cm(stat: Mapping[str, Any] | None, scale: float = 100.0) -> str:
    if not stat or stat.get("rmse") is None:
        return "      -"
    return f"{stat['rmse'] * scale:5.1f}/{stat['max'] * scale:<5.1f}"


def format_metrics(m: Metrics) -> str:
    lines = ["tracking (reference − estimate), RMSE/max: x y z in cm, pitch in mrad:"]
    for name, g in m["tracking"]["by_phase"].items():
        lines.append(f"  phase {name:<8} x {_cm(g['x'])} y {_cm(g['y'])} z {_cm(g['z'])}"
                     + (f" pitch {_cm(g.get('pitch'), 1000.0)}" if "pitch" in g else "")
                     + f"  ({g['n']} ticks)")
    for name, g in m["tracking"]["by_step"].items():
        lines.append(f"  step  {name:<14} x {_cm(g['x'])} y {_cm(g['y'])} z {_cm(g['z'])}"
                     + (f" pitch {_cm(g.get('pitch'), 1000.0)}" if "pitch" in g else ""))
    for p in m["perch"]:
        pe = p["pitch_error_rad"] or {}
        lines.append(
            f"perch {p['step']} ({p['outcome']}): contact after {p['time_to_contact_s']} s, "
            f"touch after {p['time_to_touch_s']} s, perched {p['perched']}, hold "
            f"{p['hold_s']} s, slip {p['slip_m']} m (truth {p['slip_truth_m']} m), pitch error "
            f"rms {pe.get('rms')} / max {pe.get('max')} / last {pe.get('last')} rad, "
            f"{p['contact_losses']} contact losses")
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
                     f"{_cm(t['z'])} cm, pitch {_cm(t['pitch'], 1000.0)} mrad")
    return "\n".join(lines)
