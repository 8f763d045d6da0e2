"""Leaving the wall, backing off it, landing, and knowing when the floor is reached.

Used by the release and land steps, by the failure landing (``abort``, ``land``) and by the
operator's or a failsafe's land command, and (pitching back to a light press) by the perch's
on-wall retry.

Leaving the wall is two stages in the perch phase: ``wall-leave`` pitches back to level (or
to a light press) in angle mode with z open loop, then ``wall-settle`` stays level beside
the wall while the height estimate heals; only then do the free-flight laws take over. While
pitched, x is the wall's (the perch law does not track it), so the reference's x moves to the
measured x meanwhile. The vehicle moves while it leaves (the firmware's rate loop still
carries the wall's couple for a few tenths of a second in angle mode), and the re-anchored
estimate sees it (x range-aided, y dead-reckoned: groundstation.flight.estimation.reanchor);
so the free flight after it (the back-off, a landing) is planned from the measured x, y and
their velocities (:func:`from_measured_xy`): it starts with no error, which would otherwise
be flown back as a jerk toward the wall. See docs/perch-physics.md, leaving the wall.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.stages import Phase, Stage
from groundstation.mission.detection import Telemetry
from groundstation.mission.executor.base import StepContext, StepLogic
from groundstation.mission.executor.records import COMPLETE, RUNNING, EventKind, Verdict
from groundstation.mission.executor.track import MIN_SEGMENT_S, PlannedStage, Track
from groundstation.mission.references import RefSample, Segment

LEAVE_WALL_PITCH_S = 0.5
"""Pitch-back-to-level time when leaving the wall (s)."""
LEAVE_SETTLE_S = 0.6
"""After pitching back to level on the wall, stay level beside it this long (z open loop on
the carried weight) before the free-flight laws take over: the height estimate reads
decimetres off for ≈ 0.5 s once the down ranger stops seeing the wall, and the free z law fed
that would cut the thrust and drop the vehicle."""
RELEASE_ACCEL_MPS2 = 0.2
"""Peak acceleration backing off the wall: nose-up pitch near the wall turns the down
ranger's ray onto the wall (tan|θ| > distance/height) and corrupts the z estimate, so the
back-off asks for at most ≈ 0.02 rad."""
RELEASE_BACKOFF_M = 0.3
"""How far the release (and a landing from the wall or the close-in) backs away along −x."""
MIN_JERK_PEAK_ACCEL = 5.7735
"""Peak acceleration of a rest-to-rest minimum-jerk move of d over T is 5.77·d/T²."""
LAND_Z_M = 0.0
"""The floor's height in the estimate's frame."""
LAND_SPEED_MPS = 0.3
"""Peak speed of a failure landing (a land step takes its own time)."""
TOUCHDOWN_Z_M = 0.05
"""A landing's descent is over (the flight stops the motors) once the estimated height has
stayed below this, slower than ``TOUCHDOWN_SPEED_MPS``, for ``TOUCHDOWN_S``, with the
reference within ``TOUCHDOWN_REF_M`` of the floor: a vehicle left on the floor with the thrust
near its weight has almost no friction there, and any tilt (an x or y error of the estimate)
slides it along the floor."""
TOUCHDOWN_SPEED_MPS = 0.1
TOUCHDOWN_S = 0.3
TOUCHDOWN_REF_M = 0.15
RELEASE_S = 2.0
"""A release step's duration when the mission leaves it open (s)."""
LAND_S = 2.0
"""A land step's duration when the mission leaves it open (s)."""


def leave_wall_stages(track: Track, theta_end_rad: float = 0.0) -> list[PlannedStage]:
    """Pitch back to level (or to ``theta_end_rad``, pressing the wall) and settle, both in the
    perch phase; nothing when not in the perch phase (decided now, when planned)."""
    if track.phase != Phase.PERCH:
        return []
    T = LEAVE_WALL_PITCH_S

    def build(s: RefSample, t: float) -> Segment:
        if track.wall_stage is not Stage.NONE:
            track.set_wall_stage(Stage.WALL_LEAVE)  # angle mode again, z open loop
        goal = s.pos_m + s.vel_mps * 0.5 * T
        tel = track.last_tel
        if tel is not None:
            goal[0] = float(tel.pos_m[0])
        return Segment.to_pose(s, t, goal, theta_end_rad, T)

    def settle(s: RefSample, t: float) -> Segment:
        if track.wall_stage is not Stage.NONE:
            track.set_wall_stage(Stage.WALL_SETTLE)  # level; z open loop while its estimate heals
        return Segment.dwell(s, t, LEAVE_SETTLE_S)

    return [PlannedStage("pitch-down", Phase.PERCH, build),
            PlannedStage("level-settle", Phase.PERCH, settle)]


def from_measured_xy(track: Track, s: RefSample) -> RefSample:
    """``s`` with its x, y position and velocity replaced by the measured ones (the
    re-anchored estimate's): a free flight that starts off the wall starts with no x, y
    error. Leaving the wall the vehicle moves (pitching back about the bumper, then level
    with the firmware's rate loop still carrying the wall's couple) while the reference
    stays where it touched; planned from the reference, free flight would begin with that
    drift as an error and fly it back, at the wall. z and θ stay the reference's (the
    height estimate is still healing). ``s`` itself when no telemetry has come."""
    tel = track.last_tel
    if tel is None:
        return s
    pos, vel = s.pos_m.copy(), s.vel_mps.copy()
    acc = s.acc_mps2.copy()
    for i in (0, 1):
        p, v = float(tel.pos_m[i]), float(tel.vel_mps[i])
        if math.isfinite(p) and math.isfinite(v):
            pos[i], vel[i], acc[i] = p, v, 0.0
    return RefSample(pos, vel, acc, s.theta_rad, s.theta_rate_radps, s.theta_acc_radps2)


