"""The end-of-flight verdict: each step's success criteria, tracking RMSE, the perch.

What the ground station can know is what it measured (the estimate, the rangers); those
criteria decide the exit code. On ``sim://`` the simulator's ground truth is also checked
against physics doc §4.4 ("perched": N > 0.05 N with no contact loss over 50 ms, stick, |θ − 1|
< 0.1 rad, |φ|, |ψ| < 0.1, |v| < 0.05 m/s, z and y within 5 cm of the target, tilt < 60°,
thrust below the cap, all for ≥ 2 s) and reported beside them: a flight that only looks
perched in the estimate is exposed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from groundstation.flight.status import FlightResult, StepReport
from groundstation.mission.model import Mission

TAKEOFF_TOL_M = 0.05
APPROACH_TOL_M = 0.05
PERCH_TARGET_TOL_M = 0.03
"""The estimated perch position against the mission's (y, z) target."""
PERCH_THETA_TOL_RAD = 0.1
LANDED_Z_M = 0.05
TRUTH_HOLD_S = 2.0
TRUTH_CONTACT_GAP_S = 0.05
TRUTH_POS_TOL_M = 0.05
THRUST_CAP = 60000


@dataclass
class FlightTrace:
    """Per-tick columns kept in memory for the summary (100 Hz × minutes: small)."""

    t_s: list[float] = field(default_factory=list)
    step: list[int] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)
    pos: list[tuple[float, float, float]] = field(default_factory=list)
    ref: list[tuple[float, float, float]] = field(default_factory=list)
    pitch: list[float] = field(default_factory=list)
    theta_d: list[float] = field(default_factory=list)
    perched: list[bool] = field(default_factory=list)
    thrust: list[int] = field(default_factory=list)
    truth: list[tuple[float, ...]] = field(default_factory=list)
    """(x, y, z, vx, vy, vz, roll, pitch, yaw, N, friction, contact, sliding, on_floor)."""

    def add(self, t_s: float, m: Any, out: Any, sp: Any, detector: Any, truth: Any) -> None:
        self.t_s.append(t_s)
        self.step.append(int(out.step_index))
        self.phase.append(out.reference.phase if out.phase != "ground" else "ground")
        p = m.pos_m
        self.pos.append((float(p[0]), float(p[1]), float(p[2])))
        r = out.reference.pos_m
        self.ref.append((float(r[0]), float(r[1]), float(r[2])))
        self.pitch.append(float(m.rpy_rad[1]))
        self.theta_d.append(float(out.reference.theta_d_rad))
        self.perched.append(bool(detector.perched))
        self.thrust.append(int(sp.thrust))
        if truth is not None:
            self.truth.append((
                truth.x_m, truth.y_m, truth.z_m, truth.vx_mps, truth.vy_mps, truth.vz_mps,
                truth.roll_rad, truth.pitch_rad, truth.yaw_rad, truth.wall_normal_n,
                truth.wall_friction_n, float(truth.wall_contact), float(truth.wall_sliding),
                float(truth.on_floor)))


def _crit(ok: bool, value: Any, limit: Any, unit: str = "") -> dict[str, Any]:
    if isinstance(value, float):
        value = round(value, 4)
    return {"ok": bool(ok), "value": value, "limit": limit, "unit": unit}


def _perch_target(mission: Mission, perch_index: int) -> tuple[float, float] | None:
    """(y, z) of the last approach target before the perch step."""
    for step in reversed(mission.steps[:perch_index]):
        if step.kind == "approach" and step.target_m is not None:
            return float(step.target_m[1]), float(step.target_m[2])
    return None


def _rows(trace: FlightTrace, index: int) -> np.ndarray:
    return np.flatnonzero(np.asarray(trace.step) == index)


