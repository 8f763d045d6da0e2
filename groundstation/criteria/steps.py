"""The ground station's success criteria, per mission step, on the flight's trace.

What the ground station can know is what it measured (the estimate, the rangers, the perched
detection); these criteria decide the flight's exit code:

- take-off: |z − height| ≤ 5 cm at the step's end;
- approach: ‖p − target‖ ≤ 10 cm at the step's end;
- perch: the longest continuous perched detection ≥ the step's ``hold_s`` (20 ms of slack,
  two ticks); over the last perched run (an attempt that perched off the height and was
  retried is not where the vehicle held) max |θ − θd| < 0.1 rad and the (y, z) position
  within 3 cm of the approach target: z from the estimate while perched (the down ranger,
  unbiased at tilt), y where it touched (the wall holds y from then on, while the flow
  deck, blind beyond 45° of tilt, lets the estimate's y drift);
- land: z < 7 cm at the step's end.

Each criterion gives a :class:`CriterionResult`; :func:`step_spans` reads how each step ended
from the flight's mission events.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from groundstation.criteria.criterion import Criterion, Op, Unit
from groundstation.criteria.folded import extend_holds
from groundstation.criteria.outcome import StepOutcome
from groundstation.criteria.trace import FlightTrace
from groundstation.mission.model import Mission, StepKind

TAKEOFF_TOL_M = 0.05
APPROACH_TOL_M = 0.05
"""Half the approach's tolerance: the criterion allows twice this."""
PERCH_TARGET_TOL_M = 0.03
"""The estimated perch position against the mission's (y, z) target."""
PERCH_THETA_TOL_RAD = 0.1
LANDED_Z_M = 0.05
HOLD_SLACK_S = 0.02
"""Two ticks: a hold that ends on the tick it is due still counts."""
LANDED_SLACK_M = 0.02
DEFAULT_THETA_D_RAD = 1.0
"""θd of a perch step that does not give one."""
CRITERIA_NOT_MET = "success criteria not met"
"""How the flight's reason begins when the mission finished and a criterion failed; it goes
on ``: STEP (CRITERION, ...); STEP (OUTCOME)`` for each step that is not ok."""


@dataclass(frozen=True, slots=True)
class CriterionResult:
    """One criterion's verdict: it holds when ``value op limit`` (``slack`` allowed in the
    rule's favour); ``value`` (rounded to 4 decimals), ``limit`` and ``slack`` in ``unit``."""

    ok: bool
    value: float
    limit: float
    unit: Unit
    op: Op
    slack: float = 0.0

    @classmethod
    def judge(cls, op: Op, value: float, limit: float, unit: Unit,
              slack: float = 0.0) -> CriterionResult:
        """The verdict of ``value op limit`` (judged on the unrounded value)."""
        return cls(op.holds(value, limit, slack), round(value, 4), limit, unit, op, slack)

    def as_dict(self) -> dict[str, Any]:
        """``{"ok", "value", "op", "limit", "unit", "slack"}`` (``op`` and ``unit`` as their
        text): the form a flight's result and its JSON carry."""
        return {"ok": self.ok, "value": self.value, "op": str(self.op), "limit": self.limit,
                "unit": str(self.unit), "slack": self.slack}


StepCriteria = dict[Criterion, CriterionResult]


@dataclass(slots=True)
class StepSpan:
    """How a step that started ended, and when (s of mission time; None: not yet)."""

    outcome: StepOutcome = StepOutcome.INTERRUPTED
    start_s: float | None = None
    end_s: float | None = None


def step_spans(events: Iterable[Mapping[str, Any]]) -> dict[int, StepSpan]:
    """Per step index, its span, from the flight's mission events (``{"t_s", "event",
    "step_index", ...}``): ``start`` opens it, ``complete`` / ``guard`` / ``timeout`` end it;
    a step that started and did not end is ``interrupted``."""
    out: dict[int, StepSpan] = {}
    for ev in events:
        i = ev.get("step_index")
        if i is None:
            continue
        span = out.setdefault(int(i), StepSpan())
        e = ev.get("event")
        if e == "start":
            span.start_s = ev["t_s"]
        elif e in (StepOutcome.COMPLETE, StepOutcome.GUARD, StepOutcome.TIMEOUT):
            span.outcome = StepOutcome(e)
            span.end_s = ev["t_s"]
    return out


