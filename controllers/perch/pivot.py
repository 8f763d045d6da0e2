"""The pivot law: the pitch-up about the bumper and the hold on the wall, in rate mode.

One law serves the rate-mode stages: the pitch-up (``contact-pitch``), the hold
(``contact-hold``) and the pitch back down to leave the wall (``wall-leave``);
docs/perch-physics.md, the pitch about the bumper, derives it. It is planned for the vehicle it
flies: :class:`PivotModel` of the weight the free flight carried (so the thrust-to-weight), the
inertia about the tip and the mixer's couple.

- **The pitch rate is the firmware's to make.** The host sends a pitch-*rate* reference and the
  firmware's 500 Hz rate PID turns it into a couple, with the gyro it reads directly: a closed
  loop that does not care whether the tip is stuck, sliding or off the wall, nor about the link's
  latency. The reference is a phase-plane law toward θ_d,

      q_ref(θ) = sqrt_controller(θ_d − θ; k_θ, α_b), bounded by ±q_max,

  linear (gain k_θ) near θ_d and √(2·α_b·|e|) beyond, i.e. a rate that can always be braked to
  zero at θ_d with the deceleration α_b. α_b is a fraction of what this vehicle can brake with
  at θ_d (:meth:`PivotModel.max_brake_radps2`, the thrust no lower than the tip's stick floor),
  so a light or strong vehicle pitches as fast as it can stop, and never past the tumble
  margin. The reference grows at most by α_up per second (the swing starts smoothly); it falls
  at once (braking is the plan).
- **The thrust and the couple make the moment about the tip** that the reference's
  acceleration needs: α_d = dq_ref/dt + k_q·(q_ref − q), M_d = W·lever(θ) + I_tip·α_d. The
  thrust takes M_d/a within the friction window's floor (the tip must not slide down:
  W/(cos θ + μ sin θ) with the assumed μ, plus a margin) and the cap; the couple the rest,
  (M_d − a·T)/k_τ within the mixer's headroom, added to the firmware's rate PID output as a
  feed-forward, the whole output kept within that headroom
  (:class:`~controllers.perch.rate_loop.PitchRateLoop`). Where the couple cannot make up
  what the floor's thrust adds, the thrust gives way: a slip costs height, going over the top
  costs the perch. Past the weight's
  peak lever (0.56 rad) the pivot is unstable on its own (the weight's moment falls as θ rises),
  and W·lever(θ) in M_d is what cancels that; a thrust held at a floor that rises with θ would
  undo it, which is why the couple, not a clipped thrust, takes what the window forbids. The
  rate PID's feedback corrects the rest, and its integrator the steady residual of a wrong W,
  a or h.
- **In the hold** the pitch comes in corrected by the accelerometer (:meth:`track_tilt`): still
  on the wall acc.z = cos φ·cos θ, and the onboard estimate reads low after the swing up.
"""

from __future__ import annotations

import math

from controllers.config import PerchConfig
from controllers.perch.model import (
    TIP_X_M,
    PivotModel,
    couple_limit,
    friction_window,
    pivot_model,
    tip_lever_m,
)
from controllers.perch.rate_loop import PitchRateLoop
from controllers.types import RateLoopState, VehicleModel

_cos = math.cos
_sin = math.sin
_sqrt = math.sqrt
_isfinite = math.isfinite

HOLD_INT_MAX_RADPS2 = 10.0
"""Bound of the hold's integral, rad/s²: a fifth of what a 40 g vehicle's couple can make."""
TILT_TAU_S = 0.3
"""Time constant of the pitch correction taken from the accelerometer while still in the hold,
s: the onboard estimate's pitch reads low after the swing up."""
TILT_STILL_RADPS = 0.15
"""The accelerometer's tilt is taken only below this pitch rate, rad/s: a pivoting airframe's
accelerometer sees more than gravity."""


def sqrt_controller(error: float, gain: float, accel: float) -> float:
    """The rate toward zero error that a deceleration ``accel`` can always stop: ``gain·e``
    within ``accel/gain²`` of zero, ``√(2·accel·(|e| − accel/(2·gain²)))`` beyond (continuous
    in value and slope)."""
    if accel <= 0.0:
        return gain * error
    linear = accel / (gain * gain)
    mag = abs(error)
    if mag <= linear:
        return gain * error
    rate = _sqrt(2.0 * accel * (mag - 0.5 * linear))
    return rate if error > 0.0 else -rate


