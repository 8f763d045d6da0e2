"""The mission executor: walks the mission's steps and turns them into references.

Each control tick (see docs/architecture.md, the tick pipeline) calls
:meth:`MissionExecutor.update` with the loop time and the latest telemetry; it returns the
reference (r, ṙ, r̈, yaw, phase, stage, θ_d), the mission phase, what happened (events) and,
when a step fails, the failure policy the flight session must apply now. The operator and the
failsafes act through :meth:`~MissionExecutor.hold`, :meth:`~MissionExecutor.resume` and
:meth:`~MissionExecutor.land`.

Rules:

- **Continuity.** Every segment starts from the current reference sample (``track.py``).
- **Time-driven, telemetry-guarded.** Steps advance on the loop clock; telemetry only decides
  guards (``until:``), the approach's stand-off and arrival, and the perch's touch, attempts
  and perched state. Missing telemetry never makes a guard true.
- **Stages.** A step is one or more stages (activity, reference phase, segment); e.g. release
  = pitch back to level in the perch phase, then back off in free flight. The ``phase`` event
  marks each change of reference phase.
- **One logic per step kind** (``steps.py``, ``approach.py``, ``perch.py``, ``landing.py``):
  the core starts it and ticks it; then it checks the step's guard and timeout, in that
  order, and applies the step's ``on_failure`` policy.
"""

from __future__ import annotations

import numpy as np

from controllers.stages import Phase, Stage
from controllers.types import trusted_reference
from groundstation.mission.detection import ContactDetector, Telemetry
from groundstation.mission.executor.base import StepContext, StepLogic
from groundstation.mission.executor.config import ExecutorConfig
from groundstation.mission.executor.landing import Touchdown, landing_stages
from groundstation.mission.executor.records import (
    Action,
    EventKind,
    ExecutorOutput,
    MissionEvent,
    Status,
)
from groundstation.mission.executor.states import MODE_TRANSITIONS, Mode, StateMachine
from groundstation.mission.executor.steps import FLYING_KINDS, make_logic
from groundstation.mission.executor.track import MIN_SEGMENT_S, Track
from groundstation.mission.model import GUARD_KEYS, Guard, Mission, Step
from groundstation.mission.phases import MissionPhase
from groundstation.mission.references import RefSample, Segment

_MISSION_PHASE = {p.value: p for p in MissionPhase}
"""A reference phase's mission phase, by value (read every tick: no enum call)."""
_GROUND = MissionPhase.GROUND
_PERCH = Phase.PERCH
_CLOSE_IN = Stage.CLOSE_IN
_NO_STAGE = Stage.NONE
_BACK_OFF = Stage.BACK_OFF
_STEPS, _FINISHED, _HELD, _LANDING = Mode.STEPS, Mode.FINISHED, Mode.HELD, Mode.LANDING
_RUNNING, _REPLANNED, _COMPLETE = Status.RUNNING, Status.REPLANNED, Status.COMPLETE
"""The members the tick compares with, taken once (a member read through its class costs
about as much as the comparison's whole line on this interpreter)."""


