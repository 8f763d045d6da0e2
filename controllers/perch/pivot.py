"""The pivot law: thrust and rate-loop couple for the pitch about the bumper tip on the wall.

One law serves both rate-mode stages, the pitch-up (``contact-pitch``) and the hold
(``contact-hold``); see docs/perch-physics.md, the moment about the bumper. With the tip stuck
at body (a, 0, h), the moment about it is

    M = a·T − W·(a cos θ + h sin θ) + k_τ·u

(the thrust acts along body z through the CoM, a lever a; the weight's lever is the CoM's
horizontal offset; k_τ·u is the mixer's pitch couple for a rate-loop output u). The weight's
lever peaks at θ = atan(h/a) ≈ 0.56 rad, where even the thrust cap with the mixer's headroom
only just balances it at 40 g: the pitch-up must carry momentum through there, and past it the
same cap would overshoot. So one PD on θ, with the weight's moment as feed-forward, asks for a
moment; the thrust makes what it can between a floor and the cap, and the rate loop's couple
the rest, within the mixer's headroom.
"""

from __future__ import annotations

import math

from controllers.perch.rate_loop import couple_limit
from controllers.types import VehicleModel

_cos = math.cos
_sin = math.sin
_isfinite = math.isfinite

TIP_X_M = 0.0559
"""Body x of the wall-touching bumper tips (ahead of the CoM), m."""
TIP_Z_M = 0.035
"""Body z of the bumper tips (above the CoM), m."""
CONTACT_WN = 6.0
"""Natural frequency of the pivot's PD on θ, rad/s."""
CONTACT_ZETA = 0.9
"""Damping ratio of the pivot's PD."""
CONTACT_KI = 100.0
"""Integral gain on the hold's pitch error, rad/s² per rad·s: the PD alone leaves a steady
error from the model's W, a and h."""
CONTACT_KI_MAX = 15.0
"""Bound of the integral's angular acceleration, rad/s²."""
CONTACT_KI_BAND_RAD = 0.15
"""The integral runs only this close to θ_d, rad (not in the swing up)."""
CONTACT_MU = 0.6
"""Assumed sliding friction for the thrust floor W/(cos θ + μ sin θ) that keeps the tip from
sliding down while the thrust brakes an overshoot."""
FLOOR_FROM_RAD = 0.5
"""The thrust floor applies above this pitch, rad: below it the pitch-up wants the cap anyway,
and a slip there costs height, not the perch."""

BRAKE_RADPS2 = 8.0
"""Deceleration of the braking curve √(2·a·(θ_d − θ)) that bounds the pitch rate toward θ_d,
rad/s². The PD alone brakes too late: the motors' spin-down lag eats part of it, and past
≈ 1.15 rad the tip's stick floor leaves no thrust to brake with (over the top)."""
BRAKE_DEAD_RADPS = 0.1
"""The braking curve acts on rates this far above it, rad/s, and reaches its full deceleration
over as much again: the hold's small swings about θ_d are the PD's alone."""
BRAKE_LEAD_S = 0.06
"""The braking curve is taken this far ahead of the measured pitch (θ + q·lead), s: the
estimate and the motors lag a fast swing."""
BRAKE_FROM_RAD = 0.6
"""The braking curve applies above this pitch, rad: past the weight's peak lever at 0.56 rad,
where the swing needs all its energy."""

PUMP_BELOW_RAD = 0.75
"""Below this pitch, while the pitch falls back (rate < −:data:`PUMP_RATE_RADPS`), the thrust
drops to :data:`PUMP_THRUST_K` × the weight (at least the tip's stick floor): the next swing
up at the cap then has a·ΔT·Δθ more energy (a swing pumped) to carry it over the weight's peak
lever, which the cap alone only just balances."""
PUMP_RATE_RADPS = 0.1
"""Fall-back pitch rate that starts pumping, rad/s."""
PUMP_THRUST_K = 1.0
"""Pumping thrust as a fraction of the weight: less loses height on every pumped swing."""

