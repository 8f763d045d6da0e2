"""The perch check on the simulator's ground truth (``sim://`` only).

The perched state of docs/perch-physics.md, judged per tick on the truth: the wall's normal
force N > 0.05 N with no contact loss over 50 ms, the bumper sticking (not sliding, friction
inside μs·N), |θ − θd| < 0.1 rad, |φ|, |ψ| < 0.1 rad, |v| < 0.05 m/s, z and y within 5 cm of
the target, tilt < 60°, the thrust command below the cap. The vehicle is perched when all of
them held together for ≥ 2 s. It is reported beside the ground station's own criteria
(:mod:`groundstation.criteria.steps`): a flight that only looks perched in the estimate is
exposed.

The y condition is also reported apart ("all but y"): along the wall only the flow estimate
knows y, and its drift (decimetres over a flight) is the estimator's, not the perch's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from groundstation.criteria.columns import CONTACT_N, tilt_deg
from groundstation.criteria.criterion import TruthCondition
from groundstation.criteria.steps import (
    DEFAULT_THETA_D_RAD,
    HOLD_SLACK_S,
    perch_step_index,
    perch_target,
)
from groundstation.criteria.trace import FlightTrace
from groundstation.mission.model import Mission
from groundstation.mission.phases import MissionPhase

TRUTH_HOLD_S = 2.0
TRUTH_CONTACT_GAP_S = 0.05
"""Contact losses up to this long are bridged."""
TRUTH_POS_TOL_M = 0.05
THRUST_CAP = 60000
ATTITUDE_TOL_RAD = 0.1
STILL_MPS = 0.05
MAX_TILT_DEG = 60.0


@dataclass(frozen=True, slots=True)
class TruthPerchCheck:
    """The verdict and, where the check held best (the whole check, else all but y, else the
    perch phase's last tick), the figures. Positions in m, angles in rad, forces in N."""

    perched: bool
    """All conditions held together for ≥ 2 s."""
    hold_s: float
    """The longest window in which all of them held."""
    perched_but_y: bool
    hold_but_y_s: float
    x_m: float
    y_m: float
    z_m: float
    theta_rad: float
    y_error_m: float
    z_error_m: float
    estimate_y_drift_m: float | None
    """The estimate's y minus the truth's there."""
    peak_normal_n: float
    """Over the perch phase."""
    mean_normal_n: float
    """Over the perch phase's ticks in contact."""
    fraction_of_perch_phase: dict[TruthCondition, float]
    """Per condition, the fraction of the perch phase's ticks in which it held."""
    landed_on_floor: bool

    def as_dict(self) -> dict[str, Any]:
        """The form a flight's result carries (``FlightResult.truth``)."""
        return {
            "perched": self.perched, "hold_s": self.hold_s,
            "perched_but_y": self.perched_but_y, "hold_but_y_s": self.hold_but_y_s,
            "x_m": self.x_m, "y_m": self.y_m, "z_m": self.z_m, "theta_rad": self.theta_rad,
            "y_error_m": self.y_error_m, "z_error_m": self.z_error_m,
            "estimate_y_drift_m": self.estimate_y_drift_m,
            "peak_normal_n": self.peak_normal_n, "mean_normal_n": self.mean_normal_n,
            "fraction_of_perch_phase": dict(self.fraction_of_perch_phase),
            "landed_on_floor": self.landed_on_floor,
        }


@dataclass(frozen=True, slots=True)
class TruthPerchNotReached:
    """The mission has a perch step and the flight never entered the perch phase."""

    landed_on_floor: bool

    def as_dict(self) -> dict[str, Any]:
        return {"perched": False, "hold_s": 0.0, "reached": False,
                "landed_on_floor": self.landed_on_floor}


def longest_window(ok: np.ndarray, t: np.ndarray) -> tuple[float, int]:
    """Longest run of consecutive True rows of ``ok``, as (seconds from its first row's time
    to its last's, index of its last row; -1 if none)."""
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


def bridge_gaps(pressed: np.ndarray, gap_ticks: int) -> np.ndarray:
    """``pressed`` with its interior runs of False up to ``gap_ticks`` long set True."""
    bridged = pressed.copy()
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
    return bridged


def _landed(trace: FlightTrace, vehicle: Any) -> bool:
    """On the floor at the end: the last tick's truth, or the vehicle's now. A landing ends
    at the touchdown (the estimate under 5 cm, still), and the motors stop after the last
    tick: the last centimetre is fallen once the trace has ended."""
    truth = trace.truth
    if len(truth) and truth["on_floor"][-1]:
        return True
    now = getattr(vehicle, "truth", None)
    try:
        return bool(now().on_floor) if callable(now) else False
    except Exception:  # a vehicle that cannot say: the trace's word stands
        return False


def truth_perch_check(mission: Mission, trace: FlightTrace, vehicle: Any
                      ) -> TruthPerchCheck | TruthPerchNotReached | None:
    """The check on ``trace``'s truth (None without truth or without a perch step).
    ``vehicle``: the simulated vehicle, for its wall's μs (``config.mu_s``) and whether it is
    on the floor now."""
    if not trace.has_truth:
        return None
    tr = trace.truth
    t = trace.t_s
    rows = np.flatnonzero(trace.in_phase(MissionPhase.PERCH))
    perch_index = perch_step_index(mission)
    if perch_index is None:
        return None
    if rows.size == 0:
        return TruthPerchNotReached(_landed(trace, vehicle))
    theta_d = mission.steps[perch_index].theta_d_rad or DEFAULT_THETA_D_RAD
    target = perch_target(mission, perch_index) or (float(tr["y"][rows[0]]),
                                                    float(tr["z"][rows[0]]))
    cfg = getattr(vehicle, "config", None)
    mu_s = getattr(cfg, "mu_s", None) if cfg is not None else None
    x, y, z = tr["x"], tr["y"], tr["z"]
    speed = np.linalg.norm(np.stack([tr["vx"], tr["vy"], tr["vz"]], axis=1), axis=1)
    roll, pitch, yaw = tr["roll"], tr["pitch"], tr["yaw"]
    normal, friction = tr["normal_n"], tr["friction_n"]
    tick_s = max(1e-3, float(np.median(np.diff(t)))) if t.size > 1 else 0.01
    gap_ticks = max(1, round(TRUTH_CONTACT_GAP_S / tick_s))
    stick = ~tr["sliding"]
    if mu_s is not None:
        stick &= np.abs(friction) <= mu_s * np.maximum(normal, 0.0) + 1e-9
    cond = {
        TruthCondition.CONTACT: bridge_gaps(normal > CONTACT_N, gap_ticks),
        TruthCondition.STICK: stick,
        TruthCondition.THETA: np.abs(pitch - theta_d) < ATTITUDE_TOL_RAD,
        TruthCondition.ROLL_YAW: (np.abs(roll) < ATTITUDE_TOL_RAD)
        & (np.abs(yaw) < ATTITUDE_TOL_RAD),
        TruthCondition.SPEED: speed < STILL_MPS,
        TruthCondition.Z: np.abs(z - target[1]) < TRUTH_POS_TOL_M,
        TruthCondition.Y: np.abs(y - target[0]) < TRUTH_POS_TOL_M,
        TruthCondition.TILT: tilt_deg(roll, pitch) < MAX_TILT_DEG,
        TruthCondition.THRUST: trace.thrust < THRUST_CAP,
    }
    allc = np.ones(len(t), dtype=bool)
    for name, c in cond.items():
        if name != TruthCondition.Y:
            allc &= c
    wall_best, wall_end = longest_window(allc, t)
    allc &= cond[TruthCondition.Y]
    best, best_end = longest_window(allc, t)
    pc = rows[normal[rows] > CONTACT_N]
    at = best_end if best_end >= 0 else (wall_end if wall_end >= 0 else int(rows[-1]))
    return TruthPerchCheck(
        perched=bool(best >= TRUTH_HOLD_S - HOLD_SLACK_S),
        hold_s=round(float(best), 3),
        perched_but_y=bool(wall_best >= TRUTH_HOLD_S - HOLD_SLACK_S),
        hold_but_y_s=round(float(wall_best), 3),
        x_m=round(float(x[at]), 4), y_m=round(float(y[at]), 4), z_m=round(float(z[at]), 4),
        theta_rad=round(float(pitch[at]), 4),
        y_error_m=round(float(y[at] - target[0]), 4),
        z_error_m=round(float(z[at] - target[1]), 4),
        estimate_y_drift_m=(round(float(trace.pos[at, 1] - y[at]), 4)
                            if len(trace) > at else None),
        peak_normal_n=round(float(normal[rows].max()), 3),
        mean_normal_n=round(float(normal[pc].mean()), 3) if pc.size else 0.0,
        fraction_of_perch_phase={name: round(float(np.mean(c[rows])), 3)
                                 for name, c in cond.items()},
        landed_on_floor=_landed(trace, vehicle),
    )
