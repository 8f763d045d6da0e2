"""The approach step: to a target, or along +x until the wall is at the stand-off.

- **To a target** (``target_m``): a min-jerk move at the step's speed (at most the mission's
  ``max_speed_mps``); the step ends once the reference has arrived and the estimate is
  within ``ARRIVE_TOL_M`` of the target, or ``ARRIVE_MAX_S`` after the reference arrived.
- **To the wall** (no target): cruise along +x; at each tick the front range gives the wall's
  x in the estimate's frame, and the reference stops smoothly so as to end ``standoff_m`` off
  it. Reaching the geofence's x bound (less ``GEOFENCE_MARGIN_M``) without a range stops it
  there and fails the step.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.stages import Phase
from groundstation.mission.detection import Telemetry
from groundstation.mission.executor.base import StepContext, StepLogic
from groundstation.mission.executor.records import COMPLETE, RUNNING, Verdict, failed
from groundstation.mission.executor.states import (
    APPROACH_TRANSITIONS,
    ApproachState,
    StateMachine,
)
from groundstation.mission.executor.track import ACCEL_MPS2, MIN_SEGMENT_S, PlannedStage
from groundstation.mission.references import RefSample, Segment, blend_duration_s

_TARGET, _CRUISE, _STOP = ApproachState.TARGET, ApproachState.CRUISE, ApproachState.STOP
"""Members the tick compares with, taken once."""

APPROACH_SPEED_MPS = 0.3
"""An approach's speed when the mission leaves it open (m/s)."""
STANDOFF_M = 0.2
"""An approach's stand-off from the wall when the mission leaves it open (m)."""
ARRIVE_TOL_M = 0.05
"""An approach to a target is over once its reference has arrived and the estimate is within
this of the target (the summary's criterion is twice this), like a waypoint's acceptance
radius: the reference arriving is not the vehicle arriving (the estimate's lateral swing is
±5 cm, and a ChNN still learning lags by up to 10 cm)."""
ARRIVE_MAX_S = 3.0
"""… or this long after the reference arrived, wherever the vehicle is (the step's criterion
then reports the miss)."""
GEOFENCE_MARGIN_M = 0.1
"""The reference stops this far inside the geofence's x bound (approach and close-in)."""


class ApproachStep(StepLogic):
    """See the module docstring."""

    def __init__(self, ctx: StepContext) -> None:
        super().__init__(ctx)
        initial = ApproachState.TARGET if ctx.step.target_m is not None else ApproachState.CRUISE
        self._state = StateMachine("approach", initial, APPROACH_TRANSITIONS)
        self._arrived_ref_s: float | None = None
        """When the reference reached the target."""
        target_m = ctx.step.target_m
        self._target_m = None if target_m is None else [float(v) for v in target_m]
        """The target (m), as the arrival compares the estimate with it."""
        self._limit_x_m = ctx.mission.safety.geofence.x_m[1] - GEOFENCE_MARGIN_M
        """The cruise stops short of this x (m)."""

    @property
    def state(self) -> ApproachState:
        return self._state.state

    def start(self, t: float) -> None:
        ctx = self.ctx
        step = ctx.step
        speed = min(step.speed_mps or APPROACH_SPEED_MPS, ctx.mission.safety.max_speed_mps)
        if step.target_m is not None:
            target = np.asarray(step.target_m, dtype=float)

            def build(s: RefSample, t0: float) -> Segment:
                dist = float(np.linalg.norm(target - s.pos_m))
                return Segment.to_pose(s, t0, target, s.theta_rad, ctx.track.move_s(dist, speed))

            ctx.track.set_stages([PlannedStage("approach", Phase.FREE, build)], t)
            return

        def cruise(s: RefSample, t0: float) -> Segment:
            dv = abs(speed - float(s.vel_mps[0]))
            T = max(MIN_SEGMENT_S, blend_duration_s(dv, ACCEL_MPS2))
            return Segment.velocity_blend(s, t0, (speed, 0.0, 0.0), T)

        ctx.track.set_stages([PlannedStage("cruise", Phase.FREE, cruise)], t)

    def tick(self, t: float, tel: Telemetry | None) -> Verdict:
        if self._state.state is _TARGET:
            return self._tick_arrival(t, tel)
        return self._tick_standoff(t, tel)

    def _tick_arrival(self, t: float, tel: Telemetry | None) -> Verdict:
        track = self.ctx.track
        target_m = self._target_m
        if not track.stages_done(t):
            return RUNNING
        if self._arrived_ref_s is None:
            self._arrived_ref_s = t
            track.activity = "arriving"
        if t - self._arrived_ref_s >= ARRIVE_MAX_S - 1e-9:
            return COMPLETE
        if tel is None or target_m is None:
            return RUNNING
        err = math.dist(list(map(float, tel.pos_m)), target_m)
        return COMPLETE if err <= ARRIVE_TOL_M else RUNNING

    def _tick_standoff(self, t: float, tel: Telemetry | None) -> Verdict:
        """Cruise along +x until the wall is ``standoff_m`` ahead, then stop smoothly there."""
        track = self.ctx.track
        step = self.ctx.step
        s = track.current(t)
        if self._state.state is _CRUISE:
            v = max(float(s.vel_mps[0]), 1e-3)
            stop_T = max(MIN_SEGMENT_S, blend_duration_s(v, ACCEL_MPS2))
            stop_dist = 0.5 * v * stop_T
            standoff = step.standoff_m if step.standoff_m is not None else STANDOFF_M
            r = tel.front_range_m if tel is not None else None
            if tel is not None and r is not None and math.isfinite(r) and r > 0.0:
                wall_ahead = r * math.cos(float(tel.rpy_rad[1]))
                goal_x = float(tel.pos_m[0]) + wall_ahead - standoff
                remaining = goal_x - float(s.pos_m[0])
                if remaining <= stop_dist:
                    T = max(MIN_SEGMENT_S, 2.0 * max(remaining, 0.0) / v)
                    track.segment = Segment.stop(s, t, T)
                    self._state.to(ApproachState.STOP)
                    track.activity = "stop"
                    return RUNNING
            if float(s.pos_m[0]) + stop_dist >= self._limit_x_m:
                track.segment = Segment.stop(s, t, stop_T)
                self._state.to(ApproachState.BLOCKED)
                track.activity = "blocked"
            return RUNNING
        if track.segment is not None and track.segment.finished(t):
            if self._state.state is _STOP:
                return COMPLETE
            return failed("no front range at the stand-off before the geofence")
        return RUNNING
