"""The perch step: touch the wall level, then pitch up about the bumper in rate mode.

1. **Close in** (``close_in.py``, state ``close-in``, free phase, stage ``close-in``): level,
   slowly, until the touch.
2. **Pitch up** (state ``pitch``, perch phase): the reference stops where it is (the wall
   holds x; z is the contact height) and θ_d ramps to the goal over the step's ``ramp_s``.
   ``Reference.stage`` is ``contact-pitch``: the perch controller pivots about the bumper tip
   in the firmware's rate mode; past ``CONTACT_PITCH_SWITCH_RAD`` (or ``CONTACT_PITCH_MAX_S``
   after the touch) it is ``contact-hold`` (rate mode) for the perch, the pose changes and a
   ``hold`` policy. The step is over once the detector has said perched for the step's
   ``hold_s``.
3. **Retry** (``retry.py``, state ``retry``): a failed attempt pitches back to a light press,
   climbs along the wall to the touch height and pitches up again, up to the config's
   ``retry.attempts`` touches.

While on the wall the height estimate is not trusted (the down ranger sees the wall): z guards
use the height at the touch (:attr:`~.track.WallContact.z_m`). See docs/perch-physics.md, the
perch.
"""

from __future__ import annotations

from controllers import load_config
from controllers.perch.model import com_rise_m
from controllers.stages import Phase, Stage
from groundstation.mission.detection import Telemetry
from groundstation.mission.executor.base import StepContext, StepLogic
from groundstation.mission.executor.close_in import CloseIn, Touched, touch_drop_m
from groundstation.mission.executor.records import (
    COMPLETE,
    REPLANNED,
    RUNNING,
    EventKind,
    Verdict,
)
from groundstation.mission.executor.retry import WALL_PRESS_RAD, AttemptJudge, WallRetry
from groundstation.mission.executor.states import PERCH_TRANSITIONS, PerchState, StateMachine
from groundstation.mission.executor.track import PlannedStage
from groundstation.mission.references import RefSample, Segment

_P_CLOSE_IN, _P_RETRY = PerchState.CLOSE_IN, PerchState.RETRY
_CONTACT_PITCH = Stage.CONTACT_PITCH
"""Members the tick compares with, taken once (a member read through its class is not
cheap on this interpreter)."""

PERCH_THETA_RAD = 1.0
"""θ_d when the mission leaves it open (rad)."""
PERCH_RAMP_S = 0.1
"""θ_d's ramp time from the touch to the goal when the mission leaves it open (s). The
pitch-up in contact is the controller's pivot law, a PD on θ toward θ_d, so the ramp only
shapes its reference. A slow one loses the first swing: the touch kicks the nose away from
the wall, the bumper leaves it, the pitch-up builds up speed in free air and the bumper strikes
the wall again and bounces; each lost swing lets the tip slip down the wall."""
PERCH_HOLD_S = 2.0
"""How long perched ends the step when the mission leaves it open (s)."""
CONTACT_PITCH_SWITCH_RAD = 0.6
"""Pitch at which the in-contact pitch-up hands over to the hold (rad)."""
CONTACT_PITCH_MAX_S = 1.5
"""The hold starts at the latest this long after the touch (s)."""


