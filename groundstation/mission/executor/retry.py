"""Judging a perch attempt, and the retry that stays on the wall.

An attempt fails when the pitch-up has not perched within the config's ``attempt_s`` of the
touch. A perch is never undone for its height: the pitch-up about a stuck tip lifts the CoM by
what the pivot model says (``controllers.perch.model.com_rise_m``), so the touch is planned that
much below the perch height, and a retry costs more than a few centimetres.

**The retry stays on the wall**: ``wall-leave`` pitches back to a light press
(``WALL_PRESS_RAD``, angle mode, the bumper still on the wall), ``wall-settle`` lets the
height estimate heal, ``wall-climb`` climbs or sinks along the wall (pressing, z tracked) to
the pivot's CoM rise from the press to θ_d (``com_rise_m``; from a quiet press the tip does
not slide) below the perch height, and ``contact-pitch`` starts again from there,
all in the perch phase. After seconds at 1 rad the x estimate is dead reckoning (the flow
deck is blind beyond 45°): a retry that backed off and closed in again would fly free on it,
and drift off the wall unseen; on the wall, x is the wall's.
"""

from __future__ import annotations

import math

from controllers.stages import Phase, Stage
from groundstation.mission.detection import ContactDetector, Telemetry
from groundstation.mission.executor.align import horizontal_range_m
from groundstation.mission.executor.close_in import TOUCH_REACH_M
from groundstation.mission.executor.landing import leave_wall_stages
from groundstation.mission.executor.track import PlannedStage, Track
from groundstation.mission.references import RefSample, Segment

WALL_PRESS_RAD = 0.06
"""Pitch toward the wall the retry holds while it settles and climbs: the thrust's horizontal
part (≈ 0.024 N at 40 g) keeps the bumper on the wall."""
WALL_CLIMB_SPEED_MPS = 0.2
"""Speed of the retry's climb to the touch height."""
WALL_CLIMB_TOL_M = 0.015
"""The retry pitches up once its height estimate is this close to the climb's goal ..."""
WALL_CLIMB_WAIT_S = 1.5
"""... or this long after the climb's reference arrived, wherever the height is (the pitch-up
goes ahead: the attempt is judged anyway)."""
WALL_RETOUCH_M = 0.03
"""After the climb, a horizontal front range within the level reach plus this is still on
the wall: the pitch-up starts from there (else the retry closes in again)."""


class AttemptJudge:
    """Judges one attempt, from its touch on."""

    def __init__(self, touch_t_s: float, attempt_s: float, detector: ContactDetector,
                 target_z_m: float | None, touch_z_m: float | None) -> None:
        self.touch_t_s = touch_t_s
        self._attempt_s = attempt_s
        self._detector = detector
        self._target = target_z_m
        """The perch height (None: unknown, the height is not judged)."""
        self._touch_z = touch_z_m
        self.next_goal_z: float | None = None
        """The height the next attempt should touch at (set with a failure)."""
        self._perched_once = False
        """The detector has said perched since the touch."""

    def failed(self, t: float, tel: Telemetry | None, perched_at_s: float | None) -> str | None:
        """Why the attempt failed (None: not failed); call once a tick. An attempt that has
        perched once is never failed: a perch that flickers is on the wall at θ_d already, and
        pitching it back to start again only risks it."""
        if self._perched_once or self._detector.perched or perched_at_s is not None:
            self._perched_once = True
            return None
        if t - self.touch_t_s < self._attempt_s:
            return None
        target = self._target
        self.next_goal_z = None if target is not None else self._touch_z
        return f"not perched {self._attempt_s:g} s after the touch"


class WallRetry:
    """One on-wall retry, from the failed attempt to the climb's end."""

    def __init__(self, track: Track, goal_z_m: float | None) -> None:
        self._track = track
        self.goal_z_m = goal_z_m
        """The climb's goal height (None: stay at the height it settles at)."""
        self._climb_done_s: float | None = None
        """When the climb's reference arrived."""

    def stages(self) -> list[PlannedStage]:
        """Pitch back to the press, settle, and climb (see the module docstring)."""
        return [*leave_wall_stages(self._track, WALL_PRESS_RAD), self._climb_stage()]

    def _climb_stage(self) -> PlannedStage:
        """In angle mode, pressing the wall at ``WALL_PRESS_RAD``, from the height the settle
        left it at (the estimate's: the reference still has the old contact height) to the
        goal. The perch law tracks z; x is the wall's."""
        track = self._track
        goal_z = self.goal_z_m

        def build(s: RefSample, t0: float) -> Segment:
            track.set_wall_stage(Stage.WALL_CLIMB)
            tel = track.last_tel
            start = s
            if tel is not None and math.isfinite(float(tel.pos_m[2])):
                pos, vel, acc = s.pos_m.copy(), s.vel_mps.copy(), s.acc_mps2.copy()
                pos[2], vel[2], acc[2] = float(tel.pos_m[2]), 0.0, 0.0
                start = RefSample(pos, vel, acc, s.theta_rad, s.theta_rate_radps,
                                  s.theta_acc_radps2)
            goal = start.pos_m.copy()
            if goal_z is not None:
                goal[2] = goal_z
            T = track.move_s(abs(float(goal[2] - start.pos_m[2])), WALL_CLIMB_SPEED_MPS)
            return Segment.to_pose(start, t0, goal, WALL_PRESS_RAD, T)

        return PlannedStage(Stage.WALL_CLIMB, Phase.PERCH, build)

    def climbed(self, t: float, tel: Telemetry | None) -> bool:
        """Call once a tick after the climb's reference has arrived: the height estimate is
        within ``WALL_CLIMB_TOL_M`` of the goal, or ``WALL_CLIMB_WAIT_S`` has passed."""
        if self._climb_done_s is None:
            self._climb_done_s = t
        goal = self.goal_z_m
        if goal is None or t - self._climb_done_s >= WALL_CLIMB_WAIT_S - 1e-9:
            return True
        return tel is not None and abs(float(tel.pos_m[2]) - goal) <= WALL_CLIMB_TOL_M

    @staticmethod
    def still_on_wall(tel: Telemetry | None) -> bool:
        """The horizontal front range within the level reach + ``WALL_RETOUCH_M``."""
        horizontal = horizontal_range_m(tel)
        return horizontal is not None and horizontal <= TOUCH_REACH_M + WALL_RETOUCH_M