def _step_criteria(mission: Mission, trace: FlightTrace, i: int,
                   perch_hold: dict[int, float], touch_y_m: float | None = None
                   ) -> dict[str, Any]:
    step = mission.steps[i]
    rows = _rows(trace, i)
    if rows.size == 0:
        return {}
    pos = np.asarray(trace.pos)[rows]
    crit: dict[str, Any] = {}
    if step.kind == "takeoff" and step.height_m is not None:
        err = abs(float(pos[-1, 2]) - step.height_m)
        crit["height"] = _crit(err <= TAKEOFF_TOL_M, err, TAKEOFF_TOL_M, "m")
    elif step.kind == "approach" and step.target_m is not None:
        err = float(np.linalg.norm(pos[-1] - np.asarray(step.target_m)))
        crit["position"] = _crit(err <= APPROACH_TOL_M * 2, err, APPROACH_TOL_M * 2, "m")
    elif step.kind == "perch":
        hold = perch_hold.get(i, 0.0)
        need = step.hold_s or 0.0
        crit["perched_hold"] = _crit(hold >= need - 0.02, hold, need, "s")
        perched = np.asarray(trace.perched)[rows]
        if perched.any():
            # the last perched run: an attempt that perched off the height and was retried
            # (the executor's perch_attempts) is not where the vehicle held
            last = int(np.flatnonzero(perched)[-1])
            first = last
            while first > 0 and perched[first - 1]:
                first -= 1
            sel = rows[first:last + 1]
            th = np.asarray(trace.pitch)[sel]
            theta_d = step.theta_d_rad if step.theta_d_rad is not None else 1.0
            th_err = float(np.max(np.abs(th - theta_d)))
            crit["theta"] = _crit(th_err < PERCH_THETA_TOL_RAD, th_err, PERCH_THETA_TOL_RAD, "rad")
            target = _perch_target(mission, i)
            if target is not None:
                # z: the height estimate while perched (the down ranger, unbiased at tilt);
                # y: where it touched: the wall holds y from then on, while the estimate's
                # y drifts (the flow deck is blind beyond 45° of tilt)
                z = np.asarray(trace.pos)[sel][:, 2]
                y = touch_y_m if touch_y_m is not None else float(np.asarray(trace.pos)[sel][0, 1])
                err = float(max(abs(y - target[0]), float(np.max(np.abs(z - target[1])))))
                crit["position_yz"] = _crit(err <= PERCH_TARGET_TOL_M, err, PERCH_TARGET_TOL_M,
                                            "m")
    elif step.kind == "land":
        z = float(pos[-1, 2])
        crit["landed"] = _crit(z < LANDED_Z_M + 0.02, z, LANDED_Z_M + 0.02, "m")
    return crit


def _outcomes(mission: Mission, events: list[dict[str, Any]]) -> dict[int, dict[str, Any]]:
    out: dict[int, dict[str, Any]] = {}
    for ev in events:
        i = ev.get("step_index")
        if i is None:
            continue
        o = out.setdefault(int(i), {"outcome": "interrupted", "start_s": None, "end_s": None})
        e = ev.get("event")
        if e == "start":
            o["start_s"] = ev["t_s"]
        elif e in ("complete", "guard"):
            o["outcome"] = "guard" if e == "guard" else "complete"
            o["end_s"] = ev["t_s"]
        elif e == "timeout":
            o["outcome"] = "timeout"
            o["end_s"] = ev["t_s"]
    return out


def _perch_holds(trace: FlightTrace) -> dict[int, float]:
    """Longest continuous run of the perched detection, per step (s)."""
    holds: dict[int, float] = {}
    t = trace.t_s
    run_start: float | None = None
    for k, p in enumerate(trace.perched):
        s = trace.step[k]
        if p and run_start is None:
            run_start = t[k]
        if run_start is not None:
            holds[s] = max(holds.get(s, 0.0), t[k] - run_start)
        if not p:
            run_start = None
    return holds


def _longest_window(ok: np.ndarray, t: np.ndarray) -> tuple[float, int]:
    """Longest run of consecutive True rows, as (seconds, index of its last row)."""
    best, best_end, start = 0.0, -1, None
    for k in range(len(t)):
        if ok[k]:
            if start is None:
                start = k
            dur = t[k] - t[start]
            if dur > best:
                best, best_end = dur, k
        else:
            start = None
    return float(best), best_end


