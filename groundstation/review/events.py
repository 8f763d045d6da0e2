"""Mission events of a recording as plain records, and the steps they describe.

Both the summary (steps and their outcomes) and the perch metrics (contact intervals) read
``/mission/event``; this is where its meaning lives once.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from groundstation.criteria.outcome import StepOutcome
from groundstation.criteria.steps import CRITERIA_NOT_MET

STEP_END_EVENTS = frozenset({StepOutcome.COMPLETE, StepOutcome.GUARD, StepOutcome.TIMEOUT,
                             StepOutcome.ABORT, StepOutcome.SKIPPED})
"""The mission events that end a step; the step's outcome is the event's name."""


@dataclass
class Event:
    """One ``/mission/event`` message."""

    t_s: float
    """Seconds from the recording's start."""
    event: str
    step_index: int | None
    step_name: str
    phase: str
    detail: str

    @classmethod
    def from_message(cls, t_s: float, d: Mapping[str, Any]) -> Event:
        idx = d.get("step_index")
        return cls(t_s, str(d.get("event", "")), int(idx) if idx is not None else None,
                   str(d.get("step_name", "")), str(d.get("phase", "")), str(d.get("detail", "")))


@dataclass
class Step:
    """A step of a recorded flight: its span (s from the recording's start) and outcome."""

    index: int
    name: str
    kind: str
    start_s: float
    end_s: float | None = None
    outcome: StepOutcome = StepOutcome.RUNNING
    """The event that ended it (complete, guard, timeout, abort, skipped), else running."""
    failed_criteria: list[str] = field(default_factory=list)
    """The criteria (:class:`~groundstation.criteria.criterion.Criterion`) the flight's
    reason names for it, or its outcome there (e.g. ``timeout``)."""

    @property
    def ok(self) -> bool:
        return self.outcome.ok and not self.failed_criteria


def steps_from_events(events: list[Event], end_detail: str = "") -> list[Step]:
    """Steps in order, with start/end and outcome; criteria that failed are read from the
    flight's final reason (``success criteria not met: 4:perch (position_yz); ...``), the
    only place the recording states them."""
    steps: dict[int, Step] = {}
    for ev in events:
        if ev.step_index is None:
            continue
        if ev.event == "start" and ev.step_index not in steps:
            steps[ev.step_index] = Step(ev.step_index, ev.step_name, ev.detail, ev.t_s)
        st = steps.get(ev.step_index)
        if st is not None and ev.event in STEP_END_EVENTS and st.end_s is None:
            st.end_s, st.outcome = ev.t_s, StepOutcome(ev.event)
    failed = failed_criteria(end_detail)
    for st in steps.values():
        st.failed_criteria = failed.get(st.name, [])
    return [steps[i] for i in sorted(steps)]


_REASON = re.compile(r"([^;()]+?) \(([^)]*)\)")


def failed_criteria(reason: str) -> dict[str, list[str]]:
    """``success criteria not met: 4:perch (theta, position_yz); 6:land (timeout)`` →
    ``{"4:perch": ["theta", "position_yz"], "6:land": ["timeout"]}``."""
    prefix = f"{CRITERIA_NOT_MET}:"
    if not reason.startswith(prefix):
        return {}
    out: dict[str, list[str]] = {}
    for name, crit in _REASON.findall(reason[len(prefix):]):
        out[name.strip()] = [c.strip() for c in crit.split(",") if c.strip()]
    return out
