"""Firmware-style PID cascade on the host: the baseline the ChNN must beat.

It reproduces ``position_controller_pid.c`` (docs/perch-physics.md, the PID baseline) at the
host loop rate:

    v_sp   = PID_pos(pos error)        x, y in the yaw-aligned frame, |v_sp| ≤ 1.0·1.1 m/s
    pitch  = +PID_vx(v_sp,x − v_x)     deg (the firmware writes −PID in its nose-up-positive
    roll   = −PID_vy(v_sp,y − v_y)     legacy pitch; nose-down-positive here, as in cflib)
    thrust = 1000·PID_vz(v_sp,z − v_z) + base

with the firmware gains (pos xy kp 2; pos z kp 2 ki 0.5; vel xy kp 25 ki 1; vel z kp 25 ki 15)
and one deliberate change: the hover base is computed from the nominal mass through the
compensated thrust map instead of the firmware's 36000 (which is 27 g), so the z integrator does
not start 6000 counts short. Everything downstream is shared with the FL controllers (the same
:class:`~controllers.base.OutputStage`: tilt limit instead of the firmware's 20° clamp, angle
rate limit, thrust window and cap), and the integrators are held while that stage saturates
(``pid.anti_windup``; the firmware only clamps them at ±5000), so a comparison measures the
control law and not the limits.

In the perch phase there is no firmware counterpart (its 20° clamp forbids 1 rad): pitch follows
the same ramp as the FL perch, roll is level, and the z cascade's thrust is divided by
cos φ cos θ and clipped to the same friction window, so the baseline is not a straw man.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from controllers.base import (
    FLAG_CONTACT_FREEZE,
    FLAG_COS_FLOOR,
    FLAG_PERCH_INFEASIBLE,
    FLAG_PERCH_WINDOW,
    FLAG_TILT,
    OutputStage,
    Vectors,
    as_lists,
    clean,
    internals_record,
    limit_tilt,
    lists_finite,
)
from controllers.config import ControllerConfig, as_config
from controllers.perch import MAX_TILT_DEG, MIN_COS_TILT, WINDOW_MARGIN, PitchRamp, friction_window
from controllers.stages import Phase
from controllers.types import Command, Reference, VehicleModel, VehicleState

_cos = math.cos
_sin = math.sin
_radians = math.radians
_isfinite = math.isfinite
_PERCH = Phase.PERCH
_FREE = Phase.FREE


class PidAxis:
    """The firmware's ``pidUpdate``: P on the error, I clamped, D on the measurement."""

    __slots__ = (
        "_saved",
        "i_limit",
        "integ",
        "kd",
        "ki",
        "kp",
        "out_limit",
        "output",
        "prev_measured",
    )

    def __init__(self, kp: float, ki: float, kd: float, i_limit: float, out_limit: float) -> None:
        self.kp = kp
        self.ki = ki
        self.kd = kd
        self.i_limit = i_limit
        self.out_limit = out_limit
        self.reset()

    def reset(self) -> None:
        self.integ = 0.0
        self._saved = 0.0
        self.prev_measured: float | None = None
        self.output = 0.0

    def update(self, error: float, measured: float, dt_s: float) -> float:
        out = self.kp * error
        self._saved = self.integ
        if self.ki:
            integ = self.integ + error * dt_s
            if integ == integ:  # NaN (from an overflowing error) must not poison the integrator
                lim = self.i_limit
                self.integ = lim if integ > lim else (-lim if integ < -lim else integ)
            out += self.ki * self.integ
        if self.kd and self.prev_measured is not None and dt_s > 0.0:
            out -= self.kd * (measured - self.prev_measured) / dt_s
        self.prev_measured = measured
        lim = self.out_limit
        if lim:
            out = lim if out > lim else (-lim if out < -lim else out)
        self.output = out
        return out

    def hold(self) -> None:
        """Undo this tick's integration (anti-windup)."""
        self.integ = self._saved


