"""The firmware's default PID controller (controller_pid.c with position_controller_pid.c),
gains from platform_defaults_cf2.h.

The 100 Hz position/velocity cascade lives here; the 500 Hz attitude and rate loops and the
mixer run compiled in ``groundstation.sim.inner_loop`` on this object's ``ctl`` array.
Units are the firmware's: degrees, degrees per second, 16-bit motor commands. Pitch is in the
legacy sign (> 0 nose up) everywhere, as in the firmware.
"""

from __future__ import annotations

import math

import numpy as np

from groundstation.sim import inner_loop as il
from groundstation.sim.array_fields import array_field
from groundstation.sim.firmware.pid import Pid
from groundstation.sim.firmware.setpoint import ABS, DISABLE, Setpoint

POSITION_DT_S = 1.0 / 100.0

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


class PidController:
    """Position/velocity loops at 100 Hz; the attitude state shared with the inner loop."""

    roll_des = array_field("ctl", il.CTL_ROLL_DES, "desired roll (deg)")
    pitch_des = array_field("ctl", il.CTL_PITCH_DES, "desired pitch (deg, legacy sign)")
    yaw_des = array_field("ctl", il.CTL_YAW_DES, "desired yaw (deg)")
    actuator_thrust = array_field("ctl", il.CTL_ACTUATOR_THRUST, "thrust from the position loop")
    out_roll = array_field("ctl", il.CTL_OUT_ROLL, "roll output to the mixer")
    out_pitch = array_field("ctl", il.CTL_OUT_PITCH, "pitch output to the mixer")
    out_yaw = array_field("ctl", il.CTL_OUT_YAW, "yaw output to the mixer")
    out_thrust = array_field("ctl", il.CTL_OUT_THRUST, "thrust output to the mixer")

    def __init__(self, ctl: np.ndarray | None = None) -> None:
        """``ctl``: an array of ``il.N_CTL`` zeros to hold the attitude-loop state (the
        vehicle passes a slice of its own), else a new one."""
        self.ctl = np.zeros(il.N_CTL) if ctl is None else ctl
        self.gains = il.new_gains()
        self.pid_x = Pid(2.0, 0.0, 0.0, 5000.0, XY_VEL_MAX * VEL_MAX_OVERHEAD)
        self.pid_y = Pid(2.0, 0.0, 0.0, 5000.0, XY_VEL_MAX * VEL_MAX_OVERHEAD)
        self.pid_z = Pid(2.0, 0.5, 0.0, 5000.0, max(Z_VEL_MAX * VEL_MAX_OVERHEAD, 0.5))
        self.pid_vx = Pid(25.0, 1.0, 0.0, 5000.0, RP_LIMIT_DEG * RP_LIMIT_OVERHEAD)
        self.pid_vy = Pid(25.0, 1.0, 0.0, 5000.0, RP_LIMIT_DEG * RP_LIMIT_OVERHEAD)
        self.pid_vz = Pid(25.0, 15.0, 0.0, 5000.0)
        self.thrust_base = THRUST_BASE

    def rate_integral_out(self, axis: int) -> float:
        """pid.c's ``outI`` of a rate PID (``il.PID_ROLL_RATE`` …): ki times its integral, in
        the mixer's units and the firmware's signs (legacy pitch); the ``pid_rate.*_outI``
        log variables."""
        return self.gains.item(axis, 1) * self.ctl.item(2 * axis)

    def _position_pids(self) -> tuple[Pid, ...]:
        return (self.pid_x, self.pid_y, self.pid_z, self.pid_vx, self.pid_vy, self.pid_vz)

    def reset(self, yaw_deg: float = 0.0) -> None:
        self.ctl[:] = 0.0
        self.ctl[il.CTL_YAW_DES] = yaw_deg
        for pid in self._position_pids():
            pid.reset()

    def position_update(
        self,
        sp: Setpoint,
        pos: tuple[float, float, float],
        vel: tuple[float, float, float],
        yaw_deg: float,
    ) -> None:
        """position_controller_pid.c, run at 100 Hz in the yaw-aligned body frame."""
        if self.ctl[il.CTL_THRUST_ZERO]:
            # the firmware resets every PID while the output thrust is 0
            self.ctl[il.CTL_THRUST_ZERO] = 0.0
            for pid in self._position_pids():
                pid.reset()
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
            self.ctl[il.CTL_PITCH_DES] = -_clamp(pitch_raw, -RP_LIMIT_DEG, RP_LIMIT_DEG)
            self.ctl[il.CTL_ROLL_DES] = -_clamp(roll_raw, -RP_LIMIT_DEG, RP_LIMIT_DEG)
        if sp.mode_z != DISABLE:
            vz_sp = self.pid_z.update(sp.z, pos[2], dt) if sp.mode_z == ABS else sp.vz
            thrust = self.pid_vz.update(vz_sp, vel[2], dt) * THRUST_SCALE + self.thrust_base
            self.ctl[il.CTL_ACTUATOR_THRUST] = _clamp(max(thrust, THRUST_MIN), 0.0, 65535.0)
