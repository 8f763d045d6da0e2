"""Perch phase: pitch up to θ_d, touch the wall, and hold there on thrust and friction.

Channels follow eqs (30)–(32): θ_p, z_p, x_p, each with the FL law and its optional ChNN.
What the RPYT link can actuate decides how each is used:

- **θ_p**: the host sends a pitch *angle*; the onboard attitude loop makes the torque. The
  commanded pitch is a smooth ramp θ_pd(t) (minimum-jerk or cosine, configurable time; physics
  doc §4.4: 0.3–0.5 s) from the pitch at entry to θ_d. The eq. (30) law is still evaluated on
  the measured pitch and rate (its torque J_y·v_θ is what :mod:`controllers.attitude` applies
  in an onboard-style controller) and recorded.
- **z_p**: sets the collective thrust, U1 = m(u_z + g)/(cos φ cos θ) (eq. 31 with the roll
  factor of §5.5), clipped in contact to the friction window of §4.2,
  T_min = mg/(cos θ + μ sin θ), T_max = min(cap, mg/(cos θ − μ sin θ)) (no upper bound when
  μ ≥ cot θ), with μ an *assumed* friction. Adaptation is frozen while the thrust is clipped
  (§5.4: "keep adaptation on z only inside the friction window").
- **x_p**: eq. (32) needs its own thrust u_xp = m·v_x/sin θ, but there is one collective thrust
  and z has it; in contact the wall governs x. The law is evaluated (x target at the contact
  stand-off, x_wall − 0.047 m, from the front ranger when valid) and recorded; its adaptation
  is frozen in contact, and out of contact unless ``perch.adapt_unactuated`` (a weight law fed
  by an error nothing acts on only winds up).

**Touch, then pitch, in rate mode** (``Reference.stage``; the executor decides the stages):

- ``contact-pitch``: the bumper tip is on the wall, level. The vehicle pivots about the tip;
  in angle mode the wall's moment eats the int16-saturated rate loop (≈ 0.004 N m) and the
  pitch stalls at ≈ 0.18 rad. So the command is a *rate-mode* one (``Command.rate_mode``)
  that makes the firmware's pitch-rate PID output a chosen torque U: the host keeps a copy
  Î of the firmware's rate integrator and commands q_cmd = gyro_y + e with
  e = clip((U − ki·Î)/kp, ±rate_error_max_dps), Î += e·dt (clamped ±ilimit), kp/ki/ilimit
  the firmware defaults. U = min(rate_torque_max, 2·(65535 − thrust) − margin), so the mixer
  never lowers the collective. Thrust = min(cap, k·W/cos θ): k = ``rate_k_early`` (< 1, the
  tip slips down a little and the kinetic friction's moment is nose-up, which beats the wall's
  resistance) while θ < ``rate_theta_early_rad``, ``rate_k`` (the cap, in effect) after:
  pivoting from level to 1 rad lifts the CoM ≈ 6 cm. Roll rate 0; the yaw rate moves the
  firmware's yaw setpoint onto the measured yaw (``contact_yaw_follow_per_s``: the wall's
  friction holds the yaw, and a setpoint held against it winds the yaw loop up).
- ``contact-hold``: rate mode, roll rate 0 and the same yaw, thrust ``hold_thrust`` (friction
  carries the rest). ``hold_law: rate`` (default): pitch rate = clip(hold_k·(θ_d − θ),
  ±hold_rate_max_dps), which the firmware's rate PID turns into a PID on θ (its integral
  gives a slow, ≈ 1.4 s, lightly damped oscillation that settles within ≈ 0.05 rad in a few
  seconds). ``hold_law: torque`` (experimental): the same torque targeting as the pitch-up
  with U = clip(hold_torque_kp·(θ_d − θ)° − hold_torque_kd·q°/s), a PD without integral.
- ``wall-leave``: angle mode again, pitching back to level on the wall with thrust
  ``leave_thrust_k``·W/cos θ (open loop in z: the height estimate is off by decimetres while
  the down ranger looks at the wall).
- ``wall-settle``: level beside the wall, still open loop in z (``settle_thrust_k``·W), while
  the height estimate recovers from the wall (≈ 0.5 s).

W is the weight the free flight carried (:meth:`enter`). The height estimate is never used in
these stages.

Roll is commanded level and yaw held by the shared yaw law. All commands go through the same
output stage as free flight (rate limit, thrust cap), with the perch tilt limit (58°, below the
firmware's 60° tumble rule).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from controllers.base import (
    FLAG_CONTACT_FREEZE,
    FLAG_COS_FLOOR,
    FLAG_NONFINITE,
    FLAG_PERCH_INFEASIBLE,
    FLAG_PERCH_WINDOW,
    OutputStage,
    inputs_finite,
    internals_record,
    wrap_pi,
)
from controllers.config import ControllerConfig, as_config
from controllers.feedback_linearization import ChannelLaw
from controllers.types import Command, RateLoopState, Reference, VehicleModel, VehicleState

FLAG_RATE_MODE = "rate_mode"
"""The command is a rate-mode one (``Command.rate_mode``): roll/pitch are body rates."""

_cos = math.cos
_sin = math.sin
_isfinite = math.isfinite


def friction_window(
    mass_kg: float, g_mps2: float, theta_rad: float, mu: float
) -> tuple[float, float]:
    """Thrust range [T_min, T_max] (N) that keeps a thrust-pressed perch stuck (doc §4.2).

    With the wall normal along x and the thrust tilted θ toward it, N = T sin θ and the needed
    friction is mg − T cos θ; stick requires |mg − T cos θ| ≤ μ·T sin θ. T_max is inf when
    μ sin θ ≥ cos θ (pressing harder can never make it slide up).
    """
    c = _cos(theta_rad)
    s = _sin(abs(theta_rad))
    w = mass_kg * g_mps2
    lo_den = c + mu * s
    t_min = w / lo_den if lo_den > 0.0 else math.inf
    hi_den = c - mu * s
    t_max = w / hi_den if hi_den > 0.0 else math.inf
    return t_min, t_max


class PitchRamp:
    """θ_d(t) from θ0 to θ1 in T seconds, with its first two derivatives (feed-forward).

    Minimum-jerk 10τ³ − 15τ⁴ + 6τ⁵ has zero velocity and acceleration at both ends, so the
    attitude loop is not kicked; the cosine ½(1 − cos πτ) is zero-velocity only.
    """

    __slots__ = ("active", "duration_s", "shape_minjerk", "t0_s", "theta0", "theta1")

    def __init__(self, duration_s: float = 0.4, shape: str = "minjerk") -> None:
        if shape not in ("minjerk", "cosine"):
            raise ValueError("shape must be minjerk or cosine")
        if not duration_s > 0.0:
            raise ValueError("duration_s must be > 0")
        self.duration_s = duration_s
        self.shape_minjerk = shape == "minjerk"
        self.active = False
        self.t0_s = 0.0
        self.theta0 = 0.0
        self.theta1 = 0.0

    def start(self, t_s: float, theta0_rad: float, theta1_rad: float) -> None:
        self.active = True
        self.t0_s = t_s
        self.theta0 = theta0_rad
        self.theta1 = theta1_rad

    def track(
        self, t_s: float, target_rad: float, start_rad: float, limit_rad: float
    ) -> tuple[float, float, float]:
        """Sample the ramp toward ``target_rad`` (clipped to ±limit), starting a new ramp from
        ``start_rad`` if idle, or from where it is if the target jumped (pose change, case 2).

        A target that moves smoothly (a mission reference that ramps θ_d itself, less than
        ``SMOOTH_STEP_RAD`` per update) is followed: the ramp's end moves with it, so once the
        ramp has run its course the output is the target itself, never a restart that stalls.
        """
        target = limit_rad if target_rad > limit_rad else max(-limit_rad, target_rad)
        if not self.active:
            if abs(target - start_rad) <= SMOOTH_STEP_RAD:
                # the target starts where the pitch is: a reference that ramps θ_d itself is
                # followed from the first tick (a ramp of our own on top of it would add
                # ``duration_s`` of lag, too slow for a free-air pitch-up next to the wall)
                self.start(t_s - self.duration_s, target, target)
            else:
                self.start(t_s, start_rad, target)
        elif abs(target - self.theta1) > SMOOTH_STEP_RAD:
            self.start(t_s, self.sample(t_s)[0], target)
        else:
            self.theta1 = target
        th, th_dot, th_ddot = self.sample(t_s)
        if th > limit_rad or th < -limit_rad:  # a ramp started beyond the limit (tilted entry)
            return (limit_rad if th > 0.0 else -limit_rad), 0.0, 0.0
        return th, th_dot, th_ddot

    def sample(self, t_s: float) -> tuple[float, float, float]:
        """(θ_d, θ̇_d, θ̈_d) at t (rad, rad/s, rad/s²)."""
        T = self.duration_s
        tau = (t_s - self.t0_s) / T
        d = self.theta1 - self.theta0
        if tau >= 1.0:
            return self.theta1, 0.0, 0.0
        if tau <= 0.0:
            return self.theta0, 0.0, 0.0
        if self.shape_minjerk:
            t2 = tau * tau
            t3 = t2 * tau
            pos = 10.0 * t3 - 15.0 * t3 * tau + 6.0 * t3 * t2
            vel = (30.0 * t2 - 60.0 * t3 + 30.0 * t3 * tau) / T
            acc = (60.0 * tau - 180.0 * t2 + 120.0 * t3) / (T * T)
        else:
            a = math.pi * tau
            pos = 0.5 * (1.0 - _cos(a))
            vel = 0.5 * math.pi * _sin(a) / T
            acc = 0.5 * math.pi * math.pi * _cos(a) / (T * T)
        return self.theta0 + d * pos, d * vel, d * acc


ON_WALL_ANGLE_STAGES = ("wall-leave", "wall-settle", "wall-climb")
"""The angle-mode stages on the wall (the rate-mode ones are contact-pitch, contact-hold)."""

SMOOTH_STEP_RAD = 0.08
"""Largest change of the θ target per update that counts as a smooth reference, not a jump:
a 1 rad minimum-jerk ramp over 0.4 s moves at most 0.047 rad per 10 ms tick."""


class PerchController:
    """Perch-phase controller, eqs (30)–(32); see the module docstring for what is actuated."""

    def __init__(
        self,
        config: ControllerConfig | Mapping[str, Any] | None = None,
        model: VehicleModel | None = None,
        adaptive: bool = True,
        stage: OutputStage | None = None,
    ) -> None:
        cfg = as_config(config)
        self.config = cfg
        pc = cfg.perch
        self.perch = pc
        self.model = model or VehicleModel()
        self.adaptive = adaptive
        self.name = "chnn" if adaptive else "fl"
        self.stage = stage or OutputStage(self.model, cfg.limits, cfg.yaw)
        self.theta = ChannelLaw("theta", pc.channels["theta"], adaptive)
        self.z = ChannelLaw("z", pc.channels["z"], adaptive)
        self.x = ChannelLaw("x", pc.channels["x"], adaptive)
        self.ramp = PitchRamp(pc.ramp_s, pc.ramp_shape)
        m = self.model.mass_kg
        jx, jy, jz = self.model.inertia_kgm2
        self._m = m
        self._g = self.model.g_mps2
        self._kx_m = self.model.drag_nspm[0] / m
        self._kz_m = self.model.drag_nspm[2] / m
        self._gyro_y = (jz - jx) / jy
        self._couple_per_unit = (
            2.0 * self.model.thrust_max_per_motor_n * self.model.arm_m / math.sqrt(2.0) / 65535.0
        )
        """Pitch couple (N m) per unit of the firmware's pitch output: its legacy mixer adds
        ±u/2 to each motor's 16-bit command, 4 motors at the per-axis lever arm/√2."""
        self._max_tilt = math.radians(pc.max_tilt_deg)
        self.reset_channels()

    def reset_channels(self) -> None:
        self.theta.reset()
        self.z.reset()
        self.x.reset()
        self.ramp.active = False
        self.u1_n = self.model.hover_thrust_n
        self.phi_d_rad = 0.0
        self.theta_d_rad = 0.0
        self.torque_y_nm = 0.0
        self.u_xp_n = 0.0
        self.window_n = (0.0, math.inf)
        self._w_n = self.model.hover_thrust_n
        self._rate_active = False
        self.i_hat = 0.0
        """Host copy of the firmware's pitch-rate integrator (contact-pitch), deg."""
        self.i_roll_hat = 0.0
        """What is left of the firmware's roll-rate integral from before the rate-mode
        stages (:meth:`_roll_unwind`), deg."""
        self.theta_int = 0.0
        """The moment law's integral of the pitch error in the hold, rad/s²."""
        self.rate_torque = 0.0
        """The pitch-rate PID output targeted (firmware torque units), 0 outside contact-pitch."""
        self.yaw_fw_rad = 0.0
        """Host copy of the firmware's yaw setpoint in the stages on the wall, rad."""
        self._yaw_following = False
        """The last tick was on the wall (its yaw followed): ``yaw_fw_rad`` is current."""
        self.roll_entry_rad = 0.0
        """The roll at the rate-mode stages' entry: what the roll hold keeps, rad."""
        self.tilt_offset_rad = 0.0
        """The true pitch less the estimate's, from the accelerometer in the hold, rad."""

    def reset(self) -> None:
        self.reset_channels()
        self.stage.reset()

    def enter(self, carried_weight_n: float | None = None) -> None:
        """Forget the ramp: the next tick starts a new pitch-up from where the vehicle is,
        and take the weight the free-flight law was holding as this phase's weight
        (``carried_weight_n``, e.g. a filtered one, if given; else the last command's)."""
        self.ramp.active = False
        self._rate_active = False
        w = self._carried_weight_n()
        if carried_weight_n is not None and _isfinite(carried_weight_n):
            st = self.stage
            w = min(max(carried_weight_n, self._m * self._g), 0.98 * st.u1_max)
        self._w_n = w

    @property
    def weight_n(self) -> float:
        """The weight this phase carries (N): what :meth:`enter` took."""
        return self._w_n

    def _carried_weight_n(self) -> float:
        """The weight the vehicle really has, as the free-flight thrust just before the
        perch carried it: U1·cos φ·cos θ of the last command (the free law had adapted, or
        its PD had settled, to the true mass, 40 g against the 32 g model on the fake).
        Bounded to [m·g, 0.98·cap]; m·g if nothing was commanded yet. The perch's own z
        channel starts with no weights, so without this it would begin 25 % light and
        slide down the wall during the pitch-up."""
        st = self.stage
        w_nom = self._m * self._g
        if st.last_phi is None or st.last_theta is None or not _isfinite(st.last_u1):
            return w_nom
        w = st.last_u1 * _cos(st.last_phi) * _cos(st.last_theta)
        return min(max(w, w_nom), 0.98 * st.u1_max)

    def update(self, state: VehicleState, reference: Reference, dt_s: float) -> Command:
        stage = self.stage
        pc = self.perch
        if reference.stage in ("contact-pitch", "contact-hold"):
            return self._rate_mode(state, reference, dt_s)
        self._rate_active = False
        self.rate_torque = 0.0  # angle mode: the firmware's attitude loop makes the torque
        if not inputs_finite(state, reference, dt_s):
            return self._safe(dt_s)
        p = state.pos_m.tolist()
        v = state.vel_mps.tolist()
        rp = reference.pos_m.tolist()
        rv = reference.vel_mps.tolist()
        ra = reference.acc_mps2.tolist()
        roll, pitch, yaw = state.rpy_rad.tolist()
        rate_p, rate_q, rate_r = state.rates_radps.tolist()
        t = state.t_s
        if stage.last_phi is None:
            stage.prime(roll, pitch)

        # θ_p: ramp to the target; restart whenever the target moves (pose change, case 2)
        start = stage.last_theta if stage.last_theta is not None else pitch
        th_d, th_d_dot, th_d_ddot = self.ramp.track(t, reference.theta_d_rad, start,
                                                    self._max_tilt)
        cphi = _cos(roll)
        sphi = _sin(roll)
        pitch_rate = rate_q * cphi - rate_r * sphi
        gyro = self._gyro_y * rate_p * rate_r
        v_theta = self.theta.control(th_d - pitch, th_d_dot - pitch_rate, th_d_ddot, gyro)
        self.torque_y_nm = self.model.inertia_kgm2[1] * v_theta

        # z_p: collective thrust, in the friction window while in contact
        flags: list[str] = []
        uz = self.z.control(rp[2] - p[2], rv[2] - v[2], ra[2], -self._kz_m * v[2])
        ctheta = _cos(pitch)
        cc = cphi * ctheta
        if cc < pc.min_cos_tilt:
            cc = pc.min_cos_tilt
            flags.append(FLAG_COS_FLOOR)
        lo, hi = stage.u1_min, stage.u1_max
        contact = bool(state.contact)
        use_window = reference.stage != "wall-climb" and (
            pc.friction_window == "always" or (pc.friction_window == "contact" and contact))
        # (a retry's climb along the wall presses it at a few degrees: the thrust carries
        # the weight there, and the window's floor, meant for 1 rad, would climb on its own)
        m_eff = self._w_n / self._g
        if use_window:
            # In contact the z law's vertical force m(u_z + g) is shared by the thrust
            # (T cos θ) and the wall's friction (up to μ·N = μ T sin θ): the least thrust
            # that delivers it is m(u_z + g)/(cos φ (cos θ + μ sin θ)), the window's T_min
            # at u_z = 0, so the perch holds z below the RPYT cap (m(u_z + g)/cos θ would ask
            # 1.85 mg at 1 rad). Friction acts at the bumper, ahead of the CoM, as a nose-up
            # moment; below ``share_from_rad`` (where the normal force's moment is nose-up
            # too, the tip being above the CoM) the thrust carries the weight alone, as far
            # as the cap allows, so the pitch-up is not fought by the wall, and the share
            # blends in smoothly up to ``share_full_rad``.
            th_w = max(0.0, pitch)
            a, b = pc.share_from_rad, pc.share_full_rad
            k = 0.0 if th_w <= a else (1.0 if th_w >= b else (th_w - a) / (b - a))
            k = k * k * (3.0 - 2.0 * k)
            den = cphi * (_cos(th_w) + k * pc.mu * _sin(th_w))
            if den < pc.min_cos_tilt:
                den = pc.min_cos_tilt
                flags.append(FLAG_COS_FLOOR)
            u1 = m_eff * (uz + self._g) / den
            t_min, t_max = friction_window(m_eff, self._g, th_w, pc.mu)
            lo = max(lo, t_min * (1.0 + pc.window_margin))
            flags.append(FLAG_PERCH_WINDOW)
            if lo > hi:
                lo = hi  # not enough friction assumed: press as hard as allowed
                flags.append(FLAG_PERCH_INFEASIBLE)
            t_hi = t_max * (1.0 - pc.window_margin)
            if t_hi > lo:
                # the slide-up bound only where it is above the slide-down one: nearly level
                # (touching, before the pitch-up) the two meet at the weight, and clamping
                # there would leave no thrust to hold z
                hi = min(hi, t_hi)
            self.window_n = (t_min, t_max)
        else:
            u1 = m_eff * (uz + self._g) / cc
            self.window_n = (0.0, math.inf)
            if pc.pitch_up_full_thrust and self.ramp.theta1 - pitch > pc.pitch_up_lead_rad \
                    and self.ramp.theta1 > 2.0 * pc.pitch_up_lead_rad:
                # free-air pitch-up toward the wall: past θ ≈ 0.47 rad the cap cannot hold z
                # any more, and the wall's friction turns a falling touch into a nose-up kick
                # (the bumper is ahead of the CoM); the cap climbs while θ is small and meets
                # the wall with the bumper barely moving along it. The z estimate is also
                # unreliable while pitching fast, so the z law is not trusted here.
                u1 = hi

        if reference.stage in ("wall-leave", "wall-settle"):
            # pitching back on the wall, then level beside it: the height estimate is off
            # (the down ranger sees the wall, then its filter takes ≈ 0.5 s to come back), so
            # the thrust carries the weight open loop, within the envelope; settling, a
            # little more, to arrest the sink that pivoting back about the tip left
            k = pc.leave_thrust_k if reference.stage == "wall-leave" else pc.settle_thrust_k
            u1 = k * m_eff * self._g / max(cc, pc.min_cos_tilt)
            lo, hi = stage.u1_min, stage.u1_max

        # x_p: recorded; the wall governs x
        x_target = rp[0]
        r = state.front_range_m
        if pc.use_front_range and r is not None and _isfinite(r) and r > 0.0:
            x_wall = p[0] + r * ctheta * _cos(yaw)
            x_target = min(x_target, x_wall - pc.contact_standoff_m)
        ux = self.x.control(x_target - p[0], rv[0] - v[0], ra[0], -self._kx_m * v[0])
        st = _sin(pitch)
        self.u_xp_n = self._m * ux / st if abs(st) > 0.05 else 0.0

        if reference.stage in ON_WALL_ANGLE_STAGES:
            # on the wall in angle mode too: its friction holds the yaw, and a yaw law
            # would run the firmware's yaw setpoint away from it (seen on the fake: 8° in
            # 4 s of a retry's climb, the yaw integrator at its limit, a back motor
            # saturated and the vehicle sliding down the wall at full thrust)
            if not self._yaw_following:
                self._sync_yaw(state.rate_loop, yaw)
            yaw_rate = self._yaw_follow(yaw, dt_s)
            self._yaw_following = True
        else:
            yaw_rate = stage.yaw_rate(yaw, reference, flags)
            self._yaw_following = False
        if contact:
            flags.append(FLAG_CONTACT_FREEZE)
        cmd = stage.emit(0.0, th_d, yaw_rate, u1, dt_s, flags, lo, hi, hold=True)

        unactuated_frozen = not pc.adapt_unactuated
        self.theta.adapt(dt_s, freeze=unactuated_frozen, saturated=stage.rate_limited)
        self.z.adapt(dt_s, saturated=stage.thrust_saturated)
        self.x.adapt(dt_s, freeze=contact or unactuated_frozen)
        self.u1_n = stage.last_u1
        self.phi_d_rad = stage.last_phi
        self.theta_d_rad = stage.last_theta
        return cmd

    def _rate_mode(self, state: VehicleState, reference: Reference, dt_s: float) -> Command:
        """``contact-pitch`` / ``contact-hold``: a rate-mode command (see the module doc)."""
        pc = self.perch
        stage = self.stage
        roll, pitch, yaw = state.rpy_rad.tolist()
        q_dps = math.degrees(float(state.rates_radps[1]))
        flags = [FLAG_RATE_MODE, FLAG_CONTACT_FREEZE]
        entering = not self._rate_active
        if entering:
            self._rate_active = True
            self._sync_rate_loop(state.rate_loop, yaw, sync_yaw=not self._yaw_following)
            self.theta_int = 0.0
            self.roll_entry_rad = roll if _isfinite(roll) else 0.0
            self.tilt_offset_rad = 0.0
        yaw_rate = self._yaw_follow(yaw, dt_s)
        self._yaw_following = True
        roll_rate_dps = self._roll_unwind(dt_s) + self._roll_hold(roll)
        ok = _isfinite(pitch) and _isfinite(roll) and _isfinite(dt_s) and dt_s >= 0.0
        if not _isfinite(q_dps):
            q_dps = 0.0
        theta_d = reference.theta_d_rad if _isfinite(reference.theta_d_rad) else pitch
        if not ok:
            # unusable state on the wall: no rate, keep pressing (levelling drops the vehicle)
            flags.append(FLAG_NONFINITE)
            q_cmd = 0.0
            thrust = int(stage.last_thrust)
        elif pc.contact_law == "moment":
            hold = reference.stage == "contact-hold"
            q_radps = math.radians(q_dps)
            if hold:
                self._track_tilt(state.acc_z_g, roll, pitch, q_radps, dt_s)
            thrust, u = self._pivot_moment(pitch + self.tilt_offset_rad, q_radps, theta_d,
                                           dt_s if hold else 0.0)
            q_cmd = q_dps + self._torque_error(u, dt_s)
            self.rate_torque = u
        elif reference.stage == "contact-pitch":
            th = max(0.0, pitch)
            k = pc.rate_k_early if th < pc.rate_theta_early_rad else pc.rate_k
            thrust = self.model.thrust_cmd(k * self._w_n / max(0.4, _cos(th)))
            u = self._couple_limit(thrust)
            q_cmd = q_dps + self._torque_error(u, dt_s)
            self.rate_torque = u
        elif pc.hold_law == "torque":
            thrust = min(int(pc.hold_thrust), self.model.thrust_cap_cmd)
            u_max = self._couple_limit(thrust)
            u = pc.hold_torque_kp * math.degrees(theta_d - pitch) - pc.hold_torque_kd * q_dps
            u = u_max if u > u_max else (-u_max if u < -u_max else u)
            q_cmd = q_dps + self._torque_error(u, dt_s)
            self.rate_torque = u
        else:
            lim = pc.hold_rate_max_dps
            q_cmd = min(lim, max(-lim, pc.hold_k * math.degrees(theta_d - pitch)))
            thrust = min(int(pc.hold_thrust), self.model.thrust_cap_cmd)
            self.i_hat = 0.0
            self.rate_torque = 0.0
        # the angle-mode stages that follow start from where the vehicle is
        stage.last_phi = roll if _isfinite(roll) else 0.0
        stage.last_theta = pitch if _isfinite(pitch) else 0.0
        stage.last_thrust = thrust
        stage.last_u1 = self.model.u1_from_cmd(thrust)
        stage.rate_limited = False
        stage.thrust_saturated = False
        self.ramp.active = False
        self.u1_n = stage.last_u1
        self.phi_d_rad = 0.0
        self.theta_d_rad = theta_d
        for ch in (self.theta, self.z, self.x):
            ch.adapt(dt_s if _isfinite(dt_s) and dt_s >= 0.0 else 0.0, freeze=True)
        return Command(roll_rate_dps, q_cmd, -math.degrees(yaw_rate), int(thrust),
                       frozenset(flags), rate_mode=True)

    def _sync_rate_loop(self, loop: RateLoopState | None, yaw: float,
                        sync_yaw: bool = True) -> None:
        """Start the host's copies of the firmware's loop state where the firmware's is: its
        logged rate integrators and yaw setpoint if there are any (``VehicleState.rate_loop``),
        else zero integrators and the measured yaw. ``sync_yaw`` False: the yaw setpoint's
        copy is already being kept (an angle-mode stage on the wall came first)."""
        pc = self.perch
        self.i_hat = self.i_roll_hat = 0.0
        if sync_yaw:
            self._sync_yaw(loop, yaw)
        if loop is None:
            return
        lim_p, lim_r = pc.fw_pitch_rate_ilimit, pc.fw_roll_rate_ilimit
        if pc.fw_pitch_rate_ki > 0.0 and _isfinite(loop.pitch_i_out):
            self.i_hat = min(lim_p, max(-lim_p, loop.pitch_i_out / pc.fw_pitch_rate_ki))
        if pc.fw_roll_rate_ki > 0.0 and _isfinite(loop.roll_i_out):
            self.i_roll_hat = min(lim_r, max(-lim_r, loop.roll_i_out / pc.fw_roll_rate_ki))

    def _sync_yaw(self, loop: RateLoopState | None, yaw: float) -> None:
        """The host's copy of the firmware's yaw setpoint from the logged one, else the
        measured yaw."""
        if loop is not None and _isfinite(loop.yaw_setpoint_rad):
            self.yaw_fw_rad = wrap_pi(loop.yaw_setpoint_rad)
        else:
            self.yaw_fw_rad = yaw if _isfinite(yaw) else 0.0

    def _roll_unwind(self, dt_s: float) -> float:
        """The roll-rate command (deg/s) that takes out what free flight left in the
        firmware's roll-rate integral, and nothing else: with the integral I = D + J, J the
        integral of this stage's own rate error, the command δ = −(ki/kp)·D cancels ki·D in
        the output (kp·δ + ki·D = 0) and D decays with kp/ki (0.5 s), while J keeps the
        roll-rate loop's hold of the roll the vehicle touched with. D starts at the logged
        integral (:meth:`_sync_rate_loop`; 0 if none was logged: then the command is 0)."""
        pc = self.perch
        if not pc.contact_roll_unwind or not _isfinite(dt_s) or dt_s < 0.0:
            return 0.0
        cmd = -pc.fw_roll_rate_ki / pc.fw_roll_rate_kp * self.i_roll_hat
        self.i_roll_hat += cmd * dt_s
        return cmd

    def _track_tilt(self, acc_z_g: float | None, roll: float, pitch: float, q_radps: float,
                    dt_s: float) -> None:
        """Follow the true pitch less the estimate's (:attr:`tilt_offset_rad`) from the
        accelerometer while still in the hold: at rest on the wall the non-gravity forces sum
        to m·g up, so acc.z = cos φ·cos θ, and the firmware's tumble rule cuts the motors
        when acc.z stays below 0.5 g for 1 s. The onboard estimate's pitch is what the hold
        targets, and it reads low after the swing up (``contact_tilt_tau_s``)."""
        pc = self.perch
        tau = pc.contact_tilt_tau_s
        if (tau <= 0.0 or acc_z_g is None or not _isfinite(acc_z_g) or not _isfinite(dt_s)
                or dt_s <= 0.0 or abs(q_radps) > pc.contact_tilt_still_radps):
            return
        c_roll = _cos(roll)
        if c_roll < 0.5:
            return
        cz = min(1.0, max(0.0, acc_z_g / c_roll))
        theta_acc = math.acos(cz)
        a = min(1.0, dt_s / tau)
        self.tilt_offset_rad += a * ((theta_acc - pitch) - self.tilt_offset_rad)

    def _roll_hold(self, roll: float) -> float:
        """The roll-rate command (deg/s) that turns the roll back toward the entry's on the
        wall, beyond a band (``contact_roll_hold_per_s``, ``contact_roll_band_rad``).

        Perched at 1 rad, a rotation about the wall normal is mostly one about body z. On
        the fake, a front tip that kept sliding after the swing up let the airframe turn
        about the other one (body rate −0.22 rad/s about z, roll and yaw growing together),
        the yaw follow did not resist it, and the roll reached the firmware's 60° tilt rule
        (seed 29 of ``perch_pose_change``: 0.37 rad in 2 s of hold). With the hold, seeds
        13, 14 and 29 perched."""
        pc = self.perch
        k = pc.contact_roll_hold_per_s
        if k <= 0.0 or not _isfinite(roll):
            return 0.0
        off = roll - self.roll_entry_rad
        band = pc.contact_roll_band_rad
        if -band <= off <= band:
            return 0.0
        excess = off - band if off > 0.0 else off + band
        lim = pc.contact_roll_rate_max_dps
        return min(lim, max(-lim, -k * math.degrees(excess)))

    def _yaw_follow(self, yaw: float, dt_s: float) -> float:
        """The yaw rate (CCW rad/s) that moves the firmware's yaw setpoint, which integrates
        the commanded rate (``yaw_fw_rad`` is the host's copy, from the yaw at entry), onto
        the measured yaw (``contact_yaw_follow_per_s``). The wall's friction holds the yaw;
        a yaw setpoint held against it winds the firmware's yaw integrator up until two
        diagonal motors sit at full thrust (seen on the fake: 6 s of a steady perch, then
        the pitch hold gave way)."""
        k = self.perch.contact_yaw_follow_per_s
        if k <= 0.0 or not (_isfinite(yaw) and _isfinite(dt_s)) or dt_s < 0.0:
            return 0.0
        lim = self.stage.yaw_max_radps
        rate = min(lim, max(-lim, k * wrap_pi(yaw - self.yaw_fw_rad)))
        self.yaw_fw_rad = wrap_pi(self.yaw_fw_rad + rate * dt_s)
        return rate

    def _pivot_moment(self, theta: float, q_radps: float, theta_d: float,
                      hold_dt_s: float = 0.0) -> tuple[int, float]:
        """The moment law: (thrust command, rate-loop torque target) for the pivot about the
        bumper tip, both stages in one.

        With the tip stuck at body (a, 0, h), the moment about it is
        M = a·T − W·(a cos θ + h sin θ) + k_τ·u (the thrust acts along body z through the CoM,
        a lever a; the weight's lever is the CoM's horizontal offset; k_τ·u is the mixer's
        pitch couple). The weight's lever peaks at θ = atan(h/a) ≈ 0.56 rad, where even the
        thrust cap with the mixer's headroom only just balances it at 40 g: the pitch-up must
        carry momentum through there, and past it the same cap would overshoot. So one PD on
        θ, with the weight's moment as feed-forward, asks for a moment; the thrust makes what
        it can between a floor (above ``contact_floor_from_rad``: W/(cos θ + μ sin θ), the
        least that keeps the tip from sliding down) and the cap, and the rate loop's couple
        the rest, within the mixer's headroom (it never lowers the collective). Far below θ_d
        the demand saturates into the cap plus the largest couple (the fastest pitch-up);
        near θ_d the thrust falls to brake, which is where the hold's strength lies.

        In the hold (``hold_dt_s`` > 0) an integral of the pitch error, within
        ``contact_ki_max`` and only while within ``contact_ki_band_rad`` of θ_d, removes the
        steady error that a wrong W, a or h leaves: on the fake the PD alone settled 0.07 rad
        above 1 rad, past the firmware's 60° tumble rule (acc.z < 0.5 g for 1 s), which
        then cut the motors on the wall.

        Past ``contact_brake_from_rad`` a braking curve bounds the rate toward θ_d (see
        ``contact_brake_radps2``), and in the hold ``theta`` comes in corrected by the
        accelerometer's tilt (:meth:`_track_tilt`).
        """
        pc = self.perch
        w = self._w_n
        a, h = pc.tip_x_m, pc.tip_z_m
        c, s = _cos(theta), _sin(theta)
        m_eff = w / self._g
        inertia = self.model.inertia_kgm2[1] + m_eff * (a * a + h * h)
        wn, zeta = pc.contact_wn, pc.contact_zeta
        err = theta - theta_d
        if hold_dt_s > 0.0 and abs(err) < pc.contact_ki_band_rad:
            lim = pc.contact_ki_max
            self.theta_int = min(lim, max(-lim, self.theta_int - pc.contact_ki * err * hold_dt_s))
        acc_d = -wn * wn * err - 2.0 * zeta * wn * q_radps + self.theta_int
        a_b = pc.contact_brake_radps2
        if a_b > 0.0 and theta > pc.contact_brake_from_rad:
            # the braking curve: rates above it (less a dead band, so that the hold's small
            # swings about θ_d are the PD's alone) brake harder, continuously in q and θ
            # (ahead by the telemetry's and the motors' lag: the estimate trails a fast swing)
            err_ahead = err + q_radps * pc.contact_brake_lead_s
            q_max = math.sqrt(2.0 * a_b * -err_ahead) if err_ahead < 0.0 else 0.0
            excess = q_radps - q_max - pc.contact_brake_dead_radps
            if excess > 0.0:
                ramp = excess / pc.contact_brake_dead_radps if pc.contact_brake_dead_radps > 0.0 \
                    else 1.0
                acc_d -= a_b * min(1.0, ramp) + 2.0 * zeta * wn * excess
        m_d = w * (a * c + h * s) + inertia * acc_d
        cap_n = self.model.u1_from_cmd(self.model.thrust_cap_cmd)
        # the least thrust that keeps the tip from sliding down: W/(cos θ + μ sin θ)
        den = c + pc.contact_mu * s
        stick_n = min(cap_n, w / den) if den > 0.0 else cap_n
        t_floor = stick_n if theta > pc.contact_floor_from_rad else 0.0
        k_tau = self._couple_per_unit
        # the couple first takes the PD's share (it turns the vehicle whether or not the tip
        # is on the wall: after a bounce only the couple does), the thrust the rest
        u_max = self._couple_limit(self.model.thrust_cap_cmd)
        u = inertia * acc_d / k_tau
        u = u_max if u > u_max else (-u_max if u < -u_max else u)
        t_n = min(cap_n, max(t_floor, (m_d - k_tau * u) / a))
        if theta < pc.pump_below_rad and q_radps < -pc.pump_rate_radps:
            t_n = min(t_n, max(pc.pump_thrust_k * w, stick_n))
        thrust = self.model.thrust_cmd(t_n)
        t_n = self.model.u1_from_cmd(thrust)
        u_max = self._couple_limit(thrust)
        u = (m_d - a * t_n) / k_tau
        u = u_max if u > u_max else (-u_max if u < -u_max else u)
        return thrust, u

    def _couple_limit(self, thrust: int) -> float:
        """The largest rate-loop output (firmware units) that the mixer's headroom above this
        collective allows without lowering it (±u/2 per motor), within ``rate_torque_max``."""
        pc = self.perch
        return min(pc.rate_torque_max, 2.0 * (65535 - thrust) - pc.rate_torque_margin)

    def _torque_error(self, u: float, dt_s: float) -> float:
        """The rate error e (deg/s) that makes the firmware's pitch-rate PID output ``u``:
        u = kp·e + ki·I with I its integrator, of which :attr:`i_hat` is the host's copy
        (I += e·dt, clamped to ±ilimit like the firmware's)."""
        pc = self.perch
        e = (u - pc.fw_pitch_rate_ki * self.i_hat) / pc.fw_pitch_rate_kp
        e_max = pc.rate_error_max_dps
        e = e_max if e > e_max else (-e_max if e < -e_max else e)
        lim = pc.fw_pitch_rate_ilimit
        self.i_hat = min(lim, max(-lim, self.i_hat + e * dt_s))
        return e

    def _safe(self, dt_s: float) -> Command:
        cmd = self.stage.safe(hold=True)
        for ch in (self.theta, self.z, self.x):
            ch.valid = False
            ch.adapt(dt_s, freeze=True)
        self.u1_n = self.stage.last_u1
        return cmd

    def internals(self) -> dict[str, Any]:
        rec = internals_record(
            self.name,
            {
                "theta": self.theta.internals(),
                "z": self.z.internals(),
                "x": self.x.internals(),
            },
            self.u1_n,
            self.phi_d_rad,
            self.theta_d_rad,
        )
        # in the rate-mode stages the pitch torque is this couple, asked of the firmware's
        # rate loop (the θ channel's v_θ is evaluated but not what is applied)
        rec["pivot_couple_nm"] = float(self.rate_torque * self._couple_per_unit)
        return rec