TILT_TAU_S = 0.3
"""Time constant of the pitch correction taken from the accelerometer while still in the hold,
s. The onboard estimate's pitch reads low after the swing up, and a hold at 1 rad by it sits
past the firmware's 60° tumble rule, which cuts the motors on the wall."""
TILT_STILL_RADPS = 0.15
"""The accelerometer's tilt is taken only below this pitch rate, rad/s: a pivoting airframe's
accelerometer sees more than gravity."""


def braking_radps2(theta: float, err: float, q_radps: float) -> float:
    """The deceleration (rad/s², ≥ 0) the braking curve adds to the PD's demand.

    Above :data:`BRAKE_FROM_RAD`, a pitch rate ``q_radps`` above √(2·a·(θ_d − θ)) taken
    :data:`BRAKE_LEAD_S` ahead (``err`` = θ − θ_d), less a dead band, gets up to
    :data:`BRAKE_RADPS2` plus the PD's damping on the excess, continuously in q and θ.
    """
    if not theta > BRAKE_FROM_RAD:
        return 0.0
    a_b = BRAKE_RADPS2
    err_ahead = err + q_radps * BRAKE_LEAD_S
    q_max = math.sqrt(2.0 * a_b * -err_ahead) if err_ahead < 0.0 else 0.0
    excess = q_radps - q_max - BRAKE_DEAD_RADPS
    if not excess > 0.0:
        return 0.0
    ramp = excess / BRAKE_DEAD_RADPS
    ramp = ramp if ramp < 1.0 else 1.0  # min(1, ramp)
    return a_b * ramp + 2.0 * CONTACT_ZETA * CONTACT_WN * excess


