"""The paper's attitude laws (eqs 27–29) as an alternative onboard controller of the fake.

Selected with the param ``stabilizer.controller = 7`` (a simulator-only value; the real
firmware's are 0 auto, 1 PID, 2 Mellinger, 3 INDI, 4 Brescianini, 5 Lee). It replaces the
firmware's 500 Hz attitude and rate PID and its mixer: the laws of ``controllers.attitude``
turn the commanded attitude and collective thrust into body torques, and an inverse X mix
turns those into the four motor forces. A real Crazyflie would need a firmware app for this;
in simulation it lets the paper's whole cascade fly.
"""

from __future__ import annotations

import math

from controllers.attitude import AttitudeController, AttitudeReference
from controllers.types import VehicleModel, VehicleState
from groundstation.sim.firmware.setpoint import DISABLE, VELOCITY, Setpoint
from groundstation.sim.profiles import VehicleProfile

CONTROLLER_PAPER = 7
DT_S = 0.002


class PaperAttitude:
    """Onboard state of the paper's attitude cascade for one vehicle."""

    def __init__(self, profile: VehicleProfile) -> None:
        self.profile = profile
        model = VehicleModel(
            mass_kg=profile.mass_kg, inertia_kgm2=profile.inertia_kgm2, arm_m=profile.arm_m,
            thrust_max_per_motor_n=profile.thrust_max_per_motor_n,
        )
        self.law = AttitudeController(None, model)
        self.yaw_des_rad = 0.0
        self.arm = profile.arm_axis_m
        self.k_yaw = profile.thrust_to_torque_m

    def reset(self, yaw_rad: float) -> None:
        self.law.reset()
        self.yaw_des_rad = yaw_rad

    def motor_forces(
        self,
        sp: Setpoint,
        roll_des_legacy: tuple[float, float],
        actuator_thrust: float,
        rpy_rad: tuple[float, float, float],
        gyro_dps: tuple[float, float, float],
        f_avail_n: float,
        scales: tuple[float, float, float, float],
    ) -> tuple[list[float], list[float]]:
        """(motor commands, motor forces in N) for this 500 Hz tick.

        ``roll_des_legacy`` is (roll, legacy pitch) in degrees from the position loop, used
        when the setpoint leaves x/y to it, as the firmware's PID controller does.
        """
        thrust_cmd = sp.thrust if sp.mode_z == DISABLE else actuator_thrust
        if thrust_cmd <= 0.0:
            self.reset(rpy_rad[2])
            return [0.0] * 4, [0.0] * 4
        if sp.mode_x == DISABLE or sp.mode_y == DISABLE:
            roll_deg, pitch_legacy_deg = sp.roll_deg, sp.pitch_deg
        else:
            roll_deg, pitch_legacy_deg = roll_des_legacy
        if sp.mode_yaw == VELOCITY:
            self.yaw_des_rad += math.radians(sp.yaw_rate_dps) * DT_S
        else:
            self.yaw_des_rad = math.radians(sp.yaw_deg)
        ref = AttitudeReference(
            roll_rad=math.radians(roll_deg), pitch_rad=-math.radians(pitch_legacy_deg),
            yaw_rad=self.yaw_des_rad,
        )
        state = VehicleState(
            t_s=0.0, pos_m=(0.0, 0.0, 0.0), vel_mps=(0.0, 0.0, 0.0), rpy_rad=rpy_rad,
            rates_radps=tuple(math.radians(g) for g in gyro_dps),
        )
        out = self.law.update(state, ref, DT_S)
        k_cmd = self.profile.thrust_max_per_motor_n / 65535.0
        t4 = thrust_cmd * k_cmd  # per motor, before the torques
        rx = out.u2_nm / (4.0 * self.arm)
        ry = out.u3_nm / (4.0 * self.arm)
        rz = out.u4_nm / (4.0 * self.k_yaw)
        # inverse of the X mix in physics.py: τx = a(−f1 − f2 + f3 + f4),
        # τy = a(−f1 + f2 + f3 − f4), τz = k(−f1 + f2 − f3 + f4)
        wanted = (t4 - rx - ry - rz, t4 - rx + ry + rz, t4 + rx + ry - rz, t4 + rx - ry + rz)
        forces = [min(max(f, 0.0), f_avail_n) * sc for f, sc in zip(wanted, scales, strict=True)]
        cmds = [min(max(f, 0.0), f_avail_n) / k_cmd for f in wanted]
        return cmds, forces
