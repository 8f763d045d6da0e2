"""Perch phase: pitch up to θ_d, touch the wall, and hold there on thrust and friction.

Channels follow eqs (30)–(32): θ_p, z_p, x_p, each with the FL law and its optional ChNN.
What the RPYT link can actuate decides how each is used (docs/perch-physics.md, the perch):

- **θ_p**: the host sends a pitch *angle*; the onboard attitude loop makes the torque. The
  commanded pitch is a minimum-jerk ramp θ_pd(t) (:mod:`.ramp`) from the pitch at entry to θ_d.
  The eq. (30) law is still evaluated on the measured pitch and rate (its torque J_y·v_θ is
  what :mod:`controllers.attitude` applies in an onboard-style controller) and recorded.
- **z_p**: sets the collective thrust, U1 = m(u_z + g)/(cos φ cos θ) (eq. 31 with the roll
  factor), clipped in contact to the friction window T_min = mg/(cos θ + μ sin θ),
  T_max = min(cap, mg/(cos θ − μ sin θ)) (no upper bound when μ ≥ cot θ), with μ an *assumed*
  friction (``perch.mu``; :mod:`.window`). Adaptation is frozen while the thrust is clipped,
  so z adapts only inside the friction window.
- **x_p**: eq. (32) needs its own thrust u_xp = m·v_x/sin θ, but there is one collective thrust
  and z has it; in contact the wall governs x. The law is evaluated (x target at the contact
  stand-off from the front ranger when valid) and recorded; θ and x never adapt (a weight law
  fed by an error nothing acts on only winds up).

**Touch, then pitch, in rate mode** (``Reference.stage``; the executor decides the stages,
:class:`controllers.stages.Stage`):

- ``contact-pitch``, ``contact-hold`` and ``wall-leave``: the bumper tip is on the wall; the
  vehicle pivots about it. The firmware flies its RATE mode; one pivot law (:mod:`.pivot`,
  planned on the pivot model of :mod:`.model` for this vehicle's thrust-to-weight) gives the
  pitch-rate reference the firmware's rate PID tracks, the thrust and the couple for the swing
  up, the hold and the pitch back down, and the roll and yaw are steered so as not to fight the
  wall (:mod:`.contact`, :mod:`.wall_attitude`).
- ``wall-settle``: level beside the wall in angle mode, open loop in z, while the height
  estimate recovers from the wall (≈ 0.5 s).
- ``wall-climb``: a retry's climb along the wall in angle mode, z tracked, no window.

W is the weight the free flight carried (:meth:`PerchController.enter`). Roll is commanded
level and yaw held by the shared yaw law (followed on the wall). All angle-mode commands go
through the same output stage as free flight (rate limit, thrust cap), with the perch tilt
limit (58°, below the firmware's 60° tumble rule).

Modules: :mod:`.model` (the pivot model and the feasibility verdict), :mod:`.pivot` (the law
about the bumper), :mod:`.rate_loop` (the host's view of the firmware's rate PIDs),
:mod:`.contact` (the rate-mode stages), :mod:`.wall_attitude` (roll hold and yaw follow on the
wall), :mod:`.controller` (the phase's controller and its angle-mode law), :mod:`.ramp` (the
pitch ramp), :mod:`.window` (the friction window).
"""

from controllers.perch.controller import PerchController
from controllers.perch.ramp import MAX_TILT_DEG, RAMP_S, SMOOTH_STEP_RAD, PitchRamp
from controllers.perch.window import MIN_COS_TILT, WINDOW_MARGIN, friction_window

__all__ = [
    "MAX_TILT_DEG",
    "MIN_COS_TILT",
    "RAMP_S",
    "SMOOTH_STEP_RAD",
    "WINDOW_MARGIN",
    "PerchController",
    "PitchRamp",
    "friction_window",
]
