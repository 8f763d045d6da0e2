"""The perch-phase controller: the angle-mode law, and the rate-mode stages handed to
:class:`~controllers.perch.contact.ContactLaw`.

Angle mode (back on the wall after the pitch down: ``wall-settle``, a retry's ``wall-climb``)
runs the channels θ_p, z_p, x_p of eqs (30)–(32), each the FL law with its optional ChNN; what
the RPYT link can actuate decides how each is used (the package docstring has the list). The
rate-mode stages (``contact-pitch``, ``contact-hold``, ``wall-leave``) are the contact law's;
here the channels are only frozen.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from controllers.base import (
    FLAG_CONTACT_FREEZE,
    FLAG_COS_FLOOR,
    OutputStage,
    Vectors,
    as_lists,
    internals_record,
    lists_finite,
)
from controllers.config import ControllerConfig, as_config
from controllers.feedback_linearization import ChannelLaw
from controllers.perch.contact import ContactLaw
from controllers.perch.ramp import MAX_TILT_DEG, PitchRamp
from controllers.perch.wall_attitude import WallYaw
from controllers.perch.window import MIN_COS_TILT, contact_thrust
from controllers.stages import Stage
from controllers.types import Command, Reference, VehicleModel, VehicleState

_cos = math.cos
_sin = math.sin
_isfinite = math.isfinite

CONTACT_STANDOFF_M = 0.06
"""CoM-to-wall distance in contact at θ = 1 rad, m: the front rotor-disc tips' reach
0.0559·cos θ + 0.035·sin θ. The x_p target sits there."""

SETTLE_THRUST_K = 1.08
"""``wall-settle`` (level beside the wall after pitching back): thrust = k·W/cos θ, open loop;
above 1 it arrests the ≈ 0.3 m/s sink that pivoting back about the tip leaves."""

WEIGHT_MIN_FRACTION = 0.5
"""The carried weight is taken as at least this fraction of the model's m·g: a lower one is a
thrust that did not carry the vehicle (it was falling), not its weight."""

_WALL_CLIMB = Stage.WALL_CLIMB
_WALL_SETTLE = Stage.WALL_SETTLE


class PerchController:
    """Perch-phase controller, eqs (30)–(32); see :mod:`controllers.perch` for what is
    actuated."""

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
        self.ramp = PitchRamp()
        self.wall_yaw = WallYaw(self.stage)
        self.contact = ContactLaw(self.model, self.stage, self.wall_yaw, pc)
        m = self.model.mass_kg
        jx, jy, jz = self.model.inertia_kgm2
        self._m = m
        self._g = self.model.g_mps2
        self._kx_m = self.model.drag_nspm[0] / m
        self._kz_m = self.model.drag_nspm[2] / m
        self._gyro_y = (jz - jx) / jy
        self._max_tilt = math.radians(MAX_TILT_DEG)
        self.reset_channels()

    def reset_channels(self) -> None:
        self.theta.reset()
        self.z.reset()
        self.x.reset()
        self.ramp.active = False
        self.wall_yaw.reset()
        self.contact.reset()
        self.u1_n = self.model.hover_thrust_n
        self.phi_d_rad = 0.0
        self.theta_d_rad = 0.0
        self.torque_y_nm = 0.0
        self.u_xp_n = 0.0
        self.window_n = (0.0, math.inf)
        self._w_n = self.model.hover_thrust_n

    def reset(self) -> None:
        self.reset_channels()
        self.stage.reset()

    def enter(self, carried_weight_n: float | None = None) -> None:
        """Forget the ramp: the next tick starts a new pitch-up from where the vehicle is,
        and take the weight the free-flight law was holding as this phase's weight
        (``carried_weight_n``, e.g. a filtered one, if given; else the last command's)."""
        self.ramp.active = False
        self.contact.active = False
        w = self._carried_weight_n()
        if carried_weight_n is not None and _isfinite(carried_weight_n):
            w = self._bounded_weight_n(carried_weight_n)
        self._w_n = w

    @property
    def weight_n(self) -> float:
        """The weight this phase carries (N): what :meth:`enter` took."""
        return self._w_n

    def _bounded_weight_n(self, w: float) -> float:
        """``w`` within [:data:`WEIGHT_MIN_FRACTION`·m·g, 0.98·cap]: what a vehicle that
        flew can weigh in the thrust map's units."""
        lo = WEIGHT_MIN_FRACTION * self._m * self._g
        return min(max(w, lo), 0.98 * self.stage.u1_max)

    def _carried_weight_n(self) -> float:
        """The weight the vehicle really has, in the thrust map's units, as the free-flight
        thrust just before the perch carried it: U1·cos φ·cos θ of the last command (the free
        law had adapted, or its PD had settled, to the true mass and thrust map, which may
        differ from the model's); m·g if nothing was commanded yet. The cap over it is the
        vehicle's thrust-to-weight, which the perch's laws are planned for."""
        st = self.stage
        if st.last_phi is None or st.last_theta is None or not _isfinite(st.last_u1):
            return self._m * self._g
        return self._bounded_weight_n(st.last_u1 * _cos(st.last_phi) * _cos(st.last_theta))

    def update(self, state: VehicleState, reference: Reference, dt_s: float) -> Command:
        if reference.stage.rate_mode:
            return self._rate_mode(state, reference, dt_s)
        self.contact.leave()
        vectors = as_lists(state, reference)
        if not lists_finite(vectors, reference, state.t_s, dt_s):
            return self._safe(dt_s)
        return self._angle_mode(state, reference, dt_s, vectors)

    def _angle_mode(
        self,
        state: VehicleState,
        reference: Reference,
        dt_s: float,
        vectors: Vectors,
    ) -> Command:
        """The angle-mode command: the pitch ramp, the z law's thrust (in the friction window
        while in contact), x recorded, the yaw law (followed on the wall); ``vectors`` as
        :meth:`update` checked them."""
        stage = self.stage
        p, v, rpy, rp, rv, ra = vectors
        roll, pitch, yaw = rpy
        rate_p, rate_q, rate_r = state.rates_radps.tolist()
        t = state.t_s
        if stage.last_phi is None:
            stage.prime(roll, pitch)

        # θ_p: ramp to the target; restart whenever the target moves (a pose change)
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
        if cc < MIN_COS_TILT:
            cc = MIN_COS_TILT
            flags.append(FLAG_COS_FLOOR)
        lo, hi = stage.u1_min, stage.u1_max
        contact = bool(state.contact)
        m_eff = self._w_n / self._g
        # (a retry's climb along the wall presses it at a few degrees: the thrust carries
        # the weight there, and the window's floor, meant for 1 rad, would climb on its own)
        if contact and reference.stage is not _WALL_CLIMB:
            u1, lo, hi, self.window_n = contact_thrust(m_eff, self._g, uz, cphi, pitch,
                                                       self.perch.mu, lo, hi, flags)
        else:
            u1 = m_eff * (uz + self._g) / cc
            self.window_n = (0.0, math.inf)

        if reference.stage is _WALL_SETTLE:
            # level beside the wall after the pitch down: the height estimate is off (its
            # filter takes ≈ 0.5 s to come back from the wall), so the thrust carries the
            # weight open loop, within the envelope, a little more than it, to arrest the sink
            # that pivoting back about the tip left
            u1 = SETTLE_THRUST_K * m_eff * self._g / (MIN_COS_TILT if cc < MIN_COS_TILT else cc)
            lo, hi = stage.u1_min, stage.u1_max

        # x_p: recorded; the wall governs x
        x_target = rp[0]
        r = state.front_range_m
        if r is not None and _isfinite(r) and r > 0.0:
            x_wall = p[0] + r * ctheta * _cos(yaw)
            x_stop = x_wall - CONTACT_STANDOFF_M
            x_target = x_stop if x_stop < x_target else x_target  # min(target, stop)
        ux = self.x.control(x_target - p[0], rv[0] - v[0], ra[0], -self._kx_m * v[0])
        st = _sin(pitch)
        self.u_xp_n = self._m * ux / st if abs(st) > 0.05 else 0.0

        if reference.stage.angle_on_wall:
            # on the wall in angle mode too: its friction holds the yaw, and a yaw law
            # would run the firmware's yaw setpoint away from it, its integrator to the
            # limit and a back motor into saturation
            if not self.wall_yaw.following:
                self.wall_yaw.sync(state.rate_loop, yaw)
            yaw_rate = self.wall_yaw.follow(yaw, dt_s)
        else:
            yaw_rate = stage.yaw_rate(yaw, reference, flags)
            self.wall_yaw.release()
        if contact:
            flags.append(FLAG_CONTACT_FREEZE)
        cmd = stage.emit(0.0, th_d, yaw_rate, u1, dt_s, flags, lo, hi, hold=True)

        # θ and x are not actuated through RPYT: a weight law fed by an error nothing acts
        # on only winds up, so they never adapt; z adapts inside the window
        self.theta.adapt(dt_s, freeze=True, saturated=stage.rate_limited)
        self.z.adapt(dt_s, saturated=stage.thrust_saturated)
        self.x.adapt(dt_s, freeze=True)
        self.u1_n = stage.last_u1
        self.phi_d_rad = stage.last_phi
        self.theta_d_rad = stage.last_theta
        return cmd

    def _rate_mode(self, state: VehicleState, reference: Reference, dt_s: float) -> Command:
        """``contact-pitch`` / ``contact-hold``: the contact law's command; the channels are
        frozen and the ramp forgotten (the angle-mode stages after it start afresh)."""
        cmd, theta_d = self.contact.command(state, reference, dt_s, self._w_n)
        self.ramp.active = False
        self.u1_n = self.stage.last_u1
        self.phi_d_rad = 0.0
        self.theta_d_rad = theta_d
        for ch in (self.theta, self.z, self.x):
            ch.adapt(dt_s if _isfinite(dt_s) and dt_s >= 0.0 else 0.0, freeze=True)
        return cmd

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
        # in the rate-mode stages the firmware's rate loop makes the pitch torque from this
        # reference (the θ channel's v_θ is evaluated but not what is applied)
        rec["pitch_rate_ref_radps"] = self.contact.pitch_rate_ref_radps
        rec["pivot_couple_nm"] = self.contact.pivot_couple_nm
        return rec
