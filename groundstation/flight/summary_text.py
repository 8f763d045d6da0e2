"""A finished flight's result as the text ``groundstation fly`` prints at the end.

Two verdicts, kept apart and named for what they are:

- **the ground station's criteria**: judged on what it measured (its estimate, the rangers,
  the perched detection); they, and only they, decide the exit code;
- **the simulator's truth** (``sim://`` only): the perch check of docs/perch-physics.md on
  the fake's true state, which the ground station never sees. It can disagree: along the
  wall (y) the estimate is the flow deck's dead reckoning, blind at the perch's tilt, and
  nothing on board measures y against the wall, so a drift there is invisible on board.

Values are shown in a pilot's units (cm, °, s: :mod:`groundstation.criteria.display`).
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping
from typing import Any

from groundstation.criteria.display import CM, DEG, criterion_text, label
from groundstation.flight.status import FlightResult, StepReport
from groundstation.mission.model import StepKind

WIDTH = 100
"""Where the explanations wrap."""
TRUTH_HOLD_S = 2.0
"""How long the truth's conditions must hold together (the value of
:data:`groundstation.criteria.truth.TRUTH_HOLD_S`, not imported: it brings numpy)."""


def _step_lines(s: StepReport) -> list[str]:
    """The step's line; its criteria packed whole into lines up to :data:`WIDTH`."""
    head = f"  {'ok ' if s.ok else 'NO '} {s.name:<14} {s.outcome:<11} "
    lines, line = [], head
    texts = [criterion_text(k, c) for k, c in s.criteria.items()]
    for i, text in enumerate(texts):
        text += "," if i < len(texts) - 1 else ""
        if line.strip() and line != head and len(line) + len(text) > WIDTH:
            lines.append(line.rstrip())
            line = " " * len(head)
        line += text + " "
    lines.append(line.rstrip())
    return lines


def _perch_measured(r: FlightResult) -> str:
    parts = [("perched" if r.perched else "never perched") + f", held {r.perch_hold_s:.1f} s"]
    if r.perch_theta_error_rad is not None:
        parts.append(f"θ error {DEG(r.perch_theta_error_rad)}")
    if r.perch_position_error_m is not None:
        parts.append(f"(y, z) error {CM(r.perch_position_error_m)}")
    return "  perch, as measured: " + ", ".join(parts)


def _truth_lines(t: Mapping[str, Any]) -> list[str]:
    if not t.get("reached", True):
        return ["  the perch phase was never reached"]
    if t.get("perched"):
        verdict = f"perched (docs/perch-physics.md's check) for {t.get('hold_s', 0):.1f} s"
    elif t.get("perched_but_y"):
        verdict = (f"NOT perched (docs/perch-physics.md's check): on the wall, everything "
                   f"but y held for {t.get('hold_but_y_s', 0):.1f} s")
    else:
        verdict = (f"NOT perched (docs/perch-physics.md's check): its conditions never held "
                   f"together for {TRUTH_HOLD_S:g} s")
    return [f"  {verdict};",
            f"    at θ {DEG(t.get('theta_rad', 0.0))}, y "
            f"{CM(t.get('y_error_m', 0.0), signed=True)}, z "
            f"{CM(t.get('z_error_m', 0.0), signed=True)} from the target, peak wall force "
            f"{t.get('peak_normal_n', 0):.2f} N"]


def _perch_ok(r: FlightResult) -> bool | None:
    """The ground station's verdict on the perch step(s) (None: no perch step reached)."""
    steps = [s for s in r.steps if s.kind == StepKind.PERCH and s.criteria]
    return all(s.ok for s in steps) if steps else None


