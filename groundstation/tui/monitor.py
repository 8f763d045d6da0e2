"""What the console derives from the stream of published states, without Textual.

The flight publishes only its *latest* state (shared memory; docs/architecture.md, the
processes); the console reads it once a frame. This object turns those reads into what the
flight screen shows beyond one state: the plots' recent history (z, x and pitch against their
references), when the current step started (its progress), the loop rate (ticks over wall
time), and the event-log lines (state, step, failsafe and message changes), so the widgets
only draw.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from groundstation.flight.status import FlightState, FlightStatus
from groundstation.mission.loader import step_time_s
from groundstation.mission.model import Mission
from groundstation.tui.format import FLYING_STATES, clock, deg

_BEFORE_TAKEOFF = (FlightState.CONNECTING, FlightState.PREFLIGHT, FlightState.READY)

HISTORY_S = 20.0
"""The plots show the last 20 s of mission time."""
RATE_WINDOW_S = 1.0


@dataclass
class StepView:
    index: int
    name: str
    kind: str
    planned_s: float | None
    timeout_s: float | None
    state: str
    """done, current, pending."""
    progress: float
    """0..1 for the current step (elapsed over planned, or over the timeout), 1 when done."""
    elapsed_s: float


class FlightMonitor:
    """Feed it every read (``update``); read the derived views."""

    def __init__(self, mission: Mission | None, history_s: float = HISTORY_S) -> None:
        self.mission = mission
        self.history_s = history_s
        self.status: FlightStatus | None = None
        self.seq = 0
        self.series: dict[str, deque[float]] = {
            k: deque() for k in ("t", "z", "z_ref", "x", "x_ref", "pitch", "pitch_ref")}
        self._events: list[str] = []
        self._step_index = -1
        self._step_start_t = 0.0
        self._done_through = -1
        self._rate_mark: tuple[float, int] | None = None
        self.loop_rate_hz = 0.0
        self.frames = 0

    # -- feeding -----------------------------------------------------------------------------
    def update(self, seq: int, st: FlightStatus | None, now_s: float) -> bool:
        """One read of the shared state at wall time ``now_s``; True if it was new."""
        self._rate(st, now_s)
        if st is None or seq == self.seq:
            return False
        prev = self.status
        self.seq = seq
        self.status = st
        self.frames += 1
        self._note_changes(prev, st)
        if st.state in FLYING_STATES or (st.t_s > 0 and st.state != FlightState.READY):
            self._append(st)
        return True

    def note(self, line: str) -> None:
        """A line from the console itself (a command sent, an e-stop pressed)."""
        t = self.status.t_s if self.status is not None else 0.0
        self._events.append(f"{clock(t)}  {line}")

    def drain_events(self) -> list[str]:
        out, self._events = self._events, []
        return out

    def _rate(self, st: FlightStatus | None, now_s: float) -> None:
        ticks = st.ticks if st is not None else 0
        if self._rate_mark is None or ticks < self._rate_mark[1]:
            self._rate_mark = (now_s, ticks)
            return
        t0, k0 = self._rate_mark
        if now_s - t0 >= RATE_WINDOW_S:
            self.loop_rate_hz = (ticks - k0) / (now_s - t0)
            self._rate_mark = (now_s, ticks)

    def _append(self, st: FlightStatus) -> None:
        s = self.series
        if s["t"] and st.t_s < s["t"][-1]:
            for q in s.values():
                q.clear()
        s["t"].append(st.t_s)
        s["z"].append(st.pos_m[2])
        s["z_ref"].append(st.ref_m[2])
        s["x"].append(st.pos_m[0])
        s["x_ref"].append(st.ref_m[0])
        s["pitch"].append(deg(st.rpy_rad[1]))
        s["pitch_ref"].append(deg(st.theta_d_rad))
        while s["t"] and s["t"][0] < st.t_s - self.history_s:
            for q in s.values():
                q.popleft()

    def _note_changes(self, prev: FlightStatus | None, st: FlightStatus) -> None:
        t = clock(st.t_s)
        if prev is None or prev.state != st.state:
            self._events.append(f"{t}  state {st.state}")
        if st.step_name and (prev is None or prev.step_name != st.step_name) \
                and st.state not in _BEFORE_TAKEOFF:
            self._events.append(f"{t}  step {st.step_name}")
        if st.step_index != self._step_index:
            if self._step_index >= 0:
                self._done_through = max(self._done_through, self._step_index)
            self._step_index = st.step_index
            self._step_start_t = st.t_s
        if st.failsafe and (prev is None or prev.failsafe != st.failsafe):
            self._events.append(f"{t}  FAILSAFE {st.failsafe}")
        if st.message and (prev is None or prev.message != st.message):
            self._events.append(f"{t}  {st.message}")

    # -- views -------------------------------------------------------------------------------
    def steps(self) -> list[StepView]:
        """The mission's steps: done, the current one with its progress, pending."""
        if self.mission is None:
            return []
        st = self.status
        started = st is not None and st.state not in _BEFORE_TAKEOFF
        ended = st is not None and st.state == FlightState.DONE
        out = []
        for i, step in enumerate(self.mission.steps):
            planned = step_time_s(step)
            elapsed = 0.0
            progress = 0.0
            if not started:
                state = "pending"
            elif ended or i < self._step_index or i <= self._done_through:
                state, progress = "done", 1.0
            elif i == self._step_index:
                state = "current"
                elapsed = max(0.0, (st.t_s if st else 0.0) - self._step_start_t)
                span = planned or step.timeout_s
                progress = min(1.0, elapsed / span) if span else 0.0
            else:
                state = "pending"
            out.append(StepView(i, step.name, step.kind, planned, step.timeout_s, state,
                                progress, elapsed))
        return out