def _landed(tr: np.ndarray, vehicle: Any) -> bool:
    """On the floor at the end: the last tick's truth, or the vehicle's now. A landing ends
    at the touchdown (the estimate under 5 cm, still), and the motors stop after the last
    tick: the last centimetre is fallen once the trace has ended."""
    if tr.size and tr[-1, 13] > 0.5:
        return True
    truth = getattr(vehicle, "truth", None)
    try:
        return bool(truth().on_floor) if callable(truth) else False
    except Exception:  # a vehicle that cannot say: the trace's word stands
        return False


def truth_perch_check(mission: Mission, trace: FlightTrace, vehicle: Any) -> dict[str, Any]:
    """Physics doc §4.4 on the simulator's ground truth: the longest window (s) in which
    every condition held, and the figures at its best."""
    if not trace.truth:
        return {}
    tr = np.asarray(trace.truth)
    t = np.asarray(trace.t_s)
    perch_rows = [k for k, ph in enumerate(trace.phase) if ph == "perch"]
    perch_index = next((i for i, s in enumerate(mission.steps) if s.kind == "perch"), None)
    if perch_index is None:
        return {}
    if not perch_rows:
        return {"perched": False, "hold_s": 0.0, "reached": False,
                "landed_on_floor": _landed(tr, vehicle)}
    theta_d = mission.steps[perch_index].theta_d_rad or 1.0
    target = _perch_target(mission, perch_index) or (float(tr[perch_rows[0], 1]),
                                                     float(tr[perch_rows[0], 2]))
    mu_s = None
    cfg = getattr(vehicle, "config", None)
    if cfg is not None:
        mu_s = getattr(cfg, "mu_s", None)
    x, y, z = tr[:, 0], tr[:, 1], tr[:, 2]
    speed = np.linalg.norm(tr[:, 3:6], axis=1)
    roll, pitch, yaw = tr[:, 6], tr[:, 7], tr[:, 8]
    normal, friction = tr[:, 9], tr[:, 10]
    sliding = tr[:, 12] > 0.5
    tilt = np.degrees(np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1, 1)))
    thrust = np.asarray(trace.thrust)
    pressed = normal > 0.05
    # no contact loss longer than 50 ms: bridge short gaps
    bridged = pressed.copy()
    tick_s = max(1e-3, float(np.median(np.diff(t)))) if t.size > 1 else 0.01
    gap_ticks = max(1, round(TRUTH_CONTACT_GAP_S / tick_s))
    k = 0
    while k < len(pressed):
        if not pressed[k]:
            j = k
            while j < len(pressed) and not pressed[j]:
                j += 1
            if k > 0 and j < len(pressed) and j - k <= gap_ticks:
                bridged[k:j] = True
            k = j
        else:
            k += 1
    stick = ~sliding
    if mu_s is not None:
        stick &= np.abs(friction) <= mu_s * np.maximum(normal, 0.0) + 1e-9
    cond = {
        "contact N > 0.05 N": bridged,
        "stick": stick,
        "|θ-θd| < 0.1": np.abs(pitch - theta_d) < 0.1,
        "|φ|,|ψ| < 0.1": (np.abs(roll) < 0.1) & (np.abs(yaw) < 0.1),
        "|v| < 0.05": speed < 0.05,
        "z ±0.05": np.abs(z - target[1]) < TRUTH_POS_TOL_M,
        "y ±0.05": np.abs(y - target[0]) < TRUTH_POS_TOL_M,
        "tilt < 60°": tilt < 60.0,
        "thrust < cap": thrust < THRUST_CAP,
    }
    allc = np.ones(len(t), dtype=bool)
    for name, c in cond.items():
        if name != "y ±0.05":
            allc &= c
    # the y condition apart: along the wall only the flow estimate knows y, and its drift
    # (decimetres over a flight at 1.5 m) is the estimator's, not the perch's
    wall_best, wall_end = _longest_window(allc, t)
    allc &= cond["y ±0.05"]
    best, best_end = _longest_window(allc, t)
    rows = np.asarray(perch_rows)
    held = {name: float(np.mean(c[rows])) for name, c in cond.items()}
    pc = rows[normal[rows] > 0.05]
    # the figures where it held best: the whole check, else the check but for y, else the end
    at = best_end if best_end >= 0 else (wall_end if wall_end >= 0 else int(rows[-1]))
    return {
        "perched": bool(best >= TRUTH_HOLD_S - 0.02),
        "hold_s": round(float(best), 3),
        "perched_but_y": bool(wall_best >= TRUTH_HOLD_S - 0.02),
        "hold_but_y_s": round(float(wall_best), 3),
        "x_m": round(float(x[at]), 4), "y_m": round(float(y[at]), 4), "z_m": round(float(z[at]), 4),
        "theta_rad": round(float(pitch[at]), 4),
        "y_error_m": round(float(y[at] - target[0]), 4),
        "z_error_m": round(float(z[at] - target[1]), 4),
        "estimate_y_drift_m": (round(float(trace.pos[at][1] - y[at]), 4)
                               if len(trace.pos) > at else None),
        "peak_normal_n": round(float(normal[rows].max()), 3) if rows.size else 0.0,
        "mean_normal_n": round(float(normal[pc].mean()), 3) if pc.size else 0.0,
        "fraction_of_perch_phase": {k: round(v, 3) for k, v in held.items()},
        "landed_on_floor": _landed(tr, vehicle),
    }


