"""The close-in's y pause and its bounded y gate: the wall pins y at whatever it is at the touch.

The estimate's y swings ±5-8 cm around the reference in the close-in (the onboard EKF's
velocity corrections are an acceleration disturbance the lateral loop tracks only below its
bandwidth). So at ``ALIGN_RANGE_M`` off the wall the close-in **pauses**, level, holding the
range, until the estimate's y has settled on the reference's y (mean over ``ALIGN_WINDOW_S``
within ``ALIGN_TOL_M``, mean ẏ below ``ALIGN_SPEED_MPS``) or ``ALIGN_MAX_S`` has passed.

After the pause, the touch's y (the estimate's mean over the close-in's last
``TOUCH_Y_WINDOW_S``) more than ``ALIGN_ABORT_M`` off the reference's sends the vehicle back to
the pause: while closing (only farther than ``ALIGN_ABORT_RANGE_M`` from the wall), or at the
touch itself (one verdict per contact: a turned-down contact stays so until its evidence ends
or the pause does). A level touch is undone in a second; a perch at the wrong y is not. The
pauses of one close-in together last at most ``ALIGN_BUDGET_S``, and none runs later than the
step's timeout less its ``hold_s`` and ``ALIGN_RESERVE_S``; then the touch comes wherever y
is. A gate on a noisy y estimate without that bound loops until the step's time or the
geofence runs out. A time budget rather than a count of returns: a return that comes at once
costs little, and what the perch cannot spare is the step's time."""

from __future__ import annotations

import math
from collections import deque

from controllers.stages import Stage
from groundstation.mission.detection import Telemetry
from groundstation.mission.executor.base import StepContext
from groundstation.mission.executor.records import EventKind
from groundstation.mission.executor.states import ALIGN_TRANSITIONS, AlignState, StateMachine
from groundstation.mission.references import RefSample

_APPROACHING, _HOLD, _CLOSING = AlignState.APPROACHING, AlignState.HOLD, AlignState.CLOSING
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
ALIGN_BUDGET_S = 8.0
"""All the pauses of one close-in together last at most this long (s): then it touches
wherever y is."""
ALIGN_RESERVE_S = 4.0
"""No pause runs later than the perch step's timeout less its ``hold_s`` and this (s): the
touch, the pitch-up and the perched detection take 3-4 s."""
ALIGN_ABORT_M = 0.02
"""The touch's y this far off the reference's, while closing, goes back to the pause (m)."""
ALIGN_ABORT_RANGE_M = 0.07
"""No going back nearer than this horizontal front range (m): the nose-up a vehicle may use
this near the wall stops it within ≈ 1 cm at the close-in speed (the touch reach is 0.056 m)."""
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
    """The pauses of one close-in (see the module docstring)."""

    def __init__(self, ctx: StepContext) -> None:
        self.ctx = ctx
        self._state = StateMachine("align", AlignState.APPROACHING, ALIGN_TRANSITIONS)
        self._t_s: float | None = None
        """When the pause started."""
        self._paused_s = 0.0
        """Time spent in this close-in's earlier pauses (s)."""
        step = ctx.step
        self._deadline_s = (math.inf if step.timeout_s is None else
                            ctx.t0_s + step.timeout_s - (step.hold_s or 0.0) - ALIGN_RESERVE_S)
        """No pause runs past this loop time (s): the step's timeout less its hold and
        ``ALIGN_RESERVE_S``."""
        self.touch_rejected = False
        """A touch was turned down for its y and its contact has not ended (nor the pause)."""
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
        """A touch after the pause started: ``why`` (pitch up), or, if its y (``y_touch``) is
        more than ``ALIGN_ABORT_M`` off and a return to the pause is left, None (back to the
        pause, level, to touch again; the contact stays turned down until it ends)."""
        if y_touch is None or self.left_s(t) <= 0.0:
            return why
        off = y_touch - float(s.pos_m[1])
        if abs(off) <= ALIGN_ABORT_M:
            return why
        self.touch_rejected = True
        self._pause_again(t, f"touched {off * 100:+.1f} cm off in y ({why}): back to the pause")
        return None

    def left_s(self, t: float) -> float:
        """Pause time left: ``ALIGN_BUDGET_S`` less the pauses so far (the current one too),
        and none later than the step's timeout allows (``ALIGN_RESERVE_S``)."""
        used = self._paused_s
        if self._state.state is _HOLD and self._t_s is not None:
            used += t - self._t_s
        return min(ALIGN_BUDGET_S - used, self._deadline_s - t)

    def _pause_again(self, t: float, why: str) -> None:
        """Back to the pause (or the pause restarted, a touch during it turned down: the time
        it had run counts against the budget)."""
        if self._state.state is _HOLD and self._t_s is not None:
            self._paused_s += t - self._t_s
        self._state.to(AlignState.HOLD)
        self._t_s = t
        self._y_t.clear()
        self._y.clear()
        self._vy.clear()
        self.ctx.track.activity = "close-in align"
        self.ctx.track.emit(t, EventKind.ALIGN, why)

    def tick(self, t: float, tel: Telemetry | None, s: RefSample,
             y_touch: float | None = None) -> None:
        """Once a tick before the touch: start, watch, or end a pause; while closing, go back
        to it if ``y_touch`` (what the touch's y would be now) is off (see the module
        docstring)."""
        state = self._state.state
        if tel is None:
            return
        if state is _CLOSING:
            horizontal = horizontal_range_m(tel)
            if y_touch is None or horizontal is None or horizontal <= ALIGN_ABORT_RANGE_M \
                    or self.left_s(t) <= 0.0:
                return
            off = y_touch - float(s.pos_m[1])
            if abs(off) > ALIGN_ABORT_M:
                self._pause_again(t, f"pausing again at range {horizontal:.3f} m: y "
                                  f"{off * 100:+.1f} cm off")
            return
        if state is _APPROACHING:
            horizontal = horizontal_range_m(tel)
            if horizontal is not None and horizontal <= ALIGN_RANGE_M:
                self._state.to(AlignState.HOLD)
                self._t_s = t
                self.ctx.track.activity = "close-in align"
                self.ctx.track.emit(t, EventKind.ALIGN, f"pausing at range {horizontal:.3f} m")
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
        if settled or waited >= ALIGN_MAX_S - 1e-9 or self.left_s(t) <= 0.0:
            self._paused_s += waited
            self._state.to(AlignState.CLOSING)
            self.touch_rejected = False  # a contact that outlasted the pause is judged again
            self.ctx.track.activity = Stage.CLOSE_IN
            why = "y settled" if settled else "not settled"
            self.ctx.track.emit(t, EventKind.ALIGN, f"closing in ({why}, after {waited:.2f} s)")

    def target_speed_mps(self, v_c: float, horizontal_m: float | None) -> float:
        """The true closing speed to aim at: ``v_c``, or while paused a range hold
        (``ALIGN_GAIN_PER_S`` × the error of ``horizontal_m``, the latest horizontal range)."""
        if not self.holding or horizontal_m is None:
            return v_c
        err = horizontal_m - ALIGN_RANGE_M
        return min(max(ALIGN_GAIN_PER_S * err, -v_c), v_c)
