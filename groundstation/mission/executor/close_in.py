"""The perch's first stage: close in to the wall, level, in free flight, until the touch.

The reference cruises toward the wall at ``CLOSE_IN_SPEED_MPS`` while coming down to the
touch height (the pivot on the bumper lifts it back), and never brakes toward the wall
before the touch: braking is nose-up, and nose-up within a few centimetres of the wall turns
the down ranger's ray onto the wall, which corrupts the height estimate. The wall stops the
vehicle; the accelerometer sees it.

- **Closing speed.** The flow estimate's velocity is biased near the wall, so the true closing
  speed comes from the front ranger (the slope of the horizontal range over
  ``CLOSE_IN_WINDOW_S``) and the reference's cruise speed is offset by the difference.
- **The touch height** (:func:`touch_drop_m`): pivoting about the stuck bumper tip from level
  to θ_d lifts the centre of mass by the pivot model's ``com_rise_m(0, θ_d)``; the close-in
  comes down by that, plus the config's ``perch.touch_offset_m`` (the tip's slide up the wall
  as the pitch-up starts, less what the height estimate misreads on the wall), below the
  perch height, so the perch ends at it.
- **The touch** (:meth:`CloseIn.touch_evidence`): body acc.x below −``TOUCH_ACC_G`` on
  ``TOUCH_ACC_TICKS`` consecutive ticks with the last horizontal front range within
  ``TOUCH_ACC_MARGIN_M`` of the level bumper reach (the thrust has no body-x component, so
  body-x specific force is drag plus the wall; farther off, the same dip is a gust or noise,
  and a pitch-up started in free air falls), or the front range at the reach for
  ``TOUCH_PRESS_S`` (a vehicle that drifted onto the wall closes in from contact, with no
  impact to see). Without an accelerometer, the range at the reach.
- **The y pause and gate** (``align.py``) hold the close-in off the wall until the estimated
  y is on the perch's, and may turn a touch down for its y, a bounded number of times.

See docs/perch-physics.md, the perch.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from controllers.perch.model import com_rise_m
from controllers.stages import Phase, Stage
from groundstation.mission.detection import Telemetry
from groundstation.mission.executor.align import ALIGN_BRAKE_MPS2, AlignPause
from groundstation.mission.executor.approach import GEOFENCE_MARGIN_M
from groundstation.mission.executor.base import StepContext
from groundstation.mission.executor.records import RUNNING, Verdict, failed
from groundstation.mission.executor.states import AlignState
from groundstation.mission.executor.track import MIN_SEGMENT_S, PlannedStage
from groundstation.mission.references import Quintic, RefSample, Segment, blend_duration_s

_A_APPROACHING = AlignState.APPROACHING
"""The member the tick compares with, taken once."""

CLOSE_IN_SPEED_MPS = 0.06
"""Speed toward the wall, level, until the bumper touches (m/s): slow keeps the impact
≲ 1 N, with no bounce."""
CLOSE_IN_ACCEL_MPS2 = 0.3
"""Peak acceleration of the blends into and within the close-in speed."""
CLOSE_IN_WINDOW_S = 0.5
"""Front readings over this window give the true closing speed (range slope)."""
CLOSE_IN_BIAS_MAX_MPS = 0.25
"""Largest flow-velocity bias the closing-speed servo corrects (m/s): the estimate's x
velocity can be off by more than 0.1 m/s near the wall, so the reference speed may go well
below zero."""
PIVOT_LOWER_S = 1.5
"""How long the close-in takes at least to come down to the touch height (s)."""
TOUCH_REACH_M = 0.056
"""The bumper's world-x reach level (θ ≈ 0): the CoM's horizontal distance at the touch."""
TOUCH_TOLERANCE_M = 0.008
"""A horizontal front range ≤ reach + this is at the reach (ranger noise ≈ 2.5 mm)."""
TOUCH_ACC_G = 0.025
"""Body acc.x below −this (g) is the wall pushing back."""
TOUCH_ACC_TICKS = 2
"""Consecutive ticks of acc evidence that make the touch."""
TOUCH_ACC_MARGIN_M = 0.02
"""The acc evidence counts only with the last horizontal front range at most this beyond the
level reach (m): the ranger's 10 Hz reading may be 0.1 s old (6 mm at the close-in speed) and
its noise is ±2.5 mm at the nominal scale, up to twice that on a noisier one."""
TOUCH_PRESS_S = 0.3
"""The front range at the level reach for this long is a touch too (s): a vehicle already
on the wall gives the accelerometer no impact, and the reference would otherwise run on to
the geofence while the vehicle, pressed into the wall, slid down it."""
TOUCH_Y_WINDOW_S = 1.0
"""The touch's y is the estimate's mean over this long before it (s): one sample of it is
±3 cm of flow noise at 1.5 m, and the estimate swings ±5-8 cm about the held y with a period
of ≈ 1.3 s (the EKF's corrections, which the lateral loop tracks only below its bandwidth),
while the vehicle itself, holding y and moving along x alone, moves far less; a window longer
than one swing averages it out. It also covers the time the vehicle may stand against the
wall before the touch is sensed."""


def touch_drop_m(theta_d_rad: float, offset_m: float) -> float:
    """How far below the perch height the close-in touches (m): the CoM's rise pivoting about
    the stuck tip from level to ``theta_d_rad`` (the pivot model's), plus ``offset_m`` (the
    config's ``perch.touch_offset_m``)."""
    return com_rise_m(0.0, theta_d_rad) + offset_m


@dataclass(frozen=True, slots=True)
class Touched:
    """The close-in judged the bumper on the wall."""

    why: str
    """The evidence."""
    y_m: float | None
    """The touch's y: the estimate's mean over ``TOUCH_Y_WINDOW_S`` (None: no sample)."""


class CloseIn:
    """One close-in, from its start to the touch (see the module docstring)."""

    def __init__(self, ctx: StepContext) -> None:
        self.ctx = ctx
        self.align = AlignPause(ctx)
        self._range_hist: deque[tuple[float, float, float, float]] = deque()
        """(t, horizontal range, estimated x, raw range) of distinct front readings over the
        last ``CLOSE_IN_WINDOW_S``."""
        self._y_t: deque[float] = deque()
        self._y: deque[float] = deque()
        """The times and the estimated y of the last ``TOUCH_Y_WINDOW_S``'s samples."""
        self._readings = 0
        """Front readings kept so far: the range window changes only when one is."""
        self._bias: tuple[int, float | None] | None = None
        """The closing-speed bias (true less estimated, m/s; None: no slope) and the
        reading count it was computed at."""
        self._limit_x_m = ctx.mission.safety.geofence.x_m[1] - GEOFENCE_MARGIN_M
        """The close-in fails once the reference reaches this x (m)."""
        self._v = CLOSE_IN_SPEED_MPS
        """The reference's current cruise speed (the servo's output)."""
        self._press_since_s: float | None = None
        """First of the front readings in a row at the level reach (``TOUCH_PRESS_S``)."""
        self._acc_ticks = 0

    def start(self, t: float, goal_z: float | None, drop_m: float) -> None:
        """Blend into the close-in speed along +x; z goes to ``goal_z``, or (None) ``drop_m``
        below where the reference is, over at least ``PIVOT_LOWER_S``."""
        v_c = CLOSE_IN_SPEED_MPS

        def build(s: RefSample, t0: float) -> Segment:
            dv = abs(v_c - float(s.vel_mps[0]))
            T = max(MIN_SEGMENT_S, blend_duration_s(dv, CLOSE_IN_ACCEL_MPS2))
            seg = Segment.velocity_blend(s, t0, (v_c, 0.0, 0.0), T)
            z0 = s.axis(2)
            z1 = goal_z if goal_z is not None else z0[0] - drop_m
            if abs(z1 - z0[0]) > 1e-9 or abs(z0[1]) > 1e-9:
                # touch low: the pivot lifts it back (or at the height a retry corrected)
                axes = list(seg.axes)
                axes[2] = Quintic.between(t0, max(T, PIVOT_LOWER_S), z0, (z1, 0.0, 0.0))
                seg = Segment(tuple(axes))  # type: ignore[arg-type]
            return seg

        self.ctx.track.set_stages([PlannedStage(Stage.CLOSE_IN, Phase.FREE, build)], t)

    def window_y(self) -> float | None:
        """The estimate's mean y over the last ``TOUCH_Y_WINDOW_S`` (what the touch's y would
        be were this the touch), None before any sample."""
        ys = self._y
        return sum(ys) / len(ys) if ys else None

    def tick(self, t: float, tel: Telemetry | None) -> Touched | Verdict:
        """Once a tick: the touch, or how the close-in goes on (failed at the geofence)."""
        track = self.ctx.track
        if tel is not None:
            y = float(tel.pos_m[1])
            if math.isfinite(y):
                y_t, ys = self._y_t, self._y
                y_t.append(t)
                ys.append(y)
                while y_t and t - y_t[0] > TOUCH_Y_WINDOW_S:
                    y_t.popleft()
                    ys.popleft()
        if tel is not None and tel.front_range_m is not None:
            r = tel.front_range_m
            if math.isfinite(r) and r > 0.0:
                self._note_range(t, tel)
        why = self.touch_evidence(tel, t)
        s = track.current(t)
        align = self.align
        if why is None:
            align.touch_rejected = False
        elif align.touch_rejected:
            why = None  # one verdict per contact
        elif align.state is not _A_APPROACHING:
            why = align.gate(t, s, why, self.window_y())
        if why is not None:
            return Touched(why, self.window_y())
        align.tick(t, tel, s, self.window_y())
        self._servo_speed(t, s)
        if float(s.pos_m[0]) >= self._limit_x_m:
            return failed("no wall touch before the geofence")
        return RUNNING

    def touch_evidence(self, tel: Telemetry | None, t: float) -> str | None:
        """Why the bumper is judged on the wall now (None: not yet); call once a tick."""
        if tel is None:
            return None
        r = tel.front_range_m
        horizontal = r * math.cos(float(tel.rpy_rad[1])) \
            if r is not None and math.isfinite(r) and r > 0.0 else None
        acc = tel.acc_g
        if acc is None or not math.isfinite(float(acc[0])):
            self._acc_ticks = 0
            if horizontal is not None and horizontal <= TOUCH_REACH_M:
                return f"range {r:.3f} m (no accelerometer)"
            return None
        near = horizontal is not None and horizontal <= TOUCH_REACH_M + TOUCH_ACC_MARGIN_M
        ax = float(acc[0])
        self._acc_ticks = self._acc_ticks + 1 if near and ax < -TOUCH_ACC_G else 0
        if self._acc_ticks >= max(1, TOUCH_ACC_TICKS):
            return f"acc.x {ax:.3f} g x{self._acc_ticks}, range {r:.3f} m"
        since = self._press_since_s
        if since is None or t - since < TOUCH_PRESS_S - 1e-9:
            return None
        return f"range {self._range_hist[-1][1]:.3f} m at the reach for {t - since:.2f} s"

    def _note_range(self, t: float, tel: Telemetry) -> None:
        """Keep the last ``CLOSE_IN_WINDOW_S`` of distinct front readings (the ranger is
        10 Hz; the telemetry repeats its last value between readings) with the estimate's x
        at the same tick, and time the run of readings at the level reach."""
        r = float(tel.front_range_m)  # type: ignore[arg-type]
        hist = self._range_hist
        if hist and hist[-1][3] == r:
            return
        horizontal = r * math.cos(float(tel.rpy_rad[1]))
        hist.append((t, horizontal, float(tel.pos_m[0]), r))
        self._readings += 1
        if horizontal > TOUCH_REACH_M + TOUCH_TOLERANCE_M:
            self._press_since_s = None
        elif self._press_since_s is None:
            self._press_since_s = t
        while hist and t - hist[0][0] > CLOSE_IN_WINDOW_S:
            hist.popleft()

    @staticmethod
    def _closing_bias(hist: deque[tuple[float, float, float, float]]) -> float | None:
        """The true closing speed (the horizontal range's slope over the readings, negated)
        less the estimate's (x̂'s slope over the same readings), m/s; None if the readings
        share one time. Depends on the readings alone: computed once per new reading."""
        ts = np.array([h[0] for h in hist])
        ts = ts - ts.mean()
        den = float(ts @ ts)
        if den <= 0.0:
            return None
        v_true = -float(ts @ np.array([h[1] for h in hist])) / den
        v_est = float(ts @ np.array([h[2] for h in hist])) / den
        return v_true - v_est

    def _servo_speed(self, t: float, s: RefSample) -> None:
        """Make the *true* closing speed the close-in speed (or the pause's range hold): the
        closing speed seen by the front ranger (slope of the horizontal range) is compared
        with the estimate's (slope of x̂ over the same readings) and the reference's cruise
        speed is offset by the difference. Changes are smooth velocity blends of x alone (the
        height profile is kept), never faster than ``CLOSE_IN_ACCEL_MPS2`` (braking means
        nose-up pitch), or ``ALIGN_BRAKE_MPS2`` while paused."""
        hist = self._range_hist
        if len(hist) < 3 or hist[-1][0] - hist[0][0] < 0.15:
            return
        if self._bias is None or self._bias[0] != self._readings:
            self._bias = (self._readings, self._closing_bias(hist))
        bias = self._bias[1]
        if bias is None:
            return
        v_c = self.align.target_speed_mps(CLOSE_IN_SPEED_MPS, hist[-1][1])
        b_max = CLOSE_IN_BIAS_MAX_MPS
        want = min(max(v_c - bias, v_c - b_max), v_c + b_max)
        if abs(want - self._v) < 0.01:
            return
        self._v = want
        dv = abs(want - float(s.vel_mps[0]))
        accel = ALIGN_BRAKE_MPS2 if self.align.holding else CLOSE_IN_ACCEL_MPS2
        T = max(MIN_SEGMENT_S, blend_duration_s(dv, accel))
        seg = Segment.velocity_blend(s, t, (want, 0.0, 0.0), T)
        track = self.ctx.track
        if track.segment is not None:  # x only: keep the close-in's height profile
            seg = Segment((seg.axes[0], seg.axes[1], track.segment.axes[2], seg.axes[3]))
        track.segment = seg