def _why(r: FlightResult, t: Mapping[str, Any]) -> list[str]:
    """Why the two verdicts differ, when they do."""
    gs_ok, truth_ok = _perch_ok(r), bool(t.get("perched"))
    if gs_ok is None or gs_ok == truth_ok or not t.get("reached", True):
        return []
    if truth_ok:
        failed = [label(k) for s in r.steps if s.kind == StepKind.PERCH
                  for k, c in s.criteria.items() if not c["ok"]]
        return _wrap("why they differ: the vehicle did perch, but what the ground station "
                     f"measured failed its criteria ({', '.join(failed)}); the exit code "
                     "follows what was measured")
    if t.get("perched_but_y"):
        drift = t.get("estimate_y_drift_m")
        est = (f", the estimate's y {CM(drift, signed=True)} off the truth's"
               if drift is not None else "")
        return _wrap("why they differ: nothing on board measures y, the position along the "
                     "wall: the estimate there is the flow deck's dead reckoning (blind at the "
                     "perch's tilt), so its drift goes unseen. The ground station judged the "
                     f"perch {CM(r.perch_position_error_m)} from the target; the truth was "
                     f"{CM(t.get('y_error_m', 0.0), signed=True)} off in y" + est)
    fractions = t.get("fraction_of_perch_phase") or {}
    weakest = sorted(((v, k) for k, v in fractions.items() if v < 1.0))[:2]
    least = ", ".join(f"{k} {v * 100:.0f} %" for v, k in weakest)
    return _wrap("why they differ: the simulator's check needs all its conditions at once "
                 "(contact force, no slip, attitude, stillness, position) for "
                 f"{TRUTH_HOLD_S:g} s; the ground station sees neither the wall's force nor "
                 "the slip" + (f" (held least, of the perch phase: {least})" if least else ""))


def _wrap(text: str) -> list[str]:
    return textwrap.wrap(text, WIDTH, initial_indent="  ", subsequent_indent="    ")


def format_summary(r: FlightResult) -> str:
    """The end-of-flight text (see the module docstring)."""
    lines = [f"{'OK' if r.ok else 'FAILED'}: {r.reason}",
             f"mission {r.mission} on {r.uri} with {r.controller}; {r.duration_s:.1f} s flown"]
    if r.steps:
        lines.append(f"measured by the ground station (its estimate and sensors; these "
                     f"criteria decide the exit code, {r.exit_code}):")
        for s in r.steps:
            lines.extend(_step_lines(s))
        if r.tracking_rmse_m is not None:
            lines.append(f"  tracking RMSE (free flight, estimate vs reference): "
                         f"{CM(r.tracking_rmse_m)}")
        rel = r.metrics.get("release_rmse_xy_m")
        if rel is not None:
            lines.append(f"  after the release, to the touchdown: x/y RMSE {CM(rel)} (x "
                         f"{CM(r.metrics['release_rmse_x_m'])}, y "
                         f"{CM(r.metrics['release_rmse_y_m'])}), estimate vs reference")
        if any(s.kind == StepKind.PERCH for s in r.steps):
            lines.append(_perch_measured(r))
    t = r.truth
    if t:
        lines.append("simulator's truth (sim:// only: the true state, unseen on board; not "
                     "in the exit code):")
        lines.extend(_truth_lines(t))
        lines.extend(_why(r, t))
        truth_rel = r.metrics.get("truth_release_rmse_xy_m")
        if truth_rel is not None:
            lines.append(f"  after the release: x/y RMSE {CM(truth_rel)} vs the reference; its "
                         f"swing {CM(r.metrics['truth_release_swing_xy_m'])} (less the "
                         f"estimate's offset)")
    if r.failsafes or r.estop or r.loop or r.preflight:
        lines.append("the flight:")
    for f in r.failsafes:
        lines.append(f"  failsafe at {f['t_s']:.2f} s: {f['cause']} -> {f['policy']} "
                     f"({f['detail']})")
    if r.estop:
        lines.append(f"  emergency stop ({r.estop['source']}): {r.estop['reason']}; sent "
                     f"{r.estop['latency_ms']:.1f} ms after the request")
    lp = r.loop
    if lp:
        lines.append(f"  loop: {lp.get('ticks', 0)} ticks, lateness p50 "
                     f"{lp.get('lateness_p50_ms', 0):.2f} / p99 {lp.get('lateness_p99_ms', 0):.2f}"
                     f" / max {lp.get('lateness_max_ms', 0):.2f} ms, {lp.get('overruns', 0)} "
                     f"overruns, {lp.get('setpoints_sent', 0)} setpoints sent")
    if r.link.get("downlink_packets_per_s"):
        lines.append(f"  telemetry: {r.link.get('log_blocks', 0)} log blocks, "
                     f"{r.link['downlink_packets_per_s']:.0f} packets/s")
    firmware = next((ln.split(": ", 1)[1] for ln in r.preflight
                     if ln.startswith("ok   firmware: ")), None)
    if firmware:  # the firmware the flight ran on
        lines.append(f"  firmware: {firmware}")
    for line in r.preflight:
        if not line.startswith("ok"):
            lines.append(f"  preflight: {line}")
    if r.log_path:
        lines.append(f"log: {r.log_path}")
    return "\n".join(lines)