class MissionExecutor:
    """Walks ``mission.steps`` in order (see the module docstring).

    Its public surface, for the flight session: :meth:`update`, the commands (:meth:`hold`,
    :meth:`resume`, :meth:`land`), and what it knows (:attr:`step`, :attr:`phase`,
    :attr:`done`, :attr:`failed`, :attr:`detector`, the touch's :attr:`touch_x_m`,
    :attr:`touch_y_m`, :attr:`touch_z_m` and :attr:`perch_attempt`).
    """

    def __init__(
        self,
        mission: Mission,
        start_pos_m: tuple[float, float, float] | np.ndarray,
        start_yaw_rad: float = 0.0,
        config: ExecutorConfig | None = None,
    ) -> None:
        self.mission = mission
        self.config = config or ExecutorConfig()
        self.yaw_rad = float(start_yaw_rad)
        self.detector = ContactDetector(self.config.detection)
        self.track = Track(RefSample.at_rest(start_pos_m), self._emit)
        self._touchdown = Touchdown(self.track)
        self._mode = StateMachine("executor", Mode.STEPS, MODE_TRANSITIONS)
        self._resume_mode = Mode.STEPS
        """What :meth:`resume` goes back to."""
        self._held_at_s: float | None = None
        """When the operator's hold started (None: no hold to resume)."""
        self._step_i = -1
        self._step: Step | None = None
        """``mission.steps[_step_i]`` (None before the first step, or without steps)."""
        self._step_name = ""
        """The current step's name ("" without one), as every output and event says it."""
        self._until: Guard | None = None
        """The current step's ``until:`` guard (None: it has none)."""
        self._timeout_s: float | None = None
        """The current step's ``timeout_s`` less the 1 ns the comparison allows (None: no
        timeout)."""
        self._step_t0_s = 0.0
        self._logic: StepLogic | None = None
        """The current step's logic."""
        self._passes = 4 * max(1, len(mission.steps)) + 8
        """The most step changes one tick may make (bounded: no livelock)."""
        self._fail_after_landing = False
        self.done = False
        self.failed = False
        self._last_t_s: float | None = None
        self._events: list[MissionEvent] = []
        """Where this call's events go (a new list at each public call)."""

    # -- what it knows ----------------------------------------------------------------------

    @property
    def step(self) -> Step | None:
        return self._step

    @property
    def phase(self) -> MissionPhase:
        """``ground`` unless airborne, else the reference phase."""
        track = self.track
        return _MISSION_PHASE[track.phase] if track.airborne else _GROUND

    @property
    def mode(self) -> Mode:
        return self._mode.state

    @property
    def touch_z_m(self) -> float | None:
        """The estimated height at the last touch (the height while on the wall), m."""
        return self.track.contact.z_m

    @property
    def touch_y_m(self) -> float | None:
        """The estimated y at the last touch (its mean just before it), m."""
        return self.track.contact.y_m

    @property
    def touch_x_m(self) -> float | None:
        """The estimated x at the last touch, m."""
        return self.track.contact.x_m

    @property
    def perch_attempt(self) -> int:
        """Touches made in the current (or last) perch step."""
        return self.track.contact.attempt

    # -- the tick ---------------------------------------------------------------------------

    def update(self, t_s: float, telemetry: Telemetry | None) -> ExecutorOutput:
        """Advance to ``t_s`` (loop time, s) with the latest telemetry (None if none yet)."""
        t = float(t_s)
        last_t = self._last_t_s
        if last_t is not None and t < last_t:
            t = last_t  # never run the reference backwards
        self._last_t_s = t
        events: list[MissionEvent] = []
        self._events = events
        action: Action | None = None
        track = self.track
        segment = track.segment
        if segment is None:
            segment = track.segment = Segment.hold(track.start, t)

        if telemetry is not None:
            track.last_tel = telemetry
            for ev in self.detector.update(telemetry, segment.theta_goal_rad):
                self._emit(t, ev.event, ev.detail)

        mode = self._mode
        if self._step_i < 0 and mode.state is _STEPS:
            self._start_step(0, t)

        for _ in range(self._passes):
            state = mode.state
            if state is _FINISHED or state is _HELD:
                break
            track.advance(t)
            if state is _LANDING:
                if track.stages_done(t) or self._touchdown.check(t, telemetry):
                    track.airborne = False
                    self._finish(t, self._fail_after_landing)
                break
            outcome = self._tick_step(t, telemetry)
            if outcome is None:
                break
            if outcome == "ok":
                self._complete_step(t)
                continue
            action = self._fail(t, outcome)
            if action is Action.CUT:
                break

        track.advance(t)
        return self._output(track.current(t), events, action)

    def _tick_step(self, t: float, tel: Telemetry | None) -> str | None:
        """None: keep going; "ok": the step is complete; other text: the step failed (why)."""
        logic = self._logic
        assert logic is not None
        verdict = logic.tick(t, tel)
        status = verdict.status
        if status is not _RUNNING:
            if status is _REPLANNED:
                return None
            if status is _COMPLETE:
                return "ok"
            return verdict.why  # FAILED
        until = self._until
        if until is not None and self._guard_met(until, tel):
            self._emit(t, EventKind.GUARD, _guard_text(until))
            return "ok"
        timeout = self._timeout_s
        if timeout is not None and t - self._step_t0_s >= timeout:
            step = self._step
            assert step is not None
            return f"timeout after {step.timeout_s:g} s"
        return None

    def _guard_met(self, g: Guard, tel: Telemetry | None) -> bool:
        """All set conditions must hold; a condition on missing telemetry does not hold. On
        the wall the height is the height at the touch (the estimate's is off there)."""
        r = tel.front_range_m if tel is not None else None
        checks: list[bool] = []
        if g.front_range_below_m is not None:
            checks.append(r is not None and r < g.front_range_below_m)
        if g.front_range_above_m is not None:
            checks.append(r is not None and r > g.front_range_above_m)
        z = None if tel is None else float(tel.pos_m[2])
        track = self.track
        if (track.phase == Phase.PERCH and track.wall_stage is not Stage.NONE
                and self.touch_z_m is not None):
            z = self.touch_z_m
        if g.z_above_m is not None:
            checks.append(z is not None and z > g.z_above_m)
        if g.z_below_m is not None:
            checks.append(z is not None and z < g.z_below_m)
        if g.speed_below_mps is not None:
            checks.append(tel is not None and float(
                np.linalg.norm(np.asarray(tel.vel_mps, dtype=float))) < g.speed_below_mps)
        if g.contact is not None:
            checks.append(tel is not None and self.detector.contact == g.contact)
        if g.perched is not None:
            checks.append(tel is not None and self.detector.perched == g.perched)
        return bool(checks) and all(checks)

    def _output(self, s: RefSample, events: list[MissionEvent],
                action: Action | None) -> ExecutorOutput:
        track = self.track
        phase = track.phase
        if phase is _PERCH:
            stage = track.wall_stage
        else:
            # the perch's close-in is what the reference does now (not a landing or a hold
            # that followed it)
            closing_in = (track.activity.startswith(_CLOSE_IN) and self._mode.state is _STEPS
                          and self._perch_closing_in())
            if closing_in:
                stage = _CLOSE_IN
            else:  # the release's back-off, or free flight
                stage = _BACK_OFF if track.activity == _BACK_OFF else _NO_STAGE
        # the sample's arrays are float64 3-vectors and phase and stage members, as a
        # Reference holds them: built without its checks (every tick)
        ref = trusted_reference(s.pos_m, s.vel_mps, s.acc_mps2, self.yaw_rad, 0.0, phase,
                                s.theta_rad, stage)
        return ExecutorOutput(
            ref, _MISSION_PHASE[phase] if track.airborne else _GROUND,
            max(self._step_i, 0), self._step_name, events, action, self.done, self.failed,
            track.activity, s,
        )

    def _perch_closing_in(self) -> bool:
        return self._logic is not None and self._logic.closing_in

    # -- steps ------------------------------------------------------------------------------

    def _set_step(self, i: int) -> None:
        """Make ``mission.steps[i]`` the current step (what the outputs, the events and the
        guards read of it)."""
        steps = self.mission.steps
        self._step_i = i
        step = self._step = steps[i] if 0 <= i < len(steps) else None
        self._step_name = step.name if step is not None else ""
        self._until = None if step is None or step.until.is_empty() else step.until
        self._timeout_s = None if step is None or step.timeout_s is None \
            else step.timeout_s - 1e-9

    def _start_step(self, i: int, t: float) -> None:
        steps = self.mission.steps
        if i >= len(steps):
            self._set_step(len(steps) - 1)
            self._finish(t, False)
            return
        self._set_step(i)
        self._step_t0_s = t
        step = steps[i]
        self._emit(t, EventKind.START, step.kind)
        if step.kind in FLYING_KINDS:
            self.track.airborne = True
        ctx = StepContext(self.track, self.mission, step, i, t, self.config, self.detector)
        self._logic = make_logic(ctx, self._touchdown)
        self._logic.start(t)

    def _complete_step(self, t: float) -> None:
        step = self.step
        assert step is not None
        self._emit(t, EventKind.COMPLETE, step.kind)
        if step.kind == "land":
            self.track.airborne = False
        self._start_step(self._step_i + 1, t)

    def _fail(self, t: float, why: str) -> Action:
        """Apply the failing step's ``on_failure`` policy (``abort`` if it names none)."""
        step = self.step
        assert step is not None
        track = self.track
        policy = Action(step.on_failure)
        self._emit(t, EventKind.TIMEOUT, f"{why}; on_failure {policy}")
        if policy is Action.HOLD:
            self._mode.to(Mode.HELD)
            track.set_stages([track.hold_stage("held")], t)
        elif policy is Action.CUT:
            track.segment = Segment.hold(track.current(t), t)
            track.stages.clear()
            track.activity = "cut"
            track.airborne = False
            self._finish(t, True)
        else:
            if policy is Action.ABORT:
                self._emit(t, EventKind.ABORT, "landing, then the mission fails")
            self._mode.to(Mode.LANDING)
            self._fail_after_landing = policy is Action.ABORT
            self._plan_landing(t)
        return policy

    def _plan_landing(self, t: float) -> None:
        """A failure landing or a commanded one, from wherever the reference is; on the
        ground, just a stop."""
        track = self.track
        if track.airborne:
            track.set_stages(landing_stages(track, None, self._perch_closing_in()), t)
        else:
            track.segment = Segment.stop(track.current(t), t, MIN_SEGMENT_S)
            track.stages.clear()

    def _finish(self, t: float, failed: bool) -> None:
        self._mode.to(Mode.FINISHED)
        self.done = True
        self.failed = failed
        if self.track.activity != "cut":
            self.track.activity = "done"
        self._emit(t, EventKind.DONE, "failed" if failed else "ok")

    # -- commands ---------------------------------------------------------------------------

    def hold(self, t_s: float, why: str = "operator") -> list[MissionEvent]:
        """Stop smoothly where the reference is and stay until :meth:`resume`; the step's
        clock stops too, so a held step does not time out."""
        t = self._command_t(t_s)
        events = self._new_events()
        if self.mode in (Mode.FINISHED, Mode.HELD) or self.track.segment is None:
            return events
        self._resume_mode = self.mode
        self._held_at_s = t
        self._mode.to(Mode.HELD)
        self.track.set_stages([self.track.hold_stage("held")], t)
        self._emit(t, EventKind.HOLD, why)
        return events

    def resume(self, t_s: float) -> list[MissionEvent]:
        """Continue after :meth:`hold`: the current step starts again from the held reference
        (a landing continues as a landing)."""
        t = self._command_t(t_s)
        events = self._new_events()
        if self.mode is not Mode.HELD or self._held_at_s is None:
            return events
        self._held_at_s = None
        self._emit(t, EventKind.RESUME, "")
        if self._resume_mode is Mode.LANDING:
            self._mode.to(Mode.LANDING)
            self.track.set_stages(landing_stages(self.track, None, self._perch_closing_in()), t)
        else:
            self._mode.to(Mode.STEPS)
            self._start_step(self._step_i, t)
        return events

    def land(self, t_s: float, why: str, fail: bool = True) -> list[MissionEvent]:
        """Land from wherever the vehicle is (off the wall first when on it); with ``fail``
        the mission ends failed once down. A landing under way is left alone."""
        t = self._command_t(t_s)
        events = self._new_events()
        if self.mode in (Mode.FINISHED, Mode.LANDING):
            return events
        self._emit(t, EventKind.ABORT if fail else EventKind.LAND, why)
        self._mode.to(Mode.LANDING)
        self._fail_after_landing = fail
        self._held_at_s = None
        if self.track.airborne:
            self.track.set_stages(landing_stages(self.track, None, self._perch_closing_in()), t)
        else:
            self._finish(t, fail)
        return events

    # -- events -----------------------------------------------------------------------------

    def _command_t(self, t_s: float) -> float:
        return max(float(t_s), self._last_t_s or 0.0)

    def _new_events(self) -> list[MissionEvent]:
        self._events = []
        return self._events

    def _emit(self, t: float, event: str, detail: str = "") -> None:
        self._events.append(MissionEvent(t, max(self._step_i, 0), self._step_name, event,
                                         detail))


def _guard_text(g: Guard) -> str:
    return ", ".join(f"{k}={getattr(g, k)}" for k in GUARD_KEYS if getattr(g, k) is not None)