def perch_target(mission: Mission, perch_index: int) -> tuple[float, float] | None:
    """(y, z) of the last approach target before the perch step ``perch_index``, m."""
    for step in reversed(mission.steps[:perch_index]):
        if step.kind == StepKind.APPROACH and step.target_m is not None:
            return float(step.target_m[1]), float(step.target_m[2])
    return None


def perch_step_index(mission: Mission) -> int | None:
    """The index of the mission's first perch step, if it has one."""
    return next((i for i, s in enumerate(mission.steps) if s.kind == StepKind.PERCH), None)


def perch_holds(trace: FlightTrace) -> dict[int, float]:
    """Per step index, the longest continuous run of the perched detection (s), measured
    from the run's first tick; a run that crosses into the next step counts there too."""
    folded = trace.folded
    holds = dict(folded.holds) if folded is not None else {}
    extend_holds(trace.t_s.tolist(), trace.step.tolist(), trace.perched.tolist(), holds,
                 folded.run_start if folded is not None else None)
    return holds


def _last_run(mask: np.ndarray) -> slice | None:
    """The last run of consecutive True entries of ``mask``."""
    if not mask.any():
        return None
    last = int(np.flatnonzero(mask)[-1])
    first = last
    while first > 0 and mask[first - 1]:
        first -= 1
    return slice(first, last + 1)


def step_criteria(mission: Mission, trace: FlightTrace, i: int, holds: Mapping[int, float],
                  touch_y_m: float | None = None) -> StepCriteria:
    """The criteria of step ``i`` on the ticks it ran (none if it never ran). ``holds``:
    :func:`perch_holds`; ``touch_y_m``: where the executor saw the touch (y, m)."""
    step = mission.steps[i]
    rows = np.flatnonzero(trace.step == i)
    folded = trace.folded.last_pos if trace.folded is not None else {}
    if rows.size == 0 and i not in folded:
        return {}
    pos = trace.pos[rows] if rows.size else folded[i][None, :]
    crit: StepCriteria = {}
    if step.kind == StepKind.TAKEOFF and step.height_m is not None:
        err = abs(float(pos[-1, 2]) - step.height_m)
        crit[Criterion.HEIGHT] = CriterionResult.judge(Op.LE, err, TAKEOFF_TOL_M, Unit.M)
    elif step.kind == StepKind.APPROACH and step.target_m is not None:
        err = float(np.linalg.norm(pos[-1] - np.asarray(step.target_m)))
        crit[Criterion.POSITION] = CriterionResult.judge(Op.LE, err, APPROACH_TOL_M * 2,
                                                         Unit.M)
    elif step.kind == StepKind.PERCH:
        hold = holds.get(i, 0.0)
        need = step.hold_s or 0.0
        crit[Criterion.PERCHED_HOLD] = CriterionResult.judge(Op.GE, hold, need, Unit.S,
                                                             HOLD_SLACK_S)
        run = _last_run(trace.perched[rows]) if rows.size else None
        if run is not None:
            sel = rows[run]
            theta_d = step.theta_d_rad if step.theta_d_rad is not None else DEFAULT_THETA_D_RAD
            th_err = float(np.max(np.abs(trace.pitch[sel] - theta_d)))
            crit[Criterion.THETA] = CriterionResult.judge(Op.LT, th_err, PERCH_THETA_TOL_RAD,
                                                          Unit.RAD)
            target = perch_target(mission, i)
            if target is not None:
                held = trace.pos[sel]
                y = touch_y_m if touch_y_m is not None else float(held[0, 1])
                err = float(max(abs(y - target[0]), float(np.max(np.abs(held[:, 2] - target[1])))))
                crit[Criterion.POSITION_YZ] = CriterionResult.judge(
                    Op.LE, err, PERCH_TARGET_TOL_M, Unit.M)
    elif step.kind == StepKind.LAND:
        z = float(pos[-1, 2])
        crit[Criterion.LANDED] = CriterionResult.judge(Op.LT, z, LANDED_Z_M + LANDED_SLACK_M,
                                                       Unit.M)
    return crit