class PivotLaw:
    """The rate reference and the thrust of the rate-mode perch stages."""

    __slots__ = ("_alpha_down", "_alpha_up", "_cfg", "model", "pitch_loop", "pivot",
                 "q_ref", "theta_d", "theta_int", "tilt_offset_rad")

    def __init__(self, vehicle: VehicleModel, config: PerchConfig) -> None:
        self.model = vehicle
        self._cfg = config
        """The perch's tuned parameters (the rate bound, the growth, the braking share, the
        gains, the stick margin, the assumed μ)."""
        self.pivot: PivotModel = pivot_model(vehicle, vehicle.hover_thrust_n)
        """The pivot model of the weight being carried (:meth:`plan`)."""
        self.theta_d = math.nan
        """The θ_d the braking was planned for, rad."""
        self._alpha_up = self._alpha_down = 0.0
        self.q_ref = 0.0
        """The pitch-rate reference of the last command, rad/s."""
        self.theta_int = 0.0
        """The hold's integral of the pitch error, as an angular acceleration, rad/s²."""
        self.tilt_offset_rad = 0.0
        """The true pitch less the estimate's, from the accelerometer in the hold, rad."""
        self.pitch_loop = PitchRateLoop()

    @property
    def brake_radps2(self) -> tuple[float, float]:
        """The planned braking decelerations α_b toward :attr:`theta_d`, rad/s²: of a swing up
        (from below θ_d) and of a swing down (from above)."""
        return self._alpha_up, self._alpha_down

    def plan(self, weight_n: float, theta_d: float, q_radps: float,
             loop: RateLoopState | None) -> None:
        """A new pitch-up or hold carrying ``weight_n`` toward ``theta_d``, starting at the
        pitch rate ``q_radps`` and the firmware's logged rate ``loop``: the pivot model of this
        weight, no tilt correction yet."""
        self.pivot = pivot_model(self.model, weight_n)
        self.q_ref = q_radps if _isfinite(q_radps) else 0.0
        self.tilt_offset_rad = 0.0
        self.theta_int = 0.0
        self.pitch_loop.sync(loop)
        self._aim(theta_d)

    def _aim(self, theta_d: float) -> None:
        """Plan the braking for ``theta_d``: a share of the strongest deceleration there. A
        swing up is braked by the thrust down to the tip's stick floor and the couple (at θ_d,
        the worst place: past it the floor only rises); a swing down (leaving the wall) by the
        cap and the couple."""
        self.theta_d = theta_d
        pivot = self.pivot
        share = self._cfg.brake_fraction
        self._alpha_up = share * pivot.max_brake_radps2(theta_d, self._floor_n(theta_d))
        self._alpha_down = share * max(0.0, pivot.max_accel_radps2(theta_d))

    def _floor_n(self, theta: float) -> float:
        """The least thrust that keeps the tip from sliding down at θ (assumed μ, margin)."""
        cfg = self._cfg
        t_min, _ = friction_window(self.pivot.weight_n, theta if theta > 0.0 else 0.0, cfg.mu)
        return t_min * (1.0 + cfg.stick_margin)

    def track_tilt(self, acc_z_g: float | None, roll: float, pitch: float, q_radps: float,
                   dt_s: float) -> None:
        """Follow the true pitch less the estimate's (:attr:`tilt_offset_rad`) from the
        accelerometer while still in the hold: at rest on the wall the non-gravity forces sum
        to m·g up, so acc.z = cos φ·cos θ (:data:`TILT_TAU_S`)."""
        if (acc_z_g is None or not _isfinite(acc_z_g) or not _isfinite(dt_s)
                or dt_s <= 0.0 or abs(q_radps) > TILT_STILL_RADPS):
            return
        c_roll = _cos(roll)
        if c_roll < 0.5:
            return
        cz = acc_z_g / c_roll
        cz = cz if cz > 0.0 else 0.0
        cz = cz if cz < 1.0 else 1.0  # min(1, max(0, cz))
        a = dt_s / TILT_TAU_S
        a = a if a < 1.0 else 1.0  # min(1, a)
        self.tilt_offset_rad += a * ((math.acos(cz) - pitch) - self.tilt_offset_rad)

    def command(self, theta: float, q_radps: float, theta_d: float, dt_s: float,
                hold: bool = False) -> tuple[int, float]:
        """(thrust command, pitch-rate command in deg/s) at pitch ``theta`` (rad, the hold's
        corrected one) and rate ``q_radps`` toward ``theta_d``: the reference
        (:attr:`q_ref`) tracked by the thrust and the couple; in the ``hold`` the pitch error's
        integral removes what a wrong W, a or h leave, and near θ_d a share of the couple's
        headroom presses the tip on the wall."""
        if theta_d != self.theta_d:
            self._aim(theta_d)  # a pose change
        pivot = self.pivot
        cfg = self._cfg
        err = theta_d - theta
        alpha = self._alpha_up if err > 0.0 else self._alpha_down  # braking toward θ_d
        want = sqrt_controller(err, cfg.hold_gain_per_s, alpha)
        q_max = cfg.pitch_rate_max_radps
        want = q_max if want > q_max else (-q_max if want < -q_max else want)
        prev = self.q_ref
        step = cfg.pitch_accel_radps2 * dt_s
        if want > prev + step and prev >= 0.0:
            want = prev + step  # the swing toward θ_d starts smoothly; braking is at once
        elif want < prev - step and prev <= 0.0:
            want = prev - step
        self.q_ref = want
        ff = (want - prev) / dt_s if dt_s > 0.0 else 0.0
        if hold and dt_s > 0.0:
            lim = HOLD_INT_MAX_RADPS2
            i = self.theta_int + cfg.hold_integral_per_s2 * err * dt_s
            self.theta_int = lim if i > lim else (-lim if i < -lim else i)
        accel = ff + cfg.rate_gain_per_s * (want - q_radps) + self.theta_int
        moment = pivot.weight_n * tip_lever_m(theta) + pivot.inertia_tip_kgm2 * accel
        k_tau = pivot.couple_per_unit
        model = self.model
        # press the tip on the wall with a share of the couple's headroom: the thrust's extra
        # moment about the tip is what that couple holds back, and its extra normal force is
        # friction margin against a wall more slippery than assumed
        press_nm = 0.0
        if hold:
            # only while holding: within the reference's linear region about θ_d, fading out
            # beyond it (a press while a swing is braked takes the braking's couple)
            edge = alpha / (cfg.hold_gain_per_s * cfg.hold_gain_per_s)
            near = 1.0 - abs(err) / edge if edge > 0.0 else 0.0
            if near > 0.0:
                press_nm = (near * cfg.press_share * k_tau
                            * couple_limit(model.thrust_cmd(moment / TIP_X_M)))
        cap = pivot.cap_n
        floor = self._floor_n(theta)
        floor = floor if floor < cap else cap
        t_n = (moment + press_nm) / TIP_X_M
        t_n = t_n if t_n > floor else floor
        t_n = t_n if t_n < cap else cap  # min(cap, max(floor, t))
        thrust = model.thrust_cmd(t_n)
        u = (moment - TIP_X_M * model.u1_from_cmd(thrust)) / k_tau
        u_max = couple_limit(thrust)
        if u < -u_max:
            # the floor's thrust turns the nose on toward the wall more than the couple can
            # hold back (past the weight's peak lever the floor rises with θ, the weight's
            # moment falls): the moment wins over the floor, since a slip costs height and
            # going over the top costs the perch
            thrust = model.thrust_cmd((moment + u_max * k_tau) / TIP_X_M)
            u_max = couple_limit(thrust)
            u = (moment - TIP_X_M * model.u1_from_cmd(thrust)) / k_tau
        u = u_max if u > u_max else (-u_max if u < -u_max else u)
        q_dps = math.degrees(q_radps)
        return thrust, q_dps + self.pitch_loop.error_dps(math.degrees(want), q_dps, u, u_max,
                                                         dt_s, cfg.rate_loop_share)
