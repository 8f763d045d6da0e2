"""The mission executor: a state machine over the steps that turns them into references.

Each control tick (design.md §1: snapshot → VehicleState → MissionExecutor → controller) calls
:meth:`MissionExecutor.update` with the loop time and the latest telemetry; it returns the
reference (r, ṙ, r̈, yaw, phase, θ_d), the mission phase, what happened (events) and, when a
step fails, the failure policy the flight session must apply now.

Design choices, and why:

- **Continuity.** Every new segment starts from the current *reference* sample (p, v, a, θ,
  θ̇, θ̈), never from the measured state, so r, ṙ and θ are continuous across steps, stages,
  guards, timeouts and failure policies; the controllers see tracking error, not jumps.
- **Time-driven, telemetry-guarded.** Steps advance on the loop clock; telemetry only decides
  guards (``until:``), the approach's stand-off, its arrival at a target (``arrive_tol_m``)
  and the perch (contact/perched detection).
  Missing telemetry never makes a guard true.
- **Stages.** A step is one or more stages (activity, reference phase, segment); e.g. release
  = pitch back to 0 in the perch phase, then back off in free flight. The ``phase`` event marks
  each change of reference phase.
- **The perch: touch, then pitch.** Stage 1 (free phase, "close-in"): level, at
  ``close_in_speed_mps`` toward the wall until touch evidence (horizontal front range at the
  level bumper reach + tolerance, an x-deceleration spike, or the reference arrived at the
  touch point and held). The true closing speed is taken from the ranger (range slope) and
  the reference is offset by the flow estimate's bias; it never brakes toward the wall
  (braking is nose-up, and nose-up within a few cm of the wall turns the down ranger's ray
  onto the wall, corrupting the z estimate). Stage 2 (perch phase, "pitch-up"): ramp θ to
  θ_d over at least ``contact_ramp_s`` while in contact; x drifts to ``contact_standoff_m``
  off the estimated wall (x is the wall's in the perch phase). Leaving the wall, x re-bases
  to the measured x while pitching back, then backs off at ≤ ``release_accel_mps2``.
  ``pitch_entry="free"`` starts stage 2 instead at ``pitch_range_m`` off the
  wall, before any contact, with a fast ramp (``free_pitch_ramp_s``), so that the bumper
  meets the wall already past θ ≈ 0.56 rad: in contact below that, the wall's moment takes
  the whole saturated pitch torque of the firmware and the pitch stalls at ≈ 0.18 rad.
- **The perch in rate mode** (``pitch_entry="rate"``, the default): close in level (stage 1
  above) until the accelerometer says the bumper is on the wall (body acc.x < −``touch_acc_g``
  on ``touch_acc_ticks`` consecutive ticks with the front range < ``touch_acc_range_m``: the
  thrust has no body-x component, so body x specific force is drag plus the wall), or the
  front range at the level reach for ``touch_press_s``, then the perch phase with
  ``Reference.stage`` = ``contact-pitch`` (the perch controller pivots about the tip in the
  firmware's rate mode) until the pitch passes ``contact_pitch_switch_rad``,
  then ``contact-hold`` (rate mode) for the perch, the pose changes and a ``hold`` policy.
  Leaving the wall is ``wall-leave`` (angle mode, pitching back, z open loop), ``wall-settle``
  (level beside it, z open loop while the height estimate heals), then free flight.
  While on the wall the height estimate is not trusted (the down ranger sees the wall): z
  guards use the estimated height at the touch (:attr:`MissionExecutor.touch_z_m`).
- **Retries stay on the wall** (``perch_attempts``, ``retry_on_wall``): a failed attempt goes
  ``wall-leave`` to a light press, ``wall-settle``, ``wall-climb`` (angle mode, pressing, z
  tracked to the quiet-press touch height) and ``contact-pitch`` again, all in the perch
  phase: the x estimate after the wall is dead reckoning, and free flight would run on it.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from controllers import Reference
from groundstation.mission.detection import (
    ContactDetector,
    DetectionConfig,
    Telemetry,
    world_x_accel_g,
)
from groundstation.mission.model import GUARD_KEYS, Guard, Mission, PoseTarget, Step
from groundstation.mission.references import (
    Quintic,
    RefSample,
    Segment,
    blend_duration_s,
    min_jerk_duration_s,
)

MISSION_PHASES = ("ground", "free", "perch")
EVENT_KINDS = (
    "start", "complete", "timeout", "guard", "abort", "contact", "contact_lost", "perched",
    "done", "phase", "touch", "retry", "align", "touchdown",
)
"""``guard``: an ``until:`` guard was met and ended the step (success). ``timeout``: the step
failed (its ``timeout_s`` expired, or an approach reached the geofence without seeing the wall);
its ``on_failure`` policy follows. ``phase``: the reference phase changed (detail "a -> b").
``touch``: the perch's close-in stage judged the bumper on the wall (detail: the evidence) and
the pitch-up starts (after an on-wall retry's climb: "still on the wall …"). ``retry``: a
perch attempt failed (detail: why); the vehicle pitches back to a light press on the wall,
climbs or sinks along it to the touch height and pitches up again (``retry_on_wall``; else it
backs off and closes in again). ``align``: the
close-in paused a few centimetres off the wall until the estimated y settled (detail: the
range), then went on to the touch (detail: settled or not, and how long it waited).
``touchdown``: a landing reached the floor before its reference did (detail: the height); the
landing ends there and the flight stops the motors."""
ACTIONS = ("hold", "land", "cut", "abort")


@dataclass(frozen=True, slots=True)
class ExecutorConfig:
    """How the executor shapes what the mission file leaves open. Defaults for step fields
    the loader normally fills are used only when a field is None."""

    accel_mps2: float = 1.0
    """Peak acceleration of speed changes (approach cruise start/stop, hold-from-motion)."""
    min_segment_s: float = 0.3
    """Shortest move or stop, so a tiny distance never becomes a violent one."""
    contact_speed_mps: float = 0.3
    """Peak speed of the perch's reference drift toward the wall (doc §4.4 item 3)."""
    contact_standoff_m: float = 0.06
    """CoM-to-wall distance when perched: the front rotor-disc tips' world-x reach at
    θ = 1 rad, 0.0559·cos θ + 0.035·sin θ ≈ 0.060 m."""
    pivot_rise_m: float = 0.05
    """The close-in flies this much below the perch height: pivoting on the stuck bumper tip
    from level to 1 rad lifts the centre of mass 6.3 cm, less the 0-2 cm the tip slips
    while the pitch starts, so the vehicle ends about this much above where it touched.
    With a 0.1 s θ_d ramp in contact (the shipped missions' ``ramp_s``) the perched height
    came out +0.9 cm at 0.045 and +0.4 cm at 0.05 (medians over 65 perches, seeds 80-159);
    with 0.4 s the tip slipped 3-30 cm on 1 touch in 2 and 0.035 centred it."""
    pivot_lower_s: float = 1.5
    """How long the close-in takes to come down by ``pivot_rise_m``."""
    close_in_speed_mps: float = 0.06
    """Stage 1 of the perch: speed toward the wall, level, until the bumper touches (doc
    §4.4 item 3 wants ≲ 0.3 m/s at contact; slower keeps the impact ≲ 1 N, no bounce)."""
    contact_ramp_s: float = 1.0
    """Shortest pitch-up ramp in contact: the wall resists the pitch-up (the bumper has to
    slide back ~1 cm as its reach grows to 0.066 m at 0.56 rad) and a faster ramp bounces."""
    pitch_entry: str = "rate"
    """Where the pitch-up starts. ``rate`` (the default): touch level (accelerometer), then
    pitch about the bumper tip in the firmware's rate mode (module docstring). ``free``:
    in free air, ``pitch_range_m`` off the wall, so
    that the bumper meets the wall already pitched past ≈ 0.56 rad (beyond there its reach
    shrinks as θ grows, so the wall no longer resists the rest of the pitch-up). ``touch``:
    touch the wall level, then pitch in contact; on the fake this stalls at θ ≈ 0.18 rad:
    the wall's moment (normal force above the CoM, friction ahead of it, ≈ 0.06 m × N) eats
    the whole int16-saturated pitch torque of the firmware's rate loop (≈ 0.004 N m)."""
    touch_acc_g: float = 0.025
    """``rate`` entry: body acc.x below −this (g) is the wall pushing back (0.03 missed one
    seed in ten on the fake)."""
    touch_acc_ticks: int = 2
    """``rate`` entry: consecutive ticks of acc evidence that make the touch."""
    touch_acc_range_m: float = 0.10
    """``rate`` entry: the acc evidence counts only with the front range below this (m)."""
    touch_press_s: float = 0.3
    """``rate`` entry: the front ranger reading the level reach (horizontal range ≤
    ``touch_reach_m`` + ``touch_tolerance_m``) for this long is a touch too (0: off). A
    vehicle that drifted onto the wall during the y pause closes in from contact, with no
    impact for the accelerometer to see; the close-in's reference then ran on to the
    geofence while the vehicle, pitched into the wall (angle mode stalls there, the mixer
    saturated), slid down it to the floor (real time, perch_pose_change, 2 runs in 3)."""
    contact_theta_ramp_s: float | None = None
    """``rate`` entry: θ_d's ramp from the touch to the goal (None: the step's ``ramp_s``).
    The pitch-up in contact is the controller's pivot law, a PD on θ toward θ_d, so the
    ramp only shapes its reference; the shipped missions use 0.1 s. A slow one loses the
    first swing: the touch kicks the nose away from the wall (a 0.05-0.1 m/s touch by
    0.05-0.13 rad), the bumper leaves the wall, the pitch-up builds up speed in free air and
    the bumper strikes the wall again and bounces; each lost swing lets the tip slip 2-10 cm
    down the wall. Measured on perch_fixed, lockstep (``bench/perch_seeds.py``): touches
    followed by a slip over 3 cm, 0.4 s: 33 of 76, 0.2 s: 16, 0.1 s: 7, 0.01 s: 7; missions
    ok (with ``pivot_rise_m`` re-centred, seeds 80-159) 0.2 s: 53, 0.1 s: 56, 0.01 s: 54,
    against 38 at 0.4 s."""
    contact_pitch_switch_rad: float = 0.6
    """``rate`` entry: pitch at which the in-contact pitch-up hands over to the hold."""
    contact_pitch_max_s: float = 1.5
    """``rate`` entry: the hold starts at the latest this long after the touch."""
    pitch_range_m: float = 0.17
    """``free`` entry: horizontal front range (≈ CoM-to-wall distance) at which the pitch-up
    starts while closing in."""
    free_pitch_ramp_s: float = 0.25
    """``free`` entry: θ_d ramp time (the controller's ramp follows a reference moving at
    most 0.08 rad per 10 ms tick: a 1 rad min-jerk ramp needs ≥ 0.24 s)."""
    close_in_window_s: float = 0.5
    """Front readings over this window give the true closing speed (range slope)."""
    close_in_accel_mps2: float = 0.3
    """Peak acceleration of the blend into the close-in speed."""
    close_in_bias_max_mps: float = 0.25
    """Largest flow-velocity bias the close-in servo corrects (m/s): the estimate's x velocity
    can be off by > 0.1 m/s near the wall (the vehicle coasting into it at 0.16 m/s while the
    estimate reads it stopped), so the reference speed may go well below zero."""
    touch_reach_m: float = 0.056
    """The bumper's world-x reach level (θ ≈ 0): the CoM's horizontal distance at touch."""
    touch_tolerance_m: float = 0.008
    """Horizontal front range ≤ reach + this counts as touching (ranger noise ≈ 2.5 mm)."""
    perch_attempts: int = 3
    """Touches a perch step may make (1: no retry). An attempt fails when the pitch-up has
    not perched within ``attempt_s`` of the touch, or when it perched more than
    ``reperch_z_tol_m`` off the perch height (the tip slips 0-8 cm while the pitch starts, and
    once pitched the vehicle can neither climb nor slide down the wall under control). Then
    the retry stays on the wall (``retry_on_wall``): it pitches back to a light press, climbs
    or sinks along the wall to ``wall_pivot_rise_m`` below the perch height, and pitches up
    again from there. Measured on the fake (perch_fixed, seeds 0-159, the step's timeout
    40 s): missions ok 141 of 160 with 3 attempts, 111-116 with 1.

    The older retry (``retry_on_wall`` False) leaves the wall: it backs off
    ``retry_backoff_m`` and closes in again. After seconds at 1 rad the onboard velocity
    estimate is dead reckoning (the flow deck is blind beyond 45°) and off by 0.1-0.3 m/s for
    a second or more once level; the pinned x estimate does not see the vehicle drift 15-30
    cm off the wall during the settle and back-off, and the re-approach runs into the x bound
    of the fence (20 geofence trips in 160 with 3 attempts, against 7 with 1)."""
    attempt_s: float = 5.0
    """Longest time from a touch to perched before the attempt counts as failed."""
    retry_on_wall: bool = True
    """A retry stays on the wall: it pitches back to ``wall_press_rad`` (angle mode, the
    bumper still on the wall), settles there, climbs to the touch height along the wall and
    pitches up again, without leaving it. After seconds at 1 rad the x estimate is dead
    reckoning: a retry that backs off and closes in again runs on it, and on the fake 20 of
    160 seeds ended at the geofence that way, the vehicle drifting off the wall unseen.
    On the wall, x is the wall's. False: back off ``retry_backoff_m`` and close in again.
    The climb is judged by the height estimate, which the settle has given back."""
    wall_press_rad: float = 0.06
    """Pitch toward the wall the on-wall retry holds while it settles and climbs: the
    thrust's horizontal part (≈ 0.024 N at 40 g) keeps the bumper on the wall."""
    wall_climb_speed_mps: float = 0.2
    """Speed of the on-wall retry's climb to the touch height."""
    wall_pivot_rise_m: float = 0.065
    """The on-wall retry climbs to this much below the perch height: from a quiet press
    the tip does not slip, and the pivot to 1 rad lifts the centre of mass its 6.3 cm
    (``pivot_rise_m`` is for a moving touch, whose tip slips)."""
    wall_climb_tol_m: float = 0.015
    """The on-wall retry pitches up once its height estimate is this close to the climb's
    goal (or ``wall_climb_wait_s`` after the climb's reference arrived)."""
    wall_climb_wait_s: float = 1.5
    """How long past the climb's reference the retry waits for the height."""
    wall_retouch_m: float = 0.03
    """After the climb, a horizontal front range within the level reach plus this is still
    on the wall: the pitch-up starts from there (else the retry closes in again)."""
    reperch_z_tol_m: float = 0.02
    """Perched this far off the perch height (the mean over ``reperch_window_s``): try again
    (the mission's criterion is 3 cm)."""
    reperch_window_s: float = 0.3
    """Perched height averaged over this long before judging it."""
    retry_backoff_m: float = 0.02
    """How far a retry backs off the wall before closing in again."""
    retry_backoff_s: float = 1.5
    """How long that back-off (and the move to the corrected height) takes."""
    touch_y_window_s: float = 0.5
    """The touch's y is the estimate's mean over this long before it (see ``touch_y_m``)."""
    align_range_m: float | None = 0.09
    """Close-in: at this horizontal front range (m) the vehicle pauses, level, until its
    estimated y has settled on the perch's y, then touches (None: no pause). The estimate's
    y swings ±5-8 cm around the reference in the close-in (the onboard EKF's velocity
    corrections are an acceleration disturbance the lateral loop tracks only below its
    bandwidth), and the wall pins y at whatever it is at the touch. 0.09 m: braking there
    (``align_brake_mps2``, ≈ 2.6° of nose-up) stays below the ≈ 3.4° at which the down
    ranger's ray would meet the wall at 1.5 m; from there the touch is ≈ 0.6 s away. On
    perch_fixed, seeds 0-79: 32 missions ok with the pause, 21 without."""
    align_tol_m: float = 0.01
    """The pause ends when the estimate's mean y over ``align_window_s`` is this close to
    the reference's y, and its mean y velocity over it below ``align_speed_mps``."""
    align_speed_mps: float = 0.04
    align_window_s: float = 0.3
    align_max_s: float = 2.5
    """The longest single pause: then it closes in anyway."""
    align_abort_m: float | None = 0.02
    """The y gate (None: off). A settled y at the pause's end is no settled y at the touch:
    the estimate's y swings by ±5 cm in ≈ 1.3 s, about the time the closing takes, and the
    touch's y (``touch_y_m``) is the mean over the ``touch_y_window_s`` before it. So while
    closing, and at the touch itself (a touch during a pause too), that same mean is checked
    against the reference's y: this far off, the vehicle goes back to the pause (the
    range-hold takes it off the wall, level) and touches again. A level touch is undone in
    a second; a perch at the wrong y is not. The gate stops with ``align_budget_s``.

    Measured on the fake (perch_fixed, lockstep, seeds 0-79, ``bench/perch_seeds.py``): of
    the runs that touched, y more than 3 cm off in 31 of 70 without it, 8 of 64 with it
    (missions ok 26 → 36; seeds 80-159: 24 → 38)."""
    align_abort_range_m: float = 0.07
    """While closing, no going back nearer than this horizontal front range (m): the nose-up
    a vehicle may use this near the wall stops it within ≈ 1 cm at the close-in speed (the
    touch reach is 0.056 m); nearer, the touch itself is gated."""
    align_budget_s: float = 8.0
    """All the pauses of one close-in together (s): then it touches wherever y is."""
    align_reserve_s: float = 4.0
    """… and they end, at the latest, when the perch step's timeout is nearer than its
    ``hold_s`` plus this (s): the touch, the pitch-up and the perched detection take 3-4 s.
    perch_fixed's 24 s timeout leaves the whole budget."""
    align_brake_mps2: float = 0.45
    """Peak acceleration of the speed changes while paused (the close-in's own is
    ``close_in_accel_mps2``): the stop must come within a centimetre or two, and 0.45 m/s²
    is ≈ 2.6° of nose-up."""
    align_gain_per_s: float = 1.0
    """While paused, the reference x speed is this times the range error (range-servoed,
    like the close-in speed), at most the close-in speed either way."""
    touch_push_m: float = 0.005
    """The close-in reference aims this far past the touch point (presses lightly)."""
    touch_spike_g: float = 0.3
    """World-x deceleration (g) that counts as the touch while closing in."""
    touch_hold_s: float = 0.3
    """Reference arrived at the touch point without evidence: wait this long, then pitch."""
    release_accel_mps2: float = 0.2
    """Peak acceleration backing off the wall: nose-up pitch near the wall turns the down
    ranger's ray onto the wall (tan|θ| > distance/height) and corrupts the z estimate, so
    the back-off asks for at most ≈ 0.02 rad."""
    leave_settle_s: float = 0.6
    """After pitching back to level on the wall, stay level beside it this long (z open loop
    on the carried weight) before the free-flight laws take over: the height estimate reads
    decimetres off for ≈ 0.5 s once the down ranger stops seeing the wall, and the free z law
    fed that cut the thrust and dropped the vehicle by up to 0.9 m."""
    release_backoff_m: float = 0.3
    """How far the release (and a landing from the wall) backs away along −x."""
    leave_wall_pitch_s: float = 0.5
    """Pitch-back-to-level time when leaving the wall."""
    land_z_m: float = 0.0
    land_speed_mps: float = 0.3
    touchdown_z_m: float = 0.05
    """A landing's descent is over (the flight cuts the motors) once the estimated height
    has stayed below this, with ``touchdown_speed_mps``, for ``touchdown_s``, and the
    reference is within ``touchdown_ref_m`` of the floor: a vehicle left on the floor with
    the thrust near its weight has almost no friction there, and any tilt (an x or y error
    of the estimate) slides it along the floor."""
    touchdown_speed_mps: float = 0.1
    touchdown_s: float = 0.3
    touchdown_ref_m: float = 0.15
    arrive_tol_m: float = 0.05
    """An approach to a target is over once its reference has arrived and the estimate is
    within this of the target (the summary's criterion is twice this), like a waypoint's
    acceptance radius: the reference arriving is not the vehicle arriving (the estimate's
    lateral swing is ±5 cm, and a ChNN still learning lags by up to 10 cm)."""
    arrive_max_s: float = 3.0
    """… or this long after the reference arrived, wherever the vehicle is (the step's
    criterion then reports the miss)."""
    geofence_margin_m: float = 0.1
    ramp_theta: bool = True
    """True: θ_d in the reference ramps (min-jerk) with the step's times, and the perch
    controller's PitchRamp follows it. False: θ_d steps to each stage's goal and the
    controller's own ramp shapes it."""
    detection: DetectionConfig = field(default_factory=DetectionConfig)
    takeoff_s: float = 2.0
    hover_s: float = 2.0
    approach_speed_mps: float = 0.3
    perch_theta_rad: float = 1.0
    perch_ramp_s: float = 0.1
    perch_hold_s: float = 2.0
    release_s: float = 2.0
    land_s: float = 2.0


@dataclass(frozen=True, slots=True)
class MissionEvent:
    t_s: float
    step_index: int
    step_name: str
    event: str
    """One of :data:`EVENT_KINDS`."""
    detail: str = ""


@dataclass(frozen=True, slots=True)
class ExecutorOutput:
    reference: Reference
    phase: str
    """Mission phase: ``ground`` (not flying: before the first flying step, after landing or
    a cut), else the reference phase; the safety envelope keys link-loss policy on it."""
    step_index: int
    step_name: str
    events: list[MissionEvent]
    action: str | None
    """The failure policy to apply now (only on the tick it is decided), else None."""
    done: bool
    failed: bool
    """Set with ``done`` when the mission ends on a failure (cut, or abort once landed)."""
    activity: str = ""
    """What the reference is doing within the step (e.g. ``cruise``, ``pitch-up``, ``held``)."""
    sample: RefSample | None = None
    """The full reference sample, with θ̇ and θ̈ (for the recording)."""


@dataclass(slots=True)
class _Stage:
    activity: str
    phase: str
    build: Callable[[RefSample, float], Segment]


# modes of the executor as a whole
_STEPS, _LANDING, _HELD, _FINISHED = "steps", "landing", "held", "finished"
_FLYING_KINDS = frozenset({"takeoff", "hover", "approach", "perch", "pose_change", "release"})


class MissionExecutor:
    """Walks ``mission.steps`` in order; see the module docstring for the rules."""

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
        self._start = RefSample.at_rest(start_pos_m)
        self._segment: Segment | None = None
        self._ref_phase = "free"
        self._airborne = False
        self._stages: deque[_Stage] = deque()
        self._activity = "idle"
        self._mode = _STEPS
        self._step_i = -1
        self._step_t0_s = 0.0
        self._fail_after_landing = False
        self._perched_at_s: float | None = None
        self._approach_state = ""
        self._arrived_ref_s: float | None = None
        """When an approach's reference reached its target (see ``arrive_tol_m``)."""
        self._perch_state = ""
        self._touch_arrived_s: float | None = None
        self._range_hist: deque[tuple[float, float, float, float]] = deque()
        self._close_in_v = 0.0
        self._press_since_s: float | None = None
        """First of the front readings in a row at the level reach (``touch_press_s``)."""
        self._x_wall_est: float | None = None
        self._wall_stage = ""
        """``Reference.stage`` while in the perch phase (see the module docstring)."""
        self._acc_ticks = 0
        self._touch_t_s: float | None = None
        self.touch_z_m: float | None = None
        """The estimated height at the touch (level, the down ranger on the floor): the
        height while on the wall, where the estimate is off by decimetres."""
        self.touch_y_m: float | None = None
        """Estimated y at the touch, the mean over the ``touch_y_window_s`` before it: the
        wall holds y from then on while the estimate drifts, and one sample of it is ±3 cm
        of flow noise at 1.5 m (the vehicle can stand against the wall for half a second
        before the touch is sensed)."""
        self.touch_x_m: float | None = None
        """Estimated x at the touch (the wall holds it; see the flight's re-anchoring)."""
        self._y_hist: deque[tuple[float, float]] = deque()
        """(t, estimated y) over the close-in's last ``touch_y_window_s``."""
        self._align_state = ""
        """Close-in pause (``align_range_m``): "" before it, "hold" in it, "closing" after
        it (may go back to "hold", see ``align_abort_m``), "done" when it may not."""
        self._align_t_s: float | None = None
        self._align_paused_s = 0.0
        """Time spent in the close-in's earlier pauses (``align_budget_s``)."""
        self._touch_rejected = False
        """The y gate turned the current contact down (cleared once the evidence ends)."""
        self._align_y: deque[tuple[float, float, float]] = deque()
        """(t, estimated y, estimated ẏ) over the pause's last ``align_window_s``."""
        self.perch_attempt = 0
        self._retrying_on_wall = False
        self._climb_goal_z: float | None = None
        self._climb_done_s: float | None = None
        """Touches made in the current perch step (1 at the first)."""
        self._touch_goal_z: float | None = None
        """The height the next close-in touches at (None: perch height − pivot_rise_m)."""
        self._z_perched: deque[tuple[float, float]] = deque()
        """(t, estimated z) since perched, over ``reperch_window_s``."""
        self._z_judged = False
        self._touchdown_since_s: float | None = None
        self.done = False
        self.failed = False
        self._last_t_s: float | None = None
        self._last_tel: Telemetry | None = None
        """The latest telemetry seen (the perch plans its drift toward the wall from it)."""

    # -- public ---------------------------------------------------------------------------

    @property
    def step(self) -> Step | None:
        steps = self.mission.steps
        return steps[self._step_i] if 0 <= self._step_i < len(steps) else None

    @property
    def phase(self) -> str:
        return self._ref_phase if self._airborne else "ground"

    def update(self, t_s: float, telemetry: Telemetry | None) -> ExecutorOutput:
        """Advance to ``t_s`` (loop time, s) with the latest telemetry (None if none yet)."""
        t = float(t_s)
        if self._last_t_s is not None and t < self._last_t_s:
            t = self._last_t_s  # never run the reference backwards
        self._last_t_s = t
        events: list[MissionEvent] = []
        action: str | None = None
        if self._segment is None:
            self._segment = Segment.hold(self._start, t)

        if telemetry is not None:
            self._last_tel = telemetry
            for ev in self.detector.update(telemetry, self._segment.theta_goal_rad):
                self._emit(events, t, ev.event, ev.detail)

        if self._step_i < 0 and self._mode == _STEPS:
            self._start_step(0, t, events)

        for _ in range(4 * max(1, len(self.mission.steps)) + 8):  # bounded: no livelock
            if self._mode in (_FINISHED, _HELD):
                break
            self._advance_stages(t, events)
            if self._mode == _LANDING:
                if self._stages_done(t) or self._touched_down(t, telemetry, events):
                    self._airborne = False
                    self._finish(t, self._fail_after_landing, events)
                break
            outcome = self._tick_step(t, telemetry, events)
            if outcome is None:
                break
            if outcome == "ok":
                self._complete_step(t, events)
                continue
            action = self._fail(t, outcome, events)
            if action == "cut":
                break

        self._advance_stages(t, events)
        s = self._segment.sample(t)
        return self._output(t, s, events, action)

    # -- helpers --------------------------------------------------------------------------

    def _emit(self, events: list[MissionEvent], t: float, event: str, detail: str = "") -> None:
        step = self.step
        name = step.name if step is not None else ""
        events.append(MissionEvent(t, max(self._step_i, 0), name, event, detail))

    def _output(
        self, t: float, s: RefSample, events: list[MissionEvent], action: str | None
    ) -> ExecutorOutput:
        theta = s.theta_rad
        if not self.config.ramp_theta and self._ref_phase == "perch" and self._segment is not None:
            theta = self._segment.theta_goal_rad
        ref = Reference(
            pos_m=s.pos_m, vel_mps=s.vel_mps, acc_mps2=s.acc_mps2, yaw_rad=self.yaw_rad,
            yaw_rate_radps=0.0, phase=self._ref_phase, theta_d_rad=theta,
            stage=(self._wall_stage if self._ref_phase == "perch" else
                   ("close-in" if self._closing_in() else "")),
        )
        step = self.step
        return ExecutorOutput(
            reference=ref, phase=self.phase, step_index=max(self._step_i, 0),
            step_name=step.name if step is not None else "", events=events, action=action,
            done=self.done, failed=self.failed, activity=self._activity, sample=s,
        )

    def _closing_in(self) -> bool:
        """The perch step's close-in stage is what the reference does now (not a landing or
        a hold that followed it)."""
        step = self.step
        return (self._mode == _STEPS and step is not None and step.kind == "perch"
                and self._perch_state == "close-in" and self._activity.startswith("close-in"))

    def _current(self, t: float) -> RefSample:
        assert self._segment is not None
        return self._segment.sample(t)

    def _stop_s(self, s: RefSample) -> float:
        return max(self.config.min_segment_s, blend_duration_s(s.speed_mps, self.config.accel_mps2))

    def _move_s(self, distance_m: float, speed_mps: float) -> float:
        return max(self.config.min_segment_s, min_jerk_duration_s(distance_m, speed_mps))

    def _set_stages(self, stages: list[_Stage], t: float, events: list[MissionEvent]) -> None:
        self._stages = deque(stages)
        self._next_stage(t, events)

    def _next_stage(self, t: float, events: list[MissionEvent]) -> None:
        stage = self._stages.popleft()
        s = self._current(t)
        self._segment = stage.build(s, t)
        self._activity = stage.activity
        if stage.phase != self._ref_phase:
            self._emit(events, t, "phase", f"{self._ref_phase} -> {stage.phase}")
            self._ref_phase = stage.phase

    def _advance_stages(self, t: float, events: list[MissionEvent]) -> None:
        while self._stages and self._segment is not None and self._segment.finished(t):
            self._next_stage(t, events)

    def _stages_done(self, t: float) -> bool:
        return not self._stages and self._segment is not None and self._segment.finished(t)

    def _hold_stage(self, activity: str, phase: str | None = None) -> _Stage:
        return _Stage(activity, phase or self._ref_phase,
                      lambda s, t: Segment.stop(s, t, self._stop_s(s)))

    # -- stages shared by release, land and the failure landing ----------------------------

    def _leave_wall_stages(self, theta_end_rad: float = 0.0) -> list[_Stage]:
        """Pitch back to level (or to ``theta_end_rad``, pressing the wall) while still in
        the perch phase (the free law would otherwise start from a 1 rad attitude with a
        level-flight command). x is the wall's in the perch phase (the controller does not
        track it), so meanwhile the reference's x moves to the measured x: the free phase
        then starts with no x error, which would otherwise ask for a nose-up jerk next to
        the wall."""
        if self._ref_phase != "perch":
            return []
        T = self.config.leave_wall_pitch_s

        def build(s: RefSample, t: float) -> Segment:
            if self._wall_stage:
                self._wall_stage = "wall-leave"  # angle mode again, z open loop
            goal = s.pos_m + s.vel_mps * 0.5 * T
            tel = self._last_tel
            if tel is not None:
                goal[0] = float(tel.pos_m[0])
            return Segment.to_pose(s, t, goal, theta_end_rad, T)

        def settle(s: RefSample, t: float) -> Segment:
            if self._wall_stage:
                self._wall_stage = "wall-settle"  # level; z open loop while its estimate heals
            return Segment.dwell(s, t, self.config.leave_settle_s)

        return [_Stage("pitch-down", "perch", build), _Stage("level-settle", "perch", settle)]

    def _backoff_s(self, distance_m: float, speed_mps: float, at_least_s: float) -> float:
        """Duration of a rest-to-rest back-off: the peak speed and the peak acceleration
        (``release_accel_mps2``, min-jerk peak 5.77·d/T²) both bounded."""
        accel_T = math.sqrt(5.7735 * abs(distance_m) / self.config.release_accel_mps2)
        return max(at_least_s, accel_T, self._move_s(distance_m, speed_mps))

    def _landing_stages(self, duration_s: float | None) -> list[_Stage]:
        """Level off the wall if perched (then back off while descending), and descend to
        ``land_z_m`` over ``duration_s`` (a land step) or at ``land_speed_mps`` (a failure).
        From the wall, the back-off along x is no faster than ``release_accel_mps2``
        allows (its own duration), the descent keeps the step's time."""
        cfg = self.config
        step = self.step
        closing_in = step is not None and step.kind == "perch" and self._perch_state == "close-in"
        near_wall = self._ref_phase == "perch" or closing_in
        backoff = cfg.release_backoff_m if near_wall else 0.0
        stages = self._leave_wall_stages()

        def build(s: RefSample, t: float) -> Segment:
            goal = np.array([s.pos_m[0] - backoff, s.pos_m[1], cfg.land_z_m])
            if duration_s is not None:  # the mission's own landing time is obeyed
                T = max(duration_s, cfg.min_segment_s)
            else:  # a failure landing: as gentle as land_speed_mps allows
                T = self._move_s(float(np.linalg.norm(goal - s.pos_m)), cfg.land_speed_mps)
            Tx = self._backoff_s(backoff, cfg.land_speed_mps, T) if backoff > 0.0 else T
            return Segment.to_pose(s, t, goal, 0.0, [Tx, T, T, T])

        stages.append(_Stage("descend", "free", build))
        return stages

    def _touched_down(self, t: float, tel: Telemetry | None,
                      events: list[MissionEvent]) -> bool:
        """A landing's descent has reached the floor (see ``touchdown_z_m``); call once a
        tick while landing."""
        cfg = self.config
        s = self._current(t)
        on_floor = (self._activity == "descend" and tel is not None
                    and float(s.pos_m[2]) <= cfg.land_z_m + cfg.touchdown_ref_m
                    and float(tel.pos_m[2]) < cfg.land_z_m + cfg.touchdown_z_m
                    and abs(float(tel.vel_mps[2])) < cfg.touchdown_speed_mps)
        if not on_floor:
            self._touchdown_since_s = None
            return False
        if self._touchdown_since_s is None:
            self._touchdown_since_s = t
        if t - self._touchdown_since_s < cfg.touchdown_s - 1e-9:
            return False
        self._emit(events, t, "touchdown", f"height {float(tel.pos_m[2]):.3f} m")  # type: ignore[union-attr]
        self._touchdown_since_s = None
        return True

    # -- steps ----------------------------------------------------------------------------

    def _start_step(self, i: int, t: float, events: list[MissionEvent]) -> None:
        if i >= len(self.mission.steps):
            self._step_i = len(self.mission.steps) - 1
            self._finish(t, False, events)
            return
        self._step_i = i
        self._step_t0_s = t
        self._perched_at_s = None
        step = self.mission.steps[i]
        self._emit(events, t, "start", step.kind)
        if step.kind in _FLYING_KINDS:
            self._airborne = True
        cfg = self.config
        kind = step.kind
        if kind == "takeoff":
            height = step.height_m if step.height_m is not None else 1.0
            dur = step.duration_s or cfg.takeoff_s

            def build(s: RefSample, t0: float) -> Segment:
                goal = (s.pos_m[0], s.pos_m[1], height)
                return Segment.to_pose(s, t0, goal, 0.0, max(dur, cfg.min_segment_s))

            self._set_stages([_Stage("climb", "free", build)], t, events)
        elif kind in ("hover", "wait"):
            self._set_stages([self._hold_stage(kind)], t, events)
        elif kind == "approach":
            self._start_approach(step, t, events)
        elif kind == "perch":
            self._start_perch(step, t, events)
        elif kind == "pose_change":
            stages = [self._pose_stage(k, p) for k, p in enumerate(step.targets)]
            self._set_stages(stages or [self._hold_stage("pose")], t, events)
        elif kind == "release":
            self._start_release(step, t, events)
        elif kind == "land":
            self._set_stages(self._landing_stages(step.duration_s or cfg.land_s), t, events)
        else:  # the loader rejects unknown kinds; hold rather than crash mid-flight
            self._set_stages([self._hold_stage(f"unknown {kind}")], t, events)

    def _start_approach(self, step: Step, t: float, events: list[MissionEvent]) -> None:
        cfg = self.config
        speed = min(step.speed_mps or cfg.approach_speed_mps,
                    self.mission.safety.max_speed_mps)
        if step.target_m is not None:
            target = np.asarray(step.target_m, dtype=float)
            self._approach_state = "target"
            self._arrived_ref_s = None

            def build(s: RefSample, t0: float) -> Segment:
                dist = float(np.linalg.norm(target - s.pos_m))
                return Segment.to_pose(s, t0, target, s.theta_rad, self._move_s(dist, speed))

            self._set_stages([_Stage("approach", "free", build)], t, events)
            return
        self._approach_state = "cruise"

        def cruise(s: RefSample, t0: float) -> Segment:
            dv = abs(speed - float(s.vel_mps[0]))
            T = max(cfg.min_segment_s, blend_duration_s(dv, cfg.accel_mps2))
            return Segment.velocity_blend(s, t0, (speed, 0.0, 0.0), T)

        self._set_stages([_Stage("cruise", "free", cruise)], t, events)

    def _tick_arrival(self, step: Step, t: float, tel: Telemetry | None) -> str | None:
        """An approach to a target: "ok" once the reference is there and the vehicle too
        (``arrive_tol_m``), or ``arrive_max_s`` after the reference."""
        cfg = self.config
        if not self._stages_done(t):
            return None
        if self._arrived_ref_s is None:
            self._arrived_ref_s = t
            self._activity = "arriving"
        if t - self._arrived_ref_s >= cfg.arrive_max_s - 1e-9:
            return "ok"
        if tel is None or step.target_m is None:
            return None
        err = math.dist([float(v) for v in tel.pos_m], [float(v) for v in step.target_m])
        return "ok" if err <= cfg.arrive_tol_m else None

    def _tick_approach_standoff(self, step: Step, t: float, tel: Telemetry | None) -> str | None:
        """Cruise along +x until the wall is ``standoff_m`` ahead, then stop smoothly there."""
        cfg = self.config
        s = self._current(t)
        if self._approach_state == "cruise":
            v = max(float(s.vel_mps[0]), 1e-3)
            stop_T = max(cfg.min_segment_s, blend_duration_s(v, cfg.accel_mps2))
            stop_dist = 0.5 * v * stop_T
            standoff = step.standoff_m if step.standoff_m is not None else 0.2
            r = tel.front_range_m if tel is not None else None
            if r is not None and math.isfinite(r) and r > 0.0:
                wall_ahead = r * math.cos(float(tel.rpy_rad[1]))  # type: ignore[union-attr]
                goal_x = float(tel.pos_m[0]) + wall_ahead - standoff  # type: ignore[union-attr]
                remaining = goal_x - float(s.pos_m[0])
                if remaining <= stop_dist:
                    T = max(cfg.min_segment_s, 2.0 * max(remaining, 0.0) / v)
                    self._segment = Segment.stop(s, t, T)
                    self._approach_state = "stop"
                    self._activity = "stop"
                    return None
            limit = self.mission.safety.geofence.x_m[1] - cfg.geofence_margin_m
            if float(s.pos_m[0]) + stop_dist >= limit:
                self._segment = Segment.stop(s, t, stop_T)
                self._approach_state = "blocked"
                self._activity = "blocked"
            return None
        if self._approach_state in ("stop", "blocked") and self._segment is not None \
                and self._segment.finished(t):
            if self._approach_state == "stop":
                return "ok"
            return "no front range at the stand-off before the geofence"
        return None

    def _start_perch(self, step: Step, t: float, events: list[MissionEvent]) -> None:
        """A perch step: its first attempt (see :meth:`_close_in`)."""
        self.perch_attempt = 0
        self._touch_goal_z = None
        self._close_in(t, events)

    def _close_in(self, t: float, events: list[MissionEvent]) -> None:
        """Stage 1 of "touch, then pitch": close in at ``close_in_speed_mps``, level, in
        free flight (see :meth:`_tick_close_in`); the pitch-up is built at the touch. The
        height goes to ``_touch_goal_z`` on a retry, else ``pivot_rise_m`` below where it is."""
        cfg = self.config
        goal_z = self._touch_goal_z
        v_c = cfg.close_in_speed_mps
        self._perch_state = "close-in"
        self._reset_touch()
        self._close_in_v = v_c
        self._x_wall_est = self._wall_x_from(self._last_tel)
        self._wall_stage = ""
        self._align_state = "" if cfg.align_range_m is not None else "done"
        self._align_t_s = None
        self._align_paused_s = 0.0
        self._touch_rejected = False
        self._align_y.clear()

        def build(s: RefSample, t0: float) -> Segment:
            dv = abs(v_c - float(s.vel_mps[0]))
            T = max(cfg.min_segment_s, blend_duration_s(dv, cfg.close_in_accel_mps2))
            seg = Segment.velocity_blend(s, t0, (v_c, 0.0, 0.0), T)
            z0 = s.axis(2)
            z1 = goal_z if goal_z is not None else z0[0] - cfg.pivot_rise_m
            if abs(z1 - z0[0]) > 1e-9 or abs(z0[1]) > 1e-9:
                # touch low: the pivot lifts it back (or at the height a retry corrected)
                axes = list(seg.axes)
                axes[2] = Quintic.between(t0, max(T, cfg.pivot_lower_s), z0, (z1, 0.0, 0.0))
                seg = Segment(tuple(axes))  # type: ignore[arg-type]
            return seg

        self._set_stages([_Stage("close-in", "free", build)], t, events)

    def _reset_touch(self) -> None:
        """Forget the last attempt's touch: a new one is to be judged."""
        self._touch_arrived_s = None
        self._range_hist.clear()
        self._press_since_s = None
        self._acc_ticks = 0
        self._touch_t_s = None
        self.touch_z_m = None
        self.touch_y_m = None
        self.touch_x_m = None
        self._y_hist.clear()
        self._z_perched.clear()
        self._z_judged = False

    @staticmethod
    def _wall_x_from(tel: Telemetry | None) -> float | None:
        """The wall's x in the *estimate's* frame from one front-ranger reading: x̂ + r·cos θ.
        Re-estimated at every reading, so it drifts with the flow estimate and the distance
        to it stays what the ranger measures."""
        if tel is None:
            return None
        r = tel.front_range_m
        if r is None or not math.isfinite(r) or r <= 0.0:
            return None
        return float(tel.pos_m[0]) + r * math.cos(float(tel.rpy_rad[1]))

    def _touch_evidence(self, tel: Telemetry | None, t: float) -> str | None:
        """Why the pitch-up starts now (None: not yet): the bumper judged on the wall, or
        (``free`` entry) the wall at ``pitch_range_m``."""
        cfg = self.config
        if tel is None:
            return None
        r = tel.front_range_m
        if cfg.pitch_entry == "rate":
            return self._touch_by_acc(tel, t)
        if r is not None and math.isfinite(r) and r > 0.0:
            horizontal = r * math.cos(float(tel.rpy_rad[1]))
            if horizontal <= cfg.touch_reach_m + cfg.touch_tolerance_m:
                return f"range {horizontal:.3f} m"
            if cfg.pitch_entry == "free" and horizontal <= cfg.pitch_range_m:
                return f"range {horizontal:.3f} m, pitching in free air"
        if tel.acc_g is not None and float(tel.vel_mps[0]) > -0.02:
            ax = world_x_accel_g(tel.rpy_rad, tel.acc_g)
            if math.isfinite(ax) and ax < -cfg.touch_spike_g:
                return f"x-deceleration {ax:.2f} g"
        return None

    def _touch_by_acc(self, tel: Telemetry, t: float) -> str | None:
        """``rate`` entry: body acc.x < −``touch_acc_g`` on ``touch_acc_ticks`` consecutive
        ticks with the front range < ``touch_acc_range_m`` (call once per tick). Without an
        accelerometer, the horizontal front range at the level reach (no tolerance)."""
        cfg = self.config
        r = tel.front_range_m
        near = r is not None and math.isfinite(r) and 0.0 < r < cfg.touch_acc_range_m
        acc = tel.acc_g
        if acc is None or not math.isfinite(float(acc[0])):
            self._acc_ticks = 0
            if near and r * math.cos(float(tel.rpy_rad[1])) <= cfg.touch_reach_m:  # type: ignore[operator]
                return f"range {r:.3f} m (no accelerometer)"
            return None
        ax = float(acc[0])
        self._acc_ticks = self._acc_ticks + 1 if near and ax < -cfg.touch_acc_g else 0
        if self._acc_ticks >= max(1, cfg.touch_acc_ticks):
            return f"acc.x {ax:.3f} g x{self._acc_ticks}, range {r:.3f} m"
        return self._touch_by_press(t)

    def _touch_by_press(self, t: float) -> str | None:
        """The front ranger at the level reach for ``touch_press_s`` (see there)."""
        cfg = self.config
        since = self._press_since_s
        if cfg.touch_press_s <= 0.0 or since is None or t - since < cfg.touch_press_s - 1e-9:
            return None
        return f"range {self._range_hist[-1][1]:.3f} m at the reach for {t - since:.2f} s"

    def _tick_close_in(
        self, step: Step, t: float, tel: Telemetry | None, events: list[MissionEvent]
    ) -> str | None:
        """Stage 1: cruise at the close-in speed until touch evidence, then stage 2.

        The reference never decelerates toward the wall before the touch (the wall does
        that): braking needs nose-up pitch, and nose-up within a few cm of the wall turns the
        down ranger's ray onto the wall, which corrupts the z estimate. Touch evidence: the
        horizontal front range at the level reach (+ tolerance), an x-deceleration spike,
        or the reference arrived at the estimated contact point (+ push) and held there
        ``touch_hold_s`` (the ranger may have dropped out at the last moment).
        """
        cfg = self.config
        if tel is not None and math.isfinite(float(tel.pos_m[1])):
            self._y_hist.append((t, float(tel.pos_m[1])))
            while self._y_hist and t - self._y_hist[0][0] > cfg.touch_y_window_s:
                self._y_hist.popleft()
        if tel is not None and tel.front_range_m is not None:
            x_wall = self._wall_x_from(tel)
            if x_wall is not None:
                self._x_wall_est = x_wall
                self._note_range(t, tel)
        why = self._touch_evidence(tel, t)
        s = self._current(t)
        if why is None:
            self._touch_rejected = False
        elif self._align_state in ("hold", "closing"):
            # one verdict per contact: a rejected touch stays rejected until it has ended
            why = None if self._touch_rejected else self._touch_y_gate(t, s, why, events)
        if why is None:
            self._tick_align(t, tel, s, events)
        if why is None and self._touch_arrived_s is None:
            self._servo_close_in_speed(t, s)
        if why is None and self._x_wall_est is not None and cfg.pitch_entry != "rate":
            # (the rate entry keeps cruising instead: the flow estimate's x is biased by
            # centimetres near the wall, and an early "arrival" would pitch in free air; the
            # wall stops the vehicle and the accelerometer sees it)
            x_touch = self._x_wall_est - cfg.touch_reach_m + cfg.touch_push_m
            if self._touch_arrived_s is None and float(s.pos_m[0]) >= x_touch:
                # arrived without evidence: hold the reference there (pressing lightly)
                self._segment = Segment.stop(s, t, self._stop_s(s))
                self._activity = "close-in hold"
                self._touch_arrived_s = t
            elif self._touch_arrived_s is not None \
                    and t - self._touch_arrived_s >= cfg.touch_hold_s:
                why = "reference arrived and held"
        if why is not None:
            self._perch_state = "pitch"
            self._emit(events, t, "touch", why)
            self._start_pitch_up(step, t, events)
            return None
        limit = self.mission.safety.geofence.x_m[1] - cfg.geofence_margin_m
        if float(s.pos_m[0]) >= limit:
            return "no wall touch before the geofence"
        return None

    def _tick_align(self, t: float, tel: Telemetry | None, s: RefSample,
                    events: list[MissionEvent]) -> None:
        """The close-in's pause at ``align_range_m`` (see there): hold the range, level,
        until the estimated y has settled on the reference's y, or ``align_max_s``."""
        cfg = self.config
        if self._align_state == "done" or tel is None or cfg.align_range_m is None:
            return
        horizontal = _horizontal_range_m(tel)
        if self._align_state == "":
            if horizontal is not None and horizontal <= cfg.align_range_m:
                self._pause_close_in(t, f"pausing at range {horizontal:.3f} m", events)
            return
        if self._align_state == "closing":
            y_touch = self._touch_window_y()
            if (cfg.align_abort_m is None or horizontal is None or y_touch is None
                    or horizontal <= cfg.align_abort_range_m):
                return
            off = y_touch - float(s.pos_m[1])
            if abs(off) > cfg.align_abort_m:
                if self._pause_left_s(t) <= 0.0:
                    self._align_state = "done"
                    self._emit(events, t, "align", f"touching {off * 100:+.1f} cm off in y "
                               f"(no pause time left after {self._align_paused_s:.2f} s)")
                else:
                    self._pause_close_in(t, f"pausing again at range {horizontal:.3f} m: y "
                                         f"{off * 100:+.1f} cm off", events)
            return
        y, vy = float(tel.pos_m[1]), float(tel.vel_mps[1])
        if math.isfinite(y) and math.isfinite(vy):
            self._align_y.append((t, y, vy))
        while self._align_y and t - self._align_y[0][0] > cfg.align_window_s:
            self._align_y.popleft()
        settled = False
        hist = self._align_y
        if hist and hist[-1][0] - hist[0][0] >= cfg.align_window_s - 0.02:
            y_mean = sum(h[1] for h in hist) / len(hist)
            vy_mean = sum(h[2] for h in hist) / len(hist)
            settled = (abs(y_mean - float(s.pos_m[1])) <= cfg.align_tol_m
                       and abs(vy_mean) <= cfg.align_speed_mps)
        waited = t - (self._align_t_s if self._align_t_s is not None else t)
        if settled or waited >= cfg.align_max_s or self._pause_left_s(t) <= 0.0:
            self._align_paused_s += waited
            self._align_state = "closing"
            # a contact that outlasted the pause is judged again on the y it has now: the
            # range hold need not pull a vehicle pressed into the wall off it, and kept
            # rejected, that contact would never pitch up (the reference cruised on to the
            # geofence while the airframe slid down the wall)
            self._touch_rejected = False
            self._activity = "close-in"
            why = "y settled" if settled else f"not settled in {waited:.2f} s"
            self._emit(events, t, "align", f"closing in ({why}, after {waited:.2f} s)")

    def _touch_y_gate(self, t: float, s: RefSample, why: str,
                      events: list[MissionEvent]) -> str | None:
        """A touch during or after the pause: pitch up (``why``) if its y, the mean over
        ``touch_y_window_s`` that becomes ``touch_y_m``, is within ``align_abort_m`` of the
        reference's, else (pause time left) back to the pause, level, and touch again."""
        cfg = self.config
        y_touch = self._touch_window_y()
        if cfg.align_abort_m is None or y_touch is None or self._pause_left_s(t) <= 0.0:
            return why
        off = y_touch - float(s.pos_m[1])
        if abs(off) <= cfg.align_abort_m:
            return why
        self._touch_rejected = True
        self._pause_close_in(t, f"touched {off * 100:+.1f} cm off in y ({why}): "
                             "back to the pause", events)
        return None

    def _touch_window_y(self) -> float | None:
        """The estimate's mean y over the last ``touch_y_window_s`` (what ``touch_y_m``
        would be were this the touch), None before any sample."""
        hist = self._y_hist
        return sum(y for _, y in hist) / len(hist) if hist else None

    def _pause_left_s(self, t: float) -> float:
        """Pause time the close-in has left: ``align_budget_s`` less the pauses so far
        (this one too), and no later than the step's timeout allows (``align_reserve_s``)."""
        cfg = self.config
        used = self._align_paused_s
        if self._align_state == "hold" and self._align_t_s is not None:
            used += t - self._align_t_s
        left = cfg.align_budget_s - used
        step = self.mission.steps[self._step_i]
        if step.timeout_s is not None:
            deadline = self._step_t0_s + step.timeout_s - (step.hold_s or 0.0) \
                - cfg.align_reserve_s
            left = min(left, deadline - t)
        return left

    def _pause_close_in(self, t: float, why: str, events: list[MissionEvent]) -> None:
        """Enter the close-in's y pause (range-hold at ``align_range_m``), or restart it."""
        if self._align_state == "hold" and self._align_t_s is not None:
            self._align_paused_s += t - self._align_t_s
        self._align_state = "hold"
        self._align_t_s = t
        self._align_y.clear()
        self._activity = "close-in align"
        self._emit(events, t, "align", why)

    def _close_in_target_mps(self) -> float:
        """The true closing speed the close-in servo aims at: the close-in speed, or in the
        y pause a range-hold (``align_gain_per_s`` × range error)."""
        cfg = self.config
        v_c = cfg.close_in_speed_mps
        if self._align_state != "hold" or cfg.align_range_m is None or not self._range_hist:
            return v_c
        err = self._range_hist[-1][1] - cfg.align_range_m
        return min(max(cfg.align_gain_per_s * err, -v_c), v_c)

    def _note_range(self, t: float, tel: Telemetry) -> None:
        """Keep the last ``close_in_window_s`` of distinct front readings (the ranger is
        10 Hz; the telemetry repeats its last value between readings) with the estimate's x
        at the same tick."""
        r = float(tel.front_range_m)  # type: ignore[arg-type]
        hist = self._range_hist
        if hist and hist[-1][3] == r:
            return
        horizontal = r * math.cos(float(tel.rpy_rad[1]))
        hist.append((t, horizontal, float(tel.pos_m[0]), r))
        cfg = self.config
        if horizontal > cfg.touch_reach_m + cfg.touch_tolerance_m:
            self._press_since_s = None
        elif self._press_since_s is None:
            self._press_since_s = t
        while hist and t - hist[0][0] > self.config.close_in_window_s:
            hist.popleft()

    def _servo_close_in_speed(self, t: float, s: RefSample) -> None:
        """Make the *true* closing speed the close-in speed: the flow estimate's velocity is
        biased near the wall (its camera's view and the drift), so the closing speed seen by
        the front ranger (slope of the horizontal range) is compared with the estimate's
        (slope of x̂ over the same readings) and the reference cruise speed is offset by the
        difference. Changes are smooth velocity blends, never faster than
        ``close_in_accel_mps2`` (braking means nose-up pitch)."""
        cfg = self.config
        hist = self._range_hist
        if len(hist) < 3 or hist[-1][0] - hist[0][0] < 0.15:
            return
        ts = np.array([h[0] for h in hist])
        ts = ts - ts.mean()
        den = float(ts @ ts)
        if den <= 0.0:
            return
        v_true = -float(ts @ np.array([h[1] for h in hist])) / den
        v_est = float(ts @ np.array([h[2] for h in hist])) / den
        bias = v_true - v_est
        v_c = self._close_in_target_mps()
        b_max = cfg.close_in_bias_max_mps
        want = min(max(v_c - bias, v_c - b_max), v_c + b_max)
        if abs(want - self._close_in_v) < 0.01:
            return
        self._close_in_v = want
        dv = abs(want - float(s.vel_mps[0]))
        accel = cfg.align_brake_mps2 if self._align_state == "hold" else cfg.close_in_accel_mps2
        T = max(cfg.min_segment_s, blend_duration_s(dv, accel))
        seg = Segment.velocity_blend(s, t, (want, 0.0, 0.0), T)
        if self._segment is not None:  # x only: keep the close-in's height profile
            seg = Segment((seg.axes[0], seg.axes[1], self._segment.axes[2], seg.axes[3]))
        self._segment = seg

    def _start_pitch_up(self, step: Step, t: float, events: list[MissionEvent]) -> None:
        """Stage 2: in contact, ramp θ to θ_d in the perch phase (friction carries the
        weight deficit during the ramp); x drifts to the perched stand-off in the estimate's
        frame (x is the wall's, not the controller's, in the perch phase)."""
        cfg = self.config
        theta_d = step.theta_d_rad if step.theta_d_rad is not None else cfg.perch_theta_rad
        if cfg.pitch_entry == "rate":
            self._start_rate_pitch(step, t, theta_d, events)
            return
        if cfg.pitch_entry == "free":
            ramp = max(cfg.free_pitch_ramp_s, 1e-3)
        else:
            ramp = max(step.ramp_s or cfg.perch_ramp_s, cfg.contact_ramp_s, 1e-3)
        x_wall = self._x_wall_est

        def build(s: RefSample, t0: float) -> Segment:
            goal = s.pos_m + s.vel_mps * 0.5 * ramp
            durations = [ramp, ramp, ramp, ramp]
            if x_wall is not None:
                goal[0] = x_wall - cfg.contact_standoff_m
                dx = abs(goal[0] - float(s.pos_m[0]))
                durations[0] = max(ramp, min_jerk_duration_s(dx, cfg.contact_speed_mps))
            return Segment.to_pose(s, t0, goal, theta_d, durations)

        self._set_stages([_Stage("pitch-up", "perch", build)], t, events)

    def _start_rate_pitch(
        self, step: Step, t: float, theta_d: float, events: list[MissionEvent]
    ) -> None:
        """``rate`` entry, stage 2: on the wall, level. The reference stops where it is (the
        wall holds x; z is the contact height) and θ_d ramps to the goal over the step's
        ramp time (the hold law follows it; the pitch-up itself is the controller's)."""
        cfg = self.config
        ramp = max(cfg.contact_theta_ramp_s if cfg.contact_theta_ramp_s is not None
                   else (step.ramp_s or cfg.perch_ramp_s), 1e-3)
        tel = self._last_tel
        self._wall_stage = "contact-pitch"
        self._touch_t_s = t
        self.perch_attempt += 1
        self.touch_z_m = float(tel.pos_m[2]) if tel is not None else None
        y_touch = self._touch_window_y()
        self.touch_y_m = y_touch if y_touch is not None else (
            float(tel.pos_m[1]) if tel is not None else None)
        self.touch_x_m = float(tel.pos_m[0]) if tel is not None else None

        def build(s: RefSample, t0: float) -> Segment:
            T = self._stop_s(s)
            goal = s.pos_m + s.vel_mps * 0.5 * T
            return Segment.to_pose(s, t0, goal, theta_d, [T, T, T, ramp])

        self._set_stages([_Stage("contact-pitch", "perch", build)], t, events)

    def _tick_contact_pitch(self, t: float, tel: Telemetry | None) -> None:
        """Hand the in-contact pitch-up over to the hold past the switch pitch (or late)."""
        cfg = self.config
        if self._wall_stage != "contact-pitch":
            return
        late = self._touch_t_s is not None and t - self._touch_t_s >= cfg.contact_pitch_max_s
        pitched = tel is not None and float(tel.rpy_rad[1]) > cfg.contact_pitch_switch_rad
        if pitched or late:
            self._wall_stage = "contact-hold"
            self._activity = "contact-hold"

    def _pose_stage(self, k: int, target: PoseTarget) -> _Stage:
        def build(s: RefSample, t0: float) -> Segment:
            goal = s.pos_m.copy()
            if target.z_m is not None:
                goal[2] = target.z_m
            theta = target.theta_d_rad if target.theta_d_rad is not None else s.theta_rad
            T = max(target.duration_s, self.config.min_segment_s)
            return Segment.to_pose(s, t0, goal, theta, T)

        phase = self._ref_phase if self._airborne else "free"
        return _Stage(f"pose {k + 1}", phase, build)

    def _start_release(self, step: Step, t: float, events: list[MissionEvent]) -> None:
        cfg = self.config
        total = step.duration_s or cfg.release_s
        stages = self._leave_wall_stages()
        back_T = self._backoff_s(
            cfg.release_backoff_m, self.mission.safety.max_speed_mps,
            max(total - (cfg.leave_wall_pitch_s if stages else 0.0), cfg.min_segment_s))

        def build(s: RefSample, t0: float) -> Segment:
            goal = (s.pos_m[0] - cfg.release_backoff_m, s.pos_m[1], s.pos_m[2])
            return Segment.to_pose(s, t0, goal, 0.0, back_T)

        stages.append(_Stage("back-off", "free", build))
        self._set_stages(stages, t, events)

    def _tick_step(self, t: float, tel: Telemetry | None, events: list[MissionEvent]) -> str | None:
        """None: keep going; "ok": the step is complete; other text: the step failed (why)."""
        step = self.step
        assert step is not None
        elapsed = t - self._step_t0_s
        kind = step.kind
        outcome: str | None = None
        if kind in ("hover", "wait"):
            dur = step.duration_s if step.duration_s is not None else self.config.hover_s
            if elapsed >= dur - 1e-9:
                outcome = "ok"
        elif kind == "approach" and self._approach_state != "target":
            outcome = self._tick_approach_standoff(step, t, tel)
        elif kind == "approach":
            outcome = self._tick_arrival(step, t, tel)
        elif kind == "perch" and self._perch_state == "close-in":
            outcome = self._tick_close_in(step, t, tel, events)
        elif kind == "perch" and self._perch_state == "retry":
            if self._stages_done(t):  # level (or pressing), at the corrected height
                if not self._retrying_on_wall:
                    self._close_in(t, events)
                elif self._climbed(t, tel):
                    if self._still_on_wall(tel):
                        self._retouch(step, t, tel, events)
                    else:
                        self._close_in(t, events)
        elif kind == "perch":
            self._tick_contact_pitch(t, tel)
            why = self._attempt_failed(step, t, tel)
            if why is not None and self.perch_attempt < max(1, self.config.perch_attempts):
                self._retry_perch(t, why, events)
                return None
            if self.detector.perched:
                if self._perched_at_s is None:
                    self._perched_at_s = t
                hold = step.hold_s if step.hold_s is not None else self.config.perch_hold_s
                if t - self._perched_at_s >= hold - 1e-9:
                    outcome = "ok"
                else:
                    self._activity = "perched"
            else:
                self._perched_at_s = None
        elif self._stages_done(t) or (kind == "land" and self._touched_down(t, tel, events)):
            outcome = "ok"
        if outcome is not None:
            return outcome
        if not step.until.is_empty() and self._guard_met(step.until, tel):
            self._emit(events, t, "guard", _guard_text(step.until))
            return "ok"
        if step.timeout_s is not None and elapsed >= step.timeout_s - 1e-9:
            return f"timeout after {step.timeout_s:g} s"
        return None

    def _attempt_failed(self, step: Step, t: float, tel: Telemetry | None) -> str | None:
        """Why the current perch attempt failed, or None (see ``perch_attempts``). Sets the
        touch height of the next attempt."""
        cfg = self.config
        if self._touch_t_s is None:
            return None
        target = self._perch_height(step)
        if not self.detector.perched:
            self._z_perched.clear()
            if t - self._touch_t_s >= cfg.attempt_s and self._perched_at_s is None:
                self._touch_goal_z = target - cfg.pivot_rise_m if target is not None \
                    else self.touch_z_m
                return f"not perched {cfg.attempt_s:g} s after the touch"
            return None
        if self._z_judged or tel is None or target is None:
            return None
        self._z_perched.append((t, float(tel.pos_m[2])))
        if self._z_perched[-1][0] - self._z_perched[0][0] < cfg.reperch_window_s - 1e-9:
            return None
        self._z_judged = True
        z = sum(zk for _, zk in self._z_perched) / len(self._z_perched)
        err = z - target
        if abs(err) <= cfg.reperch_z_tol_m:
            return None
        # the same touch height again: the slip while the pitch starts varies from touch to
        # touch (0-8 cm on the fake), so correcting by the last error overshoots as often
        # as it helps; the nominal height is the best guess
        self._touch_goal_z = target - cfg.pivot_rise_m
        return f"perched at z {z:.3f} m, {err * 100:+.1f} cm off {target:.2f} m"

    def _perch_height(self, step: Step) -> float | None:
        """The height the perch should end at: the approach target's z before this step."""
        for prev in reversed(self.mission.steps[: self._step_i]):
            if prev.kind == "approach" and prev.target_m is not None:
                return float(prev.target_m[2])
            if prev.kind == "takeoff" and prev.height_m is not None:
                return float(prev.height_m)
        return None

    def _retry_perch(self, t: float, why: str, events: list[MissionEvent]) -> None:
        """Level off the wall, back off a little while moving to the corrected touch height
        (``_touch_goal_z``), then (in :meth:`_tick_step`) close in again."""
        cfg = self.config
        self._emit(events, t, "retry", f"attempt {self.perch_attempt}: {why}")
        self._perch_state = "retry"
        self._perched_at_s = None
        self._touch_t_s = None
        goal_z = self._touch_goal_z
        self._retrying_on_wall = cfg.retry_on_wall and self._ref_phase == "perch"
        if self._retrying_on_wall:
            step = self.step
            target = self._perch_height(step) if step is not None else None
            if target is not None:
                goal_z = target - cfg.wall_pivot_rise_m
            self._climb_goal_z = goal_z
            self._climb_done_s = None
            self._set_stages([*self._leave_wall_stages(cfg.wall_press_rad),
                              self._wall_climb_stage(goal_z)], t, events)
            return

        def back_off(s: RefSample, t0: float) -> Segment:
            goal = s.pos_m.copy()
            goal[0] -= cfg.retry_backoff_m
            if goal_z is not None:
                goal[2] = goal_z
            return Segment.to_pose(s, t0, goal, 0.0, max(cfg.retry_backoff_s, cfg.min_segment_s))

        self._set_stages([*self._leave_wall_stages(), _Stage("re-approach", "free", back_off)],
                         t, events)

    def _wall_climb_stage(self, goal_z: float | None) -> _Stage:
        """The on-wall retry's climb (``retry_on_wall``): in angle mode, pressing the wall at
        ``wall_press_rad``, from the height the settle left it at (the estimate's: the
        reference still has the old contact height) to ``goal_z``. The perch law tracks z;
        x is the wall's."""
        cfg = self.config

        def build(s: RefSample, t0: float) -> Segment:
            self._wall_stage = "wall-climb"
            tel = self._last_tel
            start = s
            if tel is not None and math.isfinite(float(tel.pos_m[2])):
                pos, vel, acc = s.pos_m.copy(), s.vel_mps.copy(), s.acc_mps2.copy()
                pos[2], vel[2], acc[2] = float(tel.pos_m[2]), 0.0, 0.0
                start = RefSample(pos, vel, acc, s.theta_rad, s.theta_rate_radps,
                                  s.theta_acc_radps2)
            goal = start.pos_m.copy()
            if goal_z is not None:
                goal[2] = goal_z
            T = self._move_s(abs(float(goal[2] - start.pos_m[2])), cfg.wall_climb_speed_mps)
            return Segment.to_pose(start, t0, goal, cfg.wall_press_rad, T)

        return _Stage("wall-climb", "perch", build)

    def _climbed(self, t: float, tel: Telemetry | None) -> bool:
        """The on-wall retry's climb is over: its reference has arrived and the height
        estimate is within ``wall_climb_tol_m`` of the goal, or that has not happened within
        ``wall_climb_wait_s`` (the pitch-up goes ahead: the attempt is judged anyway)."""
        cfg = self.config
        if self._climb_done_s is None:
            self._climb_done_s = t
        goal = self._climb_goal_z
        if goal is None or t - self._climb_done_s >= cfg.wall_climb_wait_s - 1e-9:
            return True
        return tel is not None and abs(float(tel.pos_m[2]) - goal) <= cfg.wall_climb_tol_m

    def _still_on_wall(self, tel: Telemetry | None) -> bool:
        """The horizontal front range within the level reach + ``wall_retouch_m``."""
        horizontal = _horizontal_range_m(tel)
        return horizontal is not None and \
            horizontal <= self.config.touch_reach_m + self.config.wall_retouch_m

    def _retouch(self, step: Step, t: float, tel: Telemetry | None,
                 events: list[MissionEvent]) -> None:
        """The on-wall retry has climbed, still on the wall: pitch up again from here."""
        self._reset_touch()
        self._perch_state = "pitch"
        r = tel.front_range_m if tel is not None else None
        self._emit(events, t, "touch", "still on the wall after the retry's climb"
                   + (f" (range {r:.3f} m)" if r is not None else ""))
        self._start_pitch_up(step, t, events)

    def _guard_met(self, g: Guard, tel: Telemetry | None) -> bool:
        """All set conditions must hold; a condition on missing telemetry does not hold."""
        r = tel.front_range_m if tel is not None else None
        checks: list[bool] = []
        if g.front_range_below_m is not None:
            checks.append(r is not None and r < g.front_range_below_m)
        if g.front_range_above_m is not None:
            checks.append(r is not None and r > g.front_range_above_m)
        z = None if tel is None else float(tel.pos_m[2])
        if self._ref_phase == "perch" and self._wall_stage and self.touch_z_m is not None:
            z = self.touch_z_m  # on the wall the estimate's z is off: the height at the touch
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

    def _complete_step(self, t: float, events: list[MissionEvent]) -> None:
        step = self.step
        assert step is not None
        self._emit(events, t, "complete", step.kind)
        if step.kind == "land":
            self._airborne = False
        self._start_step(self._step_i + 1, t, events)

    def _fail(self, t: float, why: str, events: list[MissionEvent]) -> str:
        step = self.step
        assert step is not None
        policy = step.on_failure if step.on_failure in ACTIONS else "abort"
        self._emit(events, t, "timeout", f"{why}; on_failure {policy}")
        if policy == "hold":
            self._mode = _HELD
            self._set_stages([self._hold_stage("held")], t, events)
        elif policy == "cut":
            self._segment = Segment.hold(self._current(t), t)
            self._stages.clear()
            self._activity = "cut"
            self._airborne = False
            self._finish(t, True, events)
        else:
            if policy == "abort":
                self._emit(events, t, "abort", "landing, then the mission fails")
            self._mode = _LANDING
            self._fail_after_landing = policy == "abort"
            if self._airborne:
                self._set_stages(self._landing_stages(None), t, events)
            else:
                self._segment = Segment.stop(self._current(t), t, self.config.min_segment_s)
                self._stages.clear()
        return policy

    def _finish(self, t: float, failed: bool, events: list[MissionEvent]) -> None:
        self._mode = _FINISHED
        self.done = True
        self.failed = failed
        if self._activity not in ("cut",):
            self._activity = "done"
        self._emit(events, t, "done", "failed" if failed else "ok")


def _horizontal_range_m(tel: Telemetry | None) -> float | None:
    """The front ranger's reading projected on the horizontal (r·cos θ), None without a
    valid one."""
    r = tel.front_range_m if tel is not None else None
    if r is None or not math.isfinite(r) or r <= 0.0:
        return None
    return r * math.cos(float(tel.rpy_rad[1]))  # type: ignore[union-attr]


def _guard_text(g: Guard) -> str:
    return ", ".join(f"{k}={getattr(g, k)}" for k in GUARD_KEYS if getattr(g, k) is not None)