def summarise(mission: Mission, trace: FlightTrace, events: list[dict[str, Any]],
              executor: Any, vehicle: Any = None) -> FlightResult:
    holds = _perch_holds(trace)
    outcomes = _outcomes(mission, events)
    steps: list[StepReport] = []
    for i, step in enumerate(mission.steps):
        o = outcomes.get(i)
        if o is None:
            steps.append(StepReport(i, step.name, step.kind, "not reached"))
            continue
        steps.append(StepReport(i, step.name, step.kind, o["outcome"], o["start_s"], o["end_s"],
                                _step_criteria(mission, trace, i, holds,
                                               getattr(executor, "touch_y_m", None))))
    pos = np.asarray(trace.pos) if trace.pos else np.zeros((0, 3))
    ref = np.asarray(trace.ref) if trace.ref else np.zeros((0, 3))
    free = np.asarray([ph == "free" for ph in trace.phase], dtype=bool)
    rmse = None
    if free.any():
        d = pos[free] - ref[free]
        rmse = float(math.sqrt(float(np.mean(np.sum(d * d, axis=1)))))
    perch_steps = [i for i, s in enumerate(mission.steps) if s.kind == "perch"]
    hold = max((holds.get(i, 0.0) for i in perch_steps), default=0.0)
    perched = any(np.asarray(trace.perched)) if trace.perched else False
    theta_err = pos_err = None
    for s in steps:
        if s.kind == "perch":
            if "theta" in s.criteria:
                theta_err = s.criteria["theta"]["value"]
            if "position_yz" in s.criteria:
                pos_err = s.criteria["position_yz"]["value"]
    done = bool(getattr(executor, "done", False))
    failed = bool(getattr(executor, "failed", False))
    all_ok = done and not failed and all(s.ok for s in steps)
    if not done:
        reason = "mission did not finish"
    elif failed:
        reason = "mission failed"
    elif not all(s.ok for s in steps):
        bad = [f"{s.name} ({', '.join(k for k, c in s.criteria.items() if not c['ok'])})"
               if s.outcome in ("complete", "guard") else f"{s.name} ({s.outcome})"
               for s in steps if not s.ok]
        reason = "success criteria not met: " + "; ".join(bad)
    else:
        reason = "mission complete"
    result = FlightResult(
        ok=all_ok, exit_code=0 if all_ok else 1, reason=reason, mission=mission.name,
        duration_s=round(trace.t_s[-1], 3) if trace.t_s else 0.0, steps=steps,
        perched=bool(perched), perch_hold_s=round(hold, 3), tracking_rmse_m=rmse,
        perch_theta_error_rad=theta_err, perch_position_error_m=pos_err,
    )
    if vehicle is not None:
        result.truth = truth_perch_check(mission, trace, vehicle)
    return result
