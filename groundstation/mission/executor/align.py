"""The close-in's y pause and y gate: the wall pins y at whatever it is at the touch.

The estimate's y swings ±5-8 cm around the reference in the close-in (the onboard EKF's
velocity corrections are an acceleration disturbance the lateral loop tracks only below its
bandwidth). So at ``ALIGN_RANGE_M`` off the wall the close-in **pauses**, level, holding the
range, until the estimate's y has settled on the reference's y (mean over ``ALIGN_WINDOW_S``
within ``ALIGN_TOL_M``, mean ẏ below ``ALIGN_SPEED_MPS``) or ``ALIGN_MAX_S`` has passed.

A settled y at the pause's end is no settled y at the touch: the estimate's y swings by ±5 cm
in ≈ 1.3 s, about the time the closing takes. So while closing, and at the touch itself, the
**y gate** checks the mean y over the close-in's last ``TOUCH_Y_WINDOW_S`` (what the touch's y
would be) against the reference's: ``ALIGN_ABORT_M`` off, the vehicle goes back to the pause
(the range hold takes it off the wall, level) and touches again. A level touch is undone in a
second; a perch at the wrong y is not. One verdict per contact: a rejected touch stays
rejected until its evidence ends, or until a pause ends. All the pauses of one close-in
together last at most ``ALIGN_BUDGET_S``, and they end when the step's timeout is nearer than
its ``hold_s`` plus ``ALIGN_RESERVE_S``; then it touches wherever y is.
"""

from __future__ import annotations

import math
from collections import deque

from controllers.stages import Stage
from groundstation.mission.detection import Telemetry
from groundstation.mission.executor.base import StepContext
from groundstation.mission.executor.records import EventKind
from groundstation.mission.executor.states import ALIGN_TRANSITIONS, AlignState, StateMachine
from groundstation.mission.references import RefSample

_APPROACHING, _HOLD, _CLOSING, _DONE = (
    AlignState.APPROACHING, AlignState.HOLD, AlignState.CLOSING, AlignState.DONE)
"""Members the tick compares with, taken once."""

ALIGN_RANGE_M = 0.09
"""Horizontal front range at which the close-in pauses (m). Braking there
(``ALIGN_BRAKE_MPS2``, ≈ 2.6° of nose-up) stays below the ≈ 3.4° at which the down ranger's
ray would meet the wall at 1.5 m; from there the touch is ≈ 0.6 s away."""
ALIGN_TOL_M = 0.01
"""The pause ends when the estimate's mean y over ``ALIGN_WINDOW_S`` is this close to the
reference's y ..."""
ALIGN_SPEED_MPS = 0.04
"""... and its mean y velocity over it below this."""
ALIGN_WINDOW_S = 0.3
ALIGN_MAX_S = 2.5
"""The longest single pause: then it closes in anyway."""
ALIGN_ABORT_M = 0.02
"""The y gate: the touch's y this far off the reference's sends the vehicle back to the
pause."""
ALIGN_ABORT_RANGE_M = 0.07
"""While closing, no going back nearer than this horizontal front range (m): the nose-up a
vehicle may use this near the wall stops it within ≈ 1 cm at the close-in speed (the touch
reach is 0.056 m); nearer, the touch itself is gated."""
ALIGN_BUDGET_S = 8.0
"""All the pauses of one close-in together (s)."""
ALIGN_RESERVE_S = 4.0
"""The pauses end, at the latest, when the perch step's timeout is nearer than its ``hold_s``
plus this (s): the touch, the pitch-up and the perched detection take 3-4 s."""
ALIGN_BRAKE_MPS2 = 0.45
"""Peak acceleration of the speed changes while paused: the stop must come within a
centimetre or two, and 0.45 m/s² is ≈ 2.6° of nose-up."""
ALIGN_GAIN_PER_S = 1.0
"""While paused, the true x speed aimed at is this times the range error (range-servoed,
like the close-in speed), at most the close-in speed either way."""


def horizontal_range_m(tel: Telemetry | None) -> float | None:
    """The front ranger's reading projected on the horizontal (r·cos θ), None without a
    valid one."""
    r = tel.front_range_m if tel is not None else None
    if tel is None or r is None or not math.isfinite(r) or r <= 0.0:
        return None
    return r * math.cos(float(tel.rpy_rad[1]))


