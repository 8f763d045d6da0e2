"""The firmware's default PID controller (controller_pid.c with attitude_pid_controller.c and
position_controller_pid.c), gains from platform_defaults_cf2.h, and the legacy mixer.

Units are the firmware's: degrees, degrees per second, 16-bit motor commands. Pitch is in the
legacy sign (> 0 nose up) everywhere in this module, as in the firmware.
"""

from __future__ import annotations

import math

from groundstation.sim.firmware.pid import Pid
from groundstation.sim.firmware.setpoint import ABS, DISABLE, VELOCITY, Setpoint

ATTITUDE_DT_S = 1.0 / 500.0
POSITION_DT_S = 1.0 / 100.0
INT16_MAX = 32767.0

THRUST_BASE = 36000.0
THRUST_SCALE = 1000.0
THRUST_MIN = 20000.0
RP_LIMIT_DEG = 20.0
RP_LIMIT_OVERHEAD = 1.10
XY_VEL_MAX = 1.0
Z_VEL_MAX = 1.0
VEL_MAX_OVERHEAD = 1.10


def _clamp(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else (hi if v > hi else v)


def _cap_angle_deg(a: float) -> float:
    while a > 180.0:
        a -= 360.0
    while a < -180.0:
        a += 360.0
    return a


class PidController:
    """Attitude/rate loops at 500 Hz, position/velocity loops at 100 Hz."""

    def __init__(self) -> None:
        self.roll_rate = Pid(250.0, 500.0, 2.5, 33.3)
        self.pitch_rate = Pid(250.0, 500.0, 2.5, 33.3)
        self.yaw_rate = Pid(120.0, 16.7, 0.0, 166.7)
        self.roll = Pid(6.0, 3.0, 0.0, 20.0)
        self.pitch = Pid(6.0, 3.0, 0.0, 20.0)
        self.yaw = Pid(6.0, 1.0, 0.35, 360.0)
        self.pid_x = Pid(2.0, 0.0, 0.0, 5000.0, XY_VEL_MAX * VEL_MAX_OVERHEAD)
        self.pid_y = Pid(2.0, 0.0, 0.0, 5000.0, XY_VEL_MAX * VEL_MAX_OVERHEAD)
        self.pid_z = Pid(2.0, 0.5, 0.0, 5000.0, max(Z_VEL_MAX * VEL_MAX_OVERHEAD, 0.5))
        self.pid_vx = Pid(25.0, 1.0, 0.0, 5000.0, RP_LIMIT_DEG * RP_LIMIT_OVERHEAD)
        self.pid_vy = Pid(25.0, 1.0, 0.0, 5000.0, RP_LIMIT_DEG * RP_LIMIT_OVERHEAD)
        self.pid_vz = Pid(25.0, 15.0, 0.0, 5000.0)
        self.thrust_base = THRUST_BASE
        self.roll_des = 0.0
        self.pitch_des = 0.0
        self.yaw_des = 0.0
        self.actuator_thrust = 0.0
        self.out_roll = 0.0
        self.out_pitch = 0.0
        self.out_yaw = 0.0
        self.out_thrust = 0.0
        self.rate_des = (0.0, 0.0, 0.0)

    def reset(self, yaw_deg: float = 0.0) -> None:
        for pid in (
            self.roll_rate,
            self.pitch_rate,
            self.yaw_rate,
            self.roll,
            self.pitch,
            self.yaw,
            self.pid_x,
            self.pid_y,
            self.pid_z,
            self.pid_vx,
            self.pid_vy,
            self.pid_vz,
        ):
            pid.reset()
        self.yaw_des = yaw_deg
        self.out_roll = self.out_pitch = self.out_yaw = self.out_thrust = 0.0

    def position_update(
        self,
        sp: Setpoint,
        pos: tuple[float, float, float],
        vel: tuple[float, float, float],
        yaw_deg: float,
    ) -> None:
        """position_controller_pid.c, run at 100 Hz in the yaw-aligned body frame."""
        if sp.mode_x == DISABLE and sp.mode_y == DISABLE and sp.mode_z == DISABLE:
            return
        dt = POSITION_DT_S
        c = math.cos(math.radians(yaw_deg))
        s = math.sin(math.radians(yaw_deg))
        if sp.mode_x != DISABLE or sp.mode_y != DISABLE:
            if sp.mode_x == ABS:
                sb_x = sp.x * c + sp.y * s
                sb_y = -sp.x * s + sp.y * c
                pb_x = pos[0] * c + pos[1] * s
                pb_y = -pos[0] * s + pos[1] * c
                vsb_x = self.pid_x.update(sb_x, pb_x, dt)
                vsb_y = self.pid_y.update(sb_y, pb_y, dt)
            elif sp.velocity_body:
                vsb_x, vsb_y = sp.vx, sp.vy
            else:
                vsb_x = sp.vx * c + sp.vy * s
                vsb_y = -sp.vx * s + sp.vy * c
            vb_x = vel[0] * c + vel[1] * s
            vb_y = -vel[0] * s + vel[1] * c
            pitch_raw = self.pid_vx.update(vsb_x, vb_x, dt)
            roll_raw = self.pid_vy.update(vsb_y, vb_y, dt)
            self.pitch_des = -_clamp(pitch_raw, -RP_LIMIT_DEG, RP_LIMIT_DEG)
            self.roll_des = -_clamp(roll_raw, -RP_LIMIT_DEG, RP_LIMIT_DEG)
        if sp.mode_z != DISABLE:
            vz_sp = self.pid_z.update(sp.z, pos[2], dt) if sp.mode_z == ABS else sp.vz
            thrust = self.pid_vz.update(vz_sp, vel[2], dt) * THRUST_SCALE + self.thrust_base
            self.actuator_thrust = _clamp(max(thrust, THRUST_MIN), 0.0, 65535.0)

    def attitude_update(
        self,
        sp: Setpoint,
        attitude_deg: tuple[float, float, float],
        gyro_dps: tuple[float, float, float],
    ) -> None:
        """controller_pid.c at 500 Hz. ``attitude_deg`` is (roll, legacy pitch, yaw)."""
        dt = ATTITUDE_DT_S
        if sp.mode_yaw == VELOCITY:
            self.yaw_des = _cap_angle_deg(self.yaw_des + sp.yaw_rate_dps * dt)
        elif sp.mode_yaw == ABS:
            self.yaw_des = sp.yaw_deg
        if sp.mode_z == DISABLE:
            self.actuator_thrust = sp.thrust
        if sp.mode_x == DISABLE or sp.mode_y == DISABLE:
            self.roll_des = sp.roll_deg
            self.pitch_des = sp.pitch_deg
        roll_rate_des = self.roll.update(self.roll_des, attitude_deg[0], dt)
        pitch_rate_des = self.pitch.update(self.pitch_des, attitude_deg[1], dt)
        yaw_rate_des = self.yaw.update(self.yaw_des, attitude_deg[2], dt, wrap_deg=True)
        if sp.mode_roll == VELOCITY:
            roll_rate_des = sp.roll_rate_dps
            self.roll.reset()
        if sp.mode_pitch == VELOCITY:
            pitch_rate_des = sp.pitch_rate_dps
            self.pitch.reset()
        self.rate_des = (roll_rate_des, pitch_rate_des, yaw_rate_des)
        out_r = self.roll_rate.update(roll_rate_des, gyro_dps[0], dt)
        out_p = self.pitch_rate.update(pitch_rate_des, -gyro_dps[1], dt)
        out_y = self.yaw_rate.update(yaw_rate_des, gyro_dps[2], dt)
        self.out_roll = _clamp(out_r, -INT16_MAX, INT16_MAX)
        self.out_pitch = _clamp(out_p, -INT16_MAX, INT16_MAX)
        self.out_yaw = -_clamp(out_y, -INT16_MAX, INT16_MAX)
        self.out_thrust = self.actuator_thrust
        if self.out_thrust == 0.0:
            self.out_roll = self.out_pitch = self.out_yaw = 0.0
            self.reset(attitude_deg[2])


def legacy_mixer(
    thrust: float, roll: float, pitch: float, yaw: float
) -> tuple[float, float, float, float]:
    """power_distribution_quadrotor.c (legacy): r = roll/2, p = pitch/2, then the X mix;
    if any motor exceeds 65535 all four come down by the same amount (torque is kept)."""
    if thrust <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    r = roll / 2.0
    p = pitch / 2.0
    m1 = thrust - r + p + yaw
    m2 = thrust - r - p - yaw
    m3 = thrust + r - p + yaw
    m4 = thrust + r + p - yaw
    top = max(m1, m2, m3, m4)
    if top > 65535.0:
        d = top - 65535.0
        m1 -= d
        m2 -= d
        m3 -= d
        m4 -= d
    return (
        m1 if m1 > 0.0 else 0.0,
        m2 if m2 > 0.0 else 0.0,
        m3 if m3 > 0.0 else 0.0,
        m4 if m4 > 0.0 else 0.0,
    )
