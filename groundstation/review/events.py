"""Mission events of a recording as plain records, and the steps they describe.

Both the summary (steps and their outcomes) and the perch metrics (contact intervals) read
``/mission/event``; this is where its meaning lives once.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

STEP_END_EVENTS = ("complete", "guard", "timeout", "abort", "skipped")
OK_END_EVENTS = ("complete", "guard")


@dataclass
class Event:
    t_s: float
    """Seconds from the recording's start."""
    event: str
    step_index: int | None
    step_name: str
    phase: str
    detail: str

    @classmethod
    def from_message(cls, t_s: float, d: dict[str, Any]) -> Event:
        idx = d.get("step_index")
        return cls(t_s, str(d.get("event", "")), int(idx) if idx is not None else None,
                   str(d.get("step_name", "")), str(d.get("phase", "")), str(d.get("detail", "")))


@dataclass
class Step:
    index: int
    name: str
    kind: str
    start_s: float
    end_s: float | None = None
    outcome: str = "running"
    """The event that ended it (complete, guard, timeout, abort), or running / not finished."""
    failed_criteria: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.outcome in OK_END_EVENTS and not self.failed_criteria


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
            st.end_s, st.outcome = ev.t_s, ev.event
    failed = failed_criteria(end_detail)
    for st in steps.values():
        st.failed_criteria = failed.get(st.name, [])
    return [steps[i] for i in sorted(steps)]


_REASON = re.compile(r"([^;()]+?) \(([^)]*)\)")


def failed_criteria(reason: str) -> dict[str, list[str]]:
    """``success criteria not met: 4:perch (theta, position_yz); 6:land (timeout)`` →
    ``{"4:perch": ["theta", "position_yz"], "6:land": ["timeout"]}``."""
    prefix = "success criteria not met:"
    if not reason.startswith(prefix):
        return {}
    out: dict[str, list[str]] = {}
    for name, crit in _REASON.findall(reason[len(prefix):]):
        out[name.strip()] = [c.strip() for c in crit.split(",") if c.strip()]
    return out