class AlignPause:
    """The pause and the gate of one close-in (see the module docstring)."""

    def __init__(self, ctx: StepContext) -> None:
        self.ctx = ctx
        self._state = StateMachine("align", AlignState.APPROACHING, ALIGN_TRANSITIONS)
        self._t_s: float | None = None
        """When the current pause started."""
        self._paused_s = 0.0
        """Time spent in this close-in's earlier pauses."""
        self.touch_rejected = False
        """The y gate turned the current contact down (cleared once its evidence ends)."""
        self._y_t: deque[float] = deque()
        self._y: deque[float] = deque()
        self._vy: deque[float] = deque()
        """The times, estimated y and estimated ẏ over the pause's last ``ALIGN_WINDOW_S``."""

    @property
    def state(self) -> AlignState:
        return self._state.state

    @property
    def holding(self) -> bool:
        return self._state.state is _HOLD

    def gate(self, t: float, s: RefSample, why: str, y_touch: float | None) -> str | None:
        """A touch during or after a pause: ``why`` (pitch up) if the touch's y, ``y_touch``,
        is within ``ALIGN_ABORT_M`` of the reference's, else (pause time left) back to the
        pause, level, to touch again (None)."""
        if y_touch is None or self.left_s(t) <= 0.0:
            return why
        off = y_touch - float(s.pos_m[1])
        if abs(off) <= ALIGN_ABORT_M:
            return why
        self.touch_rejected = True
        self._pause(t, f"touched {off * 100:+.1f} cm off in y ({why}): back to the pause")
        return None

    def tick(self, t: float, tel: Telemetry | None, s: RefSample,
             y_touch: float | None) -> None:
        """Once a tick without a touch: start, watch, or end the pause; in the closing after
        it, gate on ``y_touch`` (read only then: None will do in the other states)."""
        state = self._state.state
        if state is _DONE or tel is None:
            return
        if state is _APPROACHING:
            horizontal = horizontal_range_m(tel)
            if horizontal is not None and horizontal <= ALIGN_RANGE_M:
                self._pause(t, f"pausing at range {horizontal:.3f} m")
            return
        if state is _CLOSING:
            self._gate_closing(t, s, horizontal_range_m(tel), y_touch)
            return
        y, vy = float(tel.pos_m[1]), float(tel.vel_mps[1])
        ts, ys, vys = self._y_t, self._y, self._vy
        if math.isfinite(y) and math.isfinite(vy):
            ts.append(t)
            ys.append(y)
            vys.append(vy)
        while ts and t - ts[0] > ALIGN_WINDOW_S:
            ts.popleft()
            ys.popleft()
            vys.popleft()
        settled = False
        if ts and ts[-1] - ts[0] >= ALIGN_WINDOW_S - 0.02:
            y_mean = sum(ys) / len(ys)
            vy_mean = sum(vys) / len(vys)
            settled = (abs(y_mean - float(s.pos_m[1])) <= ALIGN_TOL_M
                       and abs(vy_mean) <= ALIGN_SPEED_MPS)
        waited = t - (self._t_s if self._t_s is not None else t)
        if settled or waited >= ALIGN_MAX_S or self.left_s(t) <= 0.0:
            self._paused_s += waited
            self._state.to(AlignState.CLOSING)
            # a contact that outlasted the pause is judged again on the y it has now: the
            # range hold need not pull a vehicle pressed into the wall off it, and kept
            # rejected, that contact would never pitch up
            self.touch_rejected = False
            self.ctx.track.activity = Stage.CLOSE_IN
            why = "y settled" if settled else f"not settled in {waited:.2f} s"
            self.ctx.track.emit(t, EventKind.ALIGN, f"closing in ({why}, after {waited:.2f} s)")

    def _gate_closing(self, t: float, s: RefSample, horizontal: float | None,
                      y_touch: float | None) -> None:
        """Closing after a pause: back to it if the touch's y would be off (not too near
        the wall to go back), or, out of pause time, no more pauses."""
        if horizontal is None or y_touch is None or horizontal <= ALIGN_ABORT_RANGE_M:
            return
        off = y_touch - float(s.pos_m[1])
        if abs(off) <= ALIGN_ABORT_M:
            return
        if self.left_s(t) <= 0.0:
            self._state.to(AlignState.DONE)
            self.ctx.track.emit(t, EventKind.ALIGN, f"touching {off * 100:+.1f} cm off in y "
                                f"(no pause time left after {self._paused_s:.2f} s)")
        else:
            self._pause(t, f"pausing again at range {horizontal:.3f} m: y "
                        f"{off * 100:+.1f} cm off")

    def left_s(self, t: float) -> float:
        """Pause time left: ``ALIGN_BUDGET_S`` less the pauses so far (this one too), and no
        later than the step's timeout allows (``ALIGN_RESERVE_S``)."""
        used = self._paused_s
        if self.holding and self._t_s is not None:
            used += t - self._t_s
        left = ALIGN_BUDGET_S - used
        step = self.ctx.step
        if step.timeout_s is not None:
            deadline = self.ctx.t0_s + step.timeout_s - (step.hold_s or 0.0) \
                - ALIGN_RESERVE_S
            left = min(left, deadline - t)
        return left

    def _pause(self, t: float, why: str) -> None:
        """Enter the pause (range-hold at ``ALIGN_RANGE_M``), or restart it."""
        if self.holding and self._t_s is not None:
            self._paused_s += t - self._t_s
        self._state.to(AlignState.HOLD)
        self._t_s = t
        self._y_t.clear()
        self._y.clear()
        self._vy.clear()
        self.ctx.track.activity = "close-in align"
        self.ctx.track.emit(t, EventKind.ALIGN, why)

    def target_speed_mps(self, v_c: float, horizontal_m: float | None) -> float:
        """The true closing speed to aim at: ``v_c``, or while paused a range hold
        (``ALIGN_GAIN_PER_S`` × the error of ``horizontal_m``, the latest horizontal range)."""
        if not self.holding or horizontal_m is None:
            return v_c
        err = horizontal_m - ALIGN_RANGE_M
        return min(max(ALIGN_GAIN_PER_S * err, -v_c), v_c)