_NO_CHANNELS = {k: (0.0, 0.0, 0.0, 0.0, False, False) for k in ("x", "y", "z")}
"""The channels before the first tick: the free-flight ones, zeros."""


class PidController:
    """Host-side firmware PID cascade with the shared output stage; both phases."""

    name = "pid"

    def __init__(
        self,
        config: ControllerConfig | Mapping[str, Any] | None = None,
        model: VehicleModel | None = None,
        stage: OutputStage | None = None,
    ) -> None:
        cfg = as_config(config)
        self.config = cfg
        pc = cfg.pid
        self.pid_cfg = pc
        self.model = model or VehicleModel()
        self.stage = stage or OutputStage(self.model, cfg.limits, cfg.yaw)
        il = pc.integration_limit
        v_xy = pc.vel_xy_max_mps * pc.vel_max_overhead
        v_z = max(pc.vel_z_max_mps, 0.5) * pc.vel_max_overhead
        tilt_out = cfg.limits.max_tilt_deg * pc.tilt_overhead
        self.pos_x = PidAxis(pc.pos_xy_kp, pc.pos_xy_ki, 0.0, il, v_xy)
        self.pos_y = PidAxis(pc.pos_xy_kp, pc.pos_xy_ki, 0.0, il, v_xy)
        self.pos_z = PidAxis(pc.pos_z_kp, pc.pos_z_ki, 0.0, il, v_z)
        self.vel_x = PidAxis(pc.vel_xy_kp, pc.vel_xy_ki, pc.vel_xy_kd, il, tilt_out)
        self.vel_y = PidAxis(pc.vel_xy_kp, pc.vel_xy_ki, pc.vel_xy_kd, il, tilt_out)
        self.vel_z = PidAxis(pc.vel_z_kp, pc.vel_z_ki, pc.vel_z_kd, il,
                             65535.0 / 2.0 / pc.thrust_scale)
        self.thrust_base_cmd = (
            pc.thrust_base_cmd
            if pc.thrust_base_cmd is not None
            else self.model.hover_thrust_n / self.model.newtons_per_cmd
        )
        self._max_tilt = _radians(cfg.limits.max_tilt_deg)
        self._perch_max_tilt = _radians(MAX_TILT_DEG)
        self._newtons_per_cmd = self.model.newtons_per_cmd
        self.ramp = PitchRamp()
        self._axes = (self.pos_x, self.pos_y, self.pos_z, self.vel_x, self.vel_y, self.vel_z)
        self.reset_channels()

    def reset_channels(self) -> None:
        for axis in self._axes:
            axis.reset()
        self.ramp.active = False
        self._phase = Phase.FREE
        self._channels: dict[str, tuple[float, float, float, float, bool, bool]] = {}
        self.u1_n = self.model.hover_thrust_n
        self.phi_d_rad = 0.0
        self.theta_d_rad = 0.0
        self._vsp_z_err = 0.0

    def reset(self) -> None:
        self.reset_channels()
        self.stage.reset()

    def enter(self) -> None:
        """A new perch: the next perch tick starts a new pitch ramp."""
        self.ramp.active = False

    def update(self, state: VehicleState, reference: Reference, dt_s: float) -> Command:
        vectors = as_lists(state, reference)
        if not lists_finite(vectors, reference, state.t_s, dt_s):
            cmd = self.stage.safe(hold=reference.phase is _PERCH)
            self.u1_n = self.stage.last_u1
            return cmd
        if self.stage.last_phi is None:
            roll, pitch, _ = vectors[2]
            self.stage.prime(roll, pitch)
        if reference.phase is _PERCH:
            if self._phase is not _PERCH:
                self.ramp.active = False
            self._phase = _PERCH
            return self._perch(state, reference, dt_s, vectors)
        self._phase = _FREE
        return self._free(reference, dt_s, vectors)

    def _z_thrust_cmd(self, ez: float, z: float, vz_ref: float, vz: float, dt_s: float) -> float:
        vsp_z = self.pos_z.update(ez, z, dt_s)
        if self.pid_cfg.velocity_feedforward:
            vsp_z += vz_ref
        raw = self.vel_z.update(vsp_z - vz, vz, dt_s)
        self._vsp_z_err = vsp_z - vz
        return raw * self.pid_cfg.thrust_scale + self.thrust_base_cmd

    def _free(self, reference: Reference, dt_s: float, vectors: Vectors) -> Command:
        """The free-flight cascade; ``vectors`` as :meth:`update` checked them."""
        stage = self.stage
        pc = self.pid_cfg
        (x, y, z), (vx, vy, vz), (_, _, yaw), (rx, ry, rz), (rvx, rvy, rvz), _ = vectors
        cy = _cos(yaw)
        sy = _sin(yaw)
        ex, ey = rx - x, ry - y
        ex_b = ex * cy + ey * sy
        ey_b = -ex * sy + ey * cy
        vx_b = vx * cy + vy * sy
        vy_b = -vx * sy + vy * cy
        vsp_x = self.pos_x.update(ex_b, x * cy + y * sy, dt_s)
        vsp_y = self.pos_y.update(ey_b, -x * sy + y * cy, dt_s)
        if pc.velocity_feedforward:
            vsp_x += rvx * cy + rvy * sy
            vsp_y += -rvx * sy + rvy * cy
        pitch_deg = self.vel_x.update(vsp_x - vx_b, vx_b, dt_s)
        roll_deg = -self.vel_y.update(vsp_y - vy_b, vy_b, dt_s)
        thrust_cmd = self._z_thrust_cmd(rz - z, z, rvz, vz, dt_s)

        flags: list[str] = []
        phi, theta, tilt_limited = limit_tilt(_radians(roll_deg), _radians(pitch_deg),
                                              self._max_tilt)
        if tilt_limited:
            flags.append(FLAG_TILT)
        yaw_rate = stage.yaw_rate(yaw, reference, flags)
        # (VehicleModel.u1_from_cmd with its constant taken once)
        u1 = float(thrust_cmd) * self._newtons_per_cmd
        cmd = stage.emit(phi, theta, yaw_rate, u1, dt_s, flags)

        xy_sat = tilt_limited or stage.rate_limited or stage.thrust_saturated
        z_sat = stage.thrust_saturated
        if pc.anti_windup:
            if xy_sat:
                for axis in (self.pos_x, self.pos_y, self.vel_x, self.vel_y):
                    axis.hold()
            if z_sat:
                self.pos_z.hold()
                self.vel_z.hold()
        self._store(stage)
        ax, ay, az = self._delivered_acc(cy, sy)
        frz_xy = xy_sat and pc.anti_windup
        frz_z = z_sat and pc.anti_windup
        self._channels = {
            "x": (ex, rvx - vx, vsp_x - vx_b, ax, xy_sat, frz_xy),
            "y": (ey, rvy - vy, vsp_y - vy_b, ay, xy_sat, frz_xy),
            "z": (rz - z, rvz - vz, self._vsp_z_err, az, z_sat, frz_z),
        }
        return cmd

    def _perch(self, state: VehicleState, reference: Reference, dt_s: float,
               vectors: Vectors) -> Command:
        """The perch law; ``vectors`` as :meth:`update` checked them."""
        stage = self.stage
        perch = self.config.perch
        (x, _, z), (vx, _, vz), (roll, pitch, yaw), (rx, _, rz), (rvx, _, rvz), _ = vectors
        t = state.t_s
        start = stage.last_theta if stage.last_theta is not None else pitch
        th_d, th_d_dot, _ = self.ramp.track(t, reference.theta_d_rad, start,
                                            self._perch_max_tilt)

        flags: list[str] = []
        thrust_cmd = self._z_thrust_cmd(rz - z, z, rvz, vz, dt_s)
        cc = _cos(roll) * _cos(pitch)
        if cc < MIN_COS_TILT:
            cc = MIN_COS_TILT
            flags.append(FLAG_COS_FLOOR)
        u1 = float(thrust_cmd) * self._newtons_per_cmd / cc
        lo, hi = stage.u1_min, stage.u1_max
        contact = bool(state.contact)
        if contact:
            t_min, t_max = friction_window(self.model.mass_kg, self.model.g_mps2,
                                           pitch if pitch > 0.0 else 0.0, perch.mu)
            t_lo = t_min * (1.0 + WINDOW_MARGIN)
            lo = t_lo if t_lo > lo else lo  # max(lo, T_min·(1 + margin))
            t_hi = t_max * (1.0 - WINDOW_MARGIN)
            hi = t_hi if t_hi < hi else hi  # min(hi, T_max·(1 − margin))
            flags.append(FLAG_PERCH_WINDOW)
            if lo > hi:
                lo = hi
                flags.append(FLAG_PERCH_INFEASIBLE)
        if contact:
            flags.append(FLAG_CONTACT_FREEZE)
        yaw_rate = stage.yaw_rate(yaw, reference, flags)
        cmd = stage.emit(0.0, th_d, yaw_rate, u1, dt_s, flags, lo, hi, hold=True)
        z_sat = stage.thrust_saturated
        if z_sat and self.pid_cfg.anti_windup:
            self.pos_z.hold()
            self.vel_z.hold()
        self._store(stage)
        _, _, az = self._delivered_acc(_cos(yaw), _sin(yaw))
        pitch_rate = state.rates_radps.tolist()[1]
        self._channels = {
            "theta": (th_d - pitch, th_d_dot - pitch_rate, 0.0, 0.0, stage.rate_limited, False),
            "z": (rz - z, rvz - vz, self._vsp_z_err, az, z_sat,
                  z_sat and self.pid_cfg.anti_windup),
            "x": (rx - x, rvx - vx, 0.0, 0.0, False, contact),
        }
        return cmd

    def _store(self, stage: OutputStage) -> None:
        self.u1_n = stage.last_u1
        self.phi_d_rad = stage.last_phi if stage.last_phi is not None else 0.0
        self.theta_d_rad = stage.last_theta if stage.last_theta is not None else 0.0

    def _delivered_acc(self, cy: float, sy: float) -> tuple[float, float, float]:
        """The acceleration the commanded thrust vector gives (for the internals' ``u``), at
        the yaw whose cosine and sine are ``cy``, ``sy``."""
        a = self.u1_n / self.model.mass_kg
        cphi, sphi = _cos(self.phi_d_rad), _sin(self.phi_d_rad)
        cth, sth = _cos(self.theta_d_rad), _sin(self.theta_d_rad)
        return (
            a * (cphi * sth * cy + sphi * sy),
            a * (cphi * sth * sy - sphi * cy),
            a * cphi * cth - self.model.g_mps2,
        )

    def internals(self) -> dict[str, Any]:
        """Channel ``e``/``e_dot``: position and velocity errors; ``E``: the velocity loop's
        error; ``u``: the acceleration the command delivers; no weights."""
        # one record per channel, JSON-safe (read every tick by the recording)
        channels = {}
        for k, (e, e_dot, big_e, u, sat, frozen) in (self._channels or _NO_CHANNELS).items():
            if not _isfinite(e + e_dot + big_e + u):  # one sum tells (see inputs_finite)
                e, e_dot, big_e, u = clean(e), clean(e_dot), clean(big_e), clean(u)
            channels[k] = {
                "e": float(e),
                "e_dot": float(e_dot),
                "E": float(big_e),
                "f_hat": 0.0,
                "w_norm": 0.0,
                "weights": [],
                "u": float(u),
                "saturated": bool(sat),
                "frozen": bool(frozen),
            }
        return internals_record(self.name, channels, self.u1_n, self.phi_d_rad, self.theta_d_rad)