def backoff_s(distance_m: float, speed_mps: float, at_least_s: float) -> float:
    """Duration of a rest-to-rest back-off: its peak speed and its peak acceleration
    (``RELEASE_ACCEL_MPS2``) both bounded, and no shorter than ``at_least_s``."""
    accel_T = math.sqrt(MIN_JERK_PEAK_ACCEL * abs(distance_m) / RELEASE_ACCEL_MPS2)
    return max(at_least_s, accel_T, Track.move_s(distance_m, speed_mps))


def landing_stages(track: Track, duration_s: float | None,
                   closing_in: bool) -> list[PlannedStage]:
    """Leave the wall if on it, and descend to ``LAND_Z_M`` over ``duration_s`` (a land step)
    or at ``LAND_SPEED_MPS`` (a failure or a command). Near the wall (perch phase, or a perch
    ``closing_in``) it backs off ``RELEASE_BACKOFF_M`` while descending, no faster than
    ``RELEASE_ACCEL_MPS2`` allows; the descent keeps its own time."""
    near_wall = track.phase == Phase.PERCH or closing_in
    backoff = RELEASE_BACKOFF_M if near_wall else 0.0
    stages = leave_wall_stages(track)
    off_wall = bool(stages)

    def build(s: RefSample, t: float) -> Segment:
        if off_wall:  # from where the vehicle is
            s = from_measured_xy(track, s)
        goal = np.array([s.pos_m[0] - backoff, s.pos_m[1], LAND_Z_M])
        if duration_s is not None:  # the mission's own landing time is obeyed
            T = max(duration_s, MIN_SEGMENT_S)
        else:  # a failure landing: as gentle as LAND_SPEED_MPS allows
            T = Track.move_s(float(np.linalg.norm(goal - s.pos_m)), LAND_SPEED_MPS)
        Tx = backoff_s(backoff, LAND_SPEED_MPS, T) if backoff > 0.0 else T
        return Segment.to_pose(s, t, goal, 0.0, [Tx, T, T, T])

    stages.append(PlannedStage("descend", Phase.FREE, build))
    return stages


class Touchdown:
    """Whether a landing's descent has reached the floor (see ``TOUCHDOWN_Z_M``)."""

    def __init__(self, track: Track) -> None:
        self._track = track
        self._since_s: float | None = None
        """First tick of the current run of on-the-floor ticks."""

    def check(self, t: float, tel: Telemetry | None) -> bool:
        """Call once a tick while landing; True (and a ``touchdown`` event) once down."""
        track = self._track
        s = track.current(t)
        on_floor = (track.activity == "descend" and tel is not None
                    and float(s.pos_m[2]) <= LAND_Z_M + TOUCHDOWN_REF_M
                    and float(tel.pos_m[2]) < LAND_Z_M + TOUCHDOWN_Z_M
                    and abs(float(tel.vel_mps[2])) < TOUCHDOWN_SPEED_MPS)
        if not on_floor:
            self._since_s = None
            return False
        assert tel is not None
        if self._since_s is None:
            self._since_s = t
        if t - self._since_s < TOUCHDOWN_S - 1e-9:
            return False
        track.emit(t, EventKind.TOUCHDOWN, f"height {float(tel.pos_m[2]):.3f} m")
        self._since_s = None
        return True


class ReleaseStep(StepLogic):
    """Leave the wall, then back off ``RELEASE_BACKOFF_M`` in free flight; the step's
    duration covers both."""

    def start(self, t: float) -> None:
        ctx = self.ctx
        total = ctx.step.duration_s or RELEASE_S
        stages = leave_wall_stages(ctx.track)
        off_wall = bool(stages)
        back_T = backoff_s(
            RELEASE_BACKOFF_M, ctx.mission.safety.max_speed_mps,
            max(total - (LEAVE_WALL_PITCH_S if stages else 0.0), MIN_SEGMENT_S))

        def build(s: RefSample, t0: float) -> Segment:
            if off_wall:  # from where the vehicle is
                s = from_measured_xy(ctx.track, s)
            goal = (s.pos_m[0] - RELEASE_BACKOFF_M, s.pos_m[1], s.pos_m[2])
            return Segment.to_pose(s, t0, goal, 0.0, back_T)

        stages.append(PlannedStage(Stage.BACK_OFF, Phase.FREE, build))
        ctx.track.set_stages(stages, t)


class LandStep(StepLogic):
    """Land over the step's duration; done when the descent is, or at the touchdown."""

    def __init__(self, ctx: StepContext, touchdown: Touchdown) -> None:
        super().__init__(ctx)
        self._touchdown = touchdown

    def start(self, t: float) -> None:
        ctx = self.ctx
        ctx.track.set_stages(landing_stages(ctx.track, ctx.step.duration_s or LAND_S, False), t)

    def tick(self, t: float, tel: Telemetry | None) -> Verdict:
        if self.ctx.track.stages_done(t) or self._touchdown.check(t, tel):
            return COMPLETE
        return RUNNING