class PivotLaw:
    """The moment law with its hold integral and the accelerometer's pitch correction."""

    __slots__ = ("cap_n", "couple_per_unit", "model", "theta_int", "tilt_offset_rad",
                 "u_max_at_cap")

    def __init__(self, model: VehicleModel) -> None:
        self.model = model
        self.couple_per_unit = (
            2.0 * model.thrust_max_per_motor_n * model.arm_m / math.sqrt(2.0) / 65535.0
        )
        """Pitch couple (N m) per unit of the firmware's pitch output: its legacy mixer adds
        ±u/2 to each motor's 16-bit command, 4 motors at the per-axis lever arm/√2."""
        self.cap_n = model.u1_from_cmd(model.thrust_cap_cmd)
        """The collective thrust of the RPYT cap, N."""
        self.u_max_at_cap = couple_limit(model.thrust_cap_cmd)
        """The largest rate-loop output the mixer's headroom allows at the cap."""
        self.theta_int = 0.0
        """The integral of the pitch error in the hold, rad/s²."""
        self.tilt_offset_rad = 0.0
        """The true pitch less the estimate's, from the accelerometer in the hold, rad."""

    def reset(self) -> None:
        self.theta_int = 0.0
        self.tilt_offset_rad = 0.0

    def track_tilt(self, acc_z_g: float | None, roll: float, pitch: float, q_radps: float,
                   dt_s: float) -> None:
        """Follow the true pitch less the estimate's (:attr:`tilt_offset_rad`) from the
        accelerometer while still in the hold: at rest on the wall the non-gravity forces sum
        to m·g up, so acc.z = cos φ·cos θ, and the firmware's tumble rule cuts the motors
        when acc.z stays below 0.5 g for 1 s. The onboard estimate's pitch is what the hold
        targets, and it reads low after the swing up (:data:`TILT_TAU_S`)."""
        if (acc_z_g is None or not _isfinite(acc_z_g) or not _isfinite(dt_s)
                or dt_s <= 0.0 or abs(q_radps) > TILT_STILL_RADPS):
            return
        c_roll = _cos(roll)
        if c_roll < 0.5:
            return
        cz = acc_z_g / c_roll
        cz = cz if cz > 0.0 else 0.0
        cz = cz if cz < 1.0 else 1.0  # min(1, max(0, cz))
        theta_acc = math.acos(cz)
        a = dt_s / TILT_TAU_S
        a = a if a < 1.0 else 1.0  # min(1, a)
        self.tilt_offset_rad += a * ((theta_acc - pitch) - self.tilt_offset_rad)

    def command(self, theta: float, q_radps: float, theta_d: float, weight_n: float,
                hold_dt_s: float = 0.0) -> tuple[int, float]:
        """(thrust command, rate-loop torque target in firmware units) for pitch ``theta``
        and rate ``q_radps`` toward ``theta_d``, carrying ``weight_n``.

        Above :data:`FLOOR_FROM_RAD` the thrust stays above W/(cos θ + μ sin θ), the least
        that keeps the tip from sliding down; the couple never lowers the collective. Far below
        θ_d the demand saturates into the cap plus the largest couple (the fastest pitch-up);
        near θ_d the thrust falls to brake, which is where the hold's strength lies.

        In the hold (``hold_dt_s`` > 0) an integral of the pitch error, within
        :data:`CONTACT_KI_MAX` and only within :data:`CONTACT_KI_BAND_RAD` of θ_d, removes the
        steady error that a wrong W, a or h leaves (a hold that settles above 1 rad sits past
        the tumble rule). Past :data:`BRAKE_FROM_RAD` the braking curve bounds the rate toward
        θ_d (:func:`braking_radps2`); in the hold ``theta`` comes in corrected by the
        accelerometer's tilt (:meth:`track_tilt`).
        """
        model = self.model
        w = weight_n
        a, h = TIP_X_M, TIP_Z_M
        c, s = _cos(theta), _sin(theta)
        m_eff = w / model.g_mps2
        inertia = model.inertia_kgm2[1] + m_eff * (a * a + h * h)
        wn, zeta = CONTACT_WN, CONTACT_ZETA
        err = theta - theta_d
        if hold_dt_s > 0.0 and abs(err) < CONTACT_KI_BAND_RAD:
            lim = CONTACT_KI_MAX
            i = self.theta_int - CONTACT_KI * err * hold_dt_s
            i = i if i > -lim else -lim
            self.theta_int = i if i < lim else lim  # min(lim, max(−lim, i))
        acc_d = -wn * wn * err - 2.0 * zeta * wn * q_radps + self.theta_int
        acc_d -= braking_radps2(theta, err, q_radps)
        m_d = w * (a * c + h * s) + inertia * acc_d
        cap_n = self.cap_n
        # the least thrust that keeps the tip from sliding down: W/(cos θ + μ sin θ)
        den = c + CONTACT_MU * s
        if den > 0.0:
            stick_n = w / den
            stick_n = stick_n if stick_n < cap_n else cap_n  # min(cap, W/den)
        else:
            stick_n = cap_n
        t_floor = stick_n if theta > FLOOR_FROM_RAD else 0.0
        k_tau = self.couple_per_unit
        # the couple first takes the PD's share (it turns the vehicle whether or not the tip
        # is on the wall: after a bounce only the couple does), the thrust the rest
        u_max = self.u_max_at_cap
        u = inertia * acc_d / k_tau
        u = u_max if u > u_max else (-u_max if u < -u_max else u)
        t_n = (m_d - k_tau * u) / a
        t_n = t_n if t_n > t_floor else t_floor
        t_n = t_n if t_n < cap_n else cap_n  # min(cap, max(floor, t))
        if theta < PUMP_BELOW_RAD and q_radps < -PUMP_RATE_RADPS:
            pump = PUMP_THRUST_K * w
            pump = stick_n if stick_n > pump else pump
            t_n = pump if pump < t_n else t_n  # min(t, max(k·W, stick))
        thrust = model.thrust_cmd(t_n)
        t_n = model.u1_from_cmd(thrust)
        u_max = couple_limit(thrust)
        u = (m_d - a * t_n) / k_tau
        u = u_max if u > u_max else (-u_max if u < -u_max else u)
        return thrust, u