class PerchStep(StepLogic):
    """See the module docstring."""

    def __init__(self, ctx: StepContext) -> None:
        super().__init__(ctx)
        self._state = StateMachine("perch", PerchState.CLOSE_IN, PERCH_TRANSITIONS)
        self._close_in: CloseIn | None = None
        self._judge: AttemptJudge | None = None
        """The current attempt's judge (while pitching)."""
        self._retry: WallRetry | None = None
        self._perched_at_s: float | None = None
        """Since when the detector says perched (None: it does not)."""
        self._touch_goal_z: float | None = None
        """The height the next close-in touches at, set by a retry (None: the plan's)."""
        self._drop_m = touch_drop_m(self._theta_d(),
                                    load_config(ctx.mission.controller).perch.touch_offset_m)
        """How far below the perch height the close-in touches (m)."""

    @property
    def state(self) -> PerchState:
        return self._state.state

    @property
    def closing_in(self) -> bool:
        return self._state.state is _P_CLOSE_IN

    def start(self, t: float) -> None:
        self.ctx.track.contact.attempt = 0
        self._begin_close_in(t)

    def tick(self, t: float, tel: Telemetry | None) -> Verdict:
        state = self._state.state
        if state is _P_CLOSE_IN:
            assert self._close_in is not None
            out = self._close_in.tick(t, tel)
            if isinstance(out, Touched):
                self._state.to(PerchState.PITCH)
                self.ctx.track.emit(t, EventKind.TOUCH, out.why)
                self._start_pitch(t, out.y_m)
                return RUNNING
            return out
        if state is _P_RETRY:
            self._tick_retry(t, tel)
            return RUNNING
        return self._tick_pitch(t, tel)

    # -- stages ----------------------------------------------------------------------------

    def _begin_close_in(self, t: float) -> None:
        track = self.ctx.track
        track.contact.forget_touch()
        track.set_wall_stage(Stage.NONE)
        self._judge = None
        self._close_in = CloseIn(self.ctx)
        goal = self._touch_goal_z
        if goal is None and (target := self._perch_height()) is not None:
            goal = target - self._drop_m
        self._close_in.start(t, goal, self._drop_m)

    def _theta_d(self) -> float:
        """The step's perch pitch (rad)."""
        step = self.ctx.step
        return step.theta_d_rad if step.theta_d_rad is not None else PERCH_THETA_RAD

    def _start_pitch(self, t: float, y_window_m: float | None) -> None:
        """On the wall, level: the reference stops where it is and θ_d ramps to the goal;
        the touch's height, y (``y_window_m``, else the latest estimate) and x are noted."""
        ctx = self.ctx
        step = ctx.step
        track = ctx.track
        theta_d = self._theta_d()
        ramp = max(step.ramp_s or PERCH_RAMP_S, 1e-3)
        tel = track.last_tel
        track.set_wall_stage(Stage.CONTACT_PITCH)
        contact = track.contact
        contact.attempt += 1
        contact.z_m = float(tel.pos_m[2]) if tel is not None else None
        contact.y_m = y_window_m if y_window_m is not None else (
            float(tel.pos_m[1]) if tel is not None else None)
        contact.x_m = float(tel.pos_m[0]) if tel is not None else None
        self._judge = AttemptJudge(t, ctx.config.retry.attempt_s, ctx.detector,
                                   self._perch_height(), contact.z_m)

        def build(s: RefSample, t0: float) -> Segment:
            T = track.stop_s(s)
            goal = s.pos_m + s.vel_mps * 0.5 * T
            return Segment.to_pose(s, t0, goal, theta_d, [T, T, T, ramp])

        track.set_stages([PlannedStage(Stage.CONTACT_PITCH, Phase.PERCH, build)], t)

    def _tick_pitch(self, t: float, tel: Telemetry | None) -> Verdict:
        ctx = self.ctx
        track = ctx.track
        judge = self._judge
        assert judge is not None
        if track.wall_stage is _CONTACT_PITCH:
            late = t - judge.touch_t_s >= CONTACT_PITCH_MAX_S
            pitched = tel is not None and float(tel.rpy_rad[1]) > CONTACT_PITCH_SWITCH_RAD
            if pitched or late:
                track.set_wall_stage(Stage.CONTACT_HOLD)
                track.activity = Stage.CONTACT_HOLD
        why = judge.failed(t, tel, self._perched_at_s)
        if why is not None:
            self._touch_goal_z = judge.next_goal_z
            if track.contact.attempt < max(1, ctx.config.retry.attempts):
                self._begin_retry(t, why)
                return REPLANNED
        if ctx.detector.perched:
            if self._perched_at_s is None:
                self._perched_at_s = t
            hold = ctx.step.hold_s if ctx.step.hold_s is not None else PERCH_HOLD_S
            if t - self._perched_at_s >= hold - 1e-9:
                return COMPLETE
            track.activity = "perched"
        else:
            self._perched_at_s = None
        return RUNNING

    def _begin_retry(self, t: float, why: str) -> None:
        """Pitch back to a press on the wall and climb to the touch height (``retry.py``)."""
        track = self.ctx.track
        track.emit(t, EventKind.RETRY, f"attempt {track.contact.attempt}: {why}")
        self._state.to(PerchState.RETRY)
        self._perched_at_s = None
        self._judge = None
        goal_z = self._touch_goal_z
        target = self._perch_height()
        if target is not None:
            goal_z = target - com_rise_m(WALL_PRESS_RAD, self._theta_d())
        self._retry = WallRetry(track, goal_z)
        track.set_stages(self._retry.stages(), t)

    def _tick_retry(self, t: float, tel: Telemetry | None) -> None:
        """Once level (pressing) at the climb's height: pitch up again from the wall, or
        close in again if the wall is no longer at the reach."""
        retry = self._retry
        assert retry is not None
        track = self.ctx.track
        if not track.stages_done(t) or not retry.climbed(t, tel):
            return
        if retry.still_on_wall(tel):
            track.contact.forget_touch()
            self._state.to(PerchState.PITCH)
            r = tel.front_range_m if tel is not None else None
            track.emit(t, EventKind.TOUCH, "still on the wall after the retry's climb"
                       + (f" (range {r:.3f} m)" if r is not None else ""))
            self._start_pitch(t, None)
        else:
            self._state.to(PerchState.CLOSE_IN)
            self._begin_close_in(t)

    def _perch_height(self) -> float | None:
        """The height the perch should end at: the approach target's z (or the take-off
        height) before this step."""
        mission, index = self.ctx.mission, self.ctx.index
        for prev in reversed(mission.steps[:index]):
            if prev.kind == "approach" and prev.target_m is not None:
                return float(prev.target_m[2])
            if prev.kind == "takeoff" and prev.height_m is not None:
                return float(prev.height_m)
        return None

