"""The end-of-flight verdict: each step's success criteria, tracking RMSE, the perch.

The criteria themselves live in :mod:`groundstation.criteria` (computed on the flight's
:class:`~groundstation.criteria.trace.FlightTrace`); this module puts them together into the
flight's :class:`~groundstation.flight.status.FlightResult`: the steps with their outcome
and criteria, the reason and the exit code (0 only when the mission finished and every
criterion held), and on ``sim://`` the perch check on the simulator's ground truth beside
them (:mod:`groundstation.criteria.truth`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from groundstation.criteria.criterion import Criterion
from groundstation.criteria.outcome import StepOutcome
from groundstation.criteria.steps import (
    CRITERIA_NOT_MET,
    perch_holds,
    step_criteria,
    step_spans,
)
from groundstation.criteria.trace import FlightTrace
from groundstation.criteria.tracking import free_rmse_m, trace_figures
from groundstation.criteria.truth import truth_perch_check
from groundstation.flight.status import FlightResult, StepReport
from groundstation.mission.executor import MissionExecutor
from groundstation.mission.model import Mission, StepKind

__all__ = ["FlightTrace", "summarise"]


def _reason(steps: list[StepReport], done: bool, failed: bool) -> str:
    if not done:
        return "mission did not finish"
    if failed:
        return "mission failed"
    if not all(s.ok for s in steps):
        bad = [f"{s.name} ({', '.join(k for k, c in s.criteria.items() if not c['ok'])})"
               if s.outcome in (StepOutcome.COMPLETE, StepOutcome.GUARD)
               else f"{s.name} ({s.outcome})"
               for s in steps if not s.ok]
        return f"{CRITERIA_NOT_MET}: " + "; ".join(bad)
    return "mission complete"


def summarise(mission: Mission, trace: FlightTrace, events: list[Mapping[str, Any]],
              executor: MissionExecutor | None, vehicle: Any = None) -> FlightResult:
    """The flight's result from its trace and its mission events (``{"t_s", "event",
    "step_index", ...}``). ``executor``: the mission executor at the end (``done``,
    ``failed``, ``touch_y_m``); ``vehicle``: the simulated vehicle on ``sim://`` (for the
    truth check), else None."""
    holds = perch_holds(trace)
    spans = step_spans(events)
    touch_y_m = executor.touch_y_m if executor is not None else None
    steps: list[StepReport] = []
    for i, step in enumerate(mission.steps):
        span = spans.get(i)
        if span is None:
            steps.append(StepReport(i, step.name, step.kind, StepOutcome.NOT_REACHED))
            continue
        crit = step_criteria(mission, trace, i, holds, touch_y_m)
        steps.append(StepReport(i, step.name, step.kind, span.outcome, span.start_s, span.end_s,
                                {k: c.as_dict() for k, c in crit.items()}))
    perch_steps = [i for i, s in enumerate(mission.steps) if s.kind == StepKind.PERCH]
    hold = max((holds.get(i, 0.0) for i in perch_steps), default=0.0)
    theta_err = pos_err = None
    for s in steps:
        if s.kind == StepKind.PERCH:
            if Criterion.THETA in s.criteria:
                theta_err = s.criteria[Criterion.THETA]["value"]
            if Criterion.POSITION_YZ in s.criteria:
                pos_err = s.criteria[Criterion.POSITION_YZ]["value"]
    done = executor is not None and executor.done
    failed = executor is not None and executor.failed
    all_ok = done and not failed and all(s.ok for s in steps)
    n = len(trace)
    result = FlightResult(
        ok=all_ok, exit_code=0 if all_ok else 1, reason=_reason(steps, done, failed),
        mission=mission.name, duration_s=round(float(trace.t_s[-1]), 3) if n else 0.0,
        steps=steps, perched=bool(trace.perched.any()), perch_hold_s=round(hold, 3),
        tracking_rmse_m=free_rmse_m(trace) if n else None,
        perch_theta_error_rad=theta_err, perch_position_error_m=pos_err,
    )
    figures = trace_figures(mission, trace) if n else None
    if figures is not None:
        result.metrics = figures.as_dict()
    if vehicle is not None:
        check = truth_perch_check(mission, trace, vehicle)
        result.truth = check.as_dict() if check is not None else {}
    return result
