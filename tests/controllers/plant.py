"""Pure-numpy plants for the controller tests: no simulator, so a failure points at the law."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers.types import Command, VehicleModel, VehicleState


@dataclass
class PointMass:
    """A point mass whose attitude follows the command at once (ideal inner loop).

    ``thrust_gain`` scales the true thrust map (1.2 = motors 20 % stronger than the model
    says); ``bias_mps2`` is an unknown constant acceleration (wind, a mis-set mass's weight).
    """

    mass_kg: float = 0.032
    thrust_gain: float = 1.0
    bias_mps2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    drag_nspm: tuple[float, float, float] = (0.01, 0.01, 0.012)
    pos_m: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    vel_mps: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw_rad: float = 0.0
    t_s: float = 0.0
    g_mps2: float = 9.81
    model: VehicleModel = field(default_factory=VehicleModel)
    roll_rad: float = 0.0
    pitch_rad: float = 0.0

    def state(self, noise_pos_m: float = 0.0, noise_vel_mps: float = 0.0,
              rng: np.random.Generator | None = None) -> VehicleState:
        pos = self.pos_m.copy()
        vel = self.vel_mps.copy()
        if rng is not None:
            pos += rng.normal(0.0, noise_pos_m, 3)
            vel += rng.normal(0.0, noise_vel_mps, 3)
        return VehicleState(self.t_s, pos, vel, np.array([self.roll_rad, self.pitch_rad,
                                                          self.yaw_rad]))

    def step(self, cmd: Command, dt_s: float) -> None:
        u1 = self.model.u1_from_cmd(cmd.thrust) * self.thrust_gain
        phi = math.radians(cmd.roll_deg)
        theta = math.radians(cmd.pitch_deg)
        psi = self.yaw_rad
        cphi, sphi = math.cos(phi), math.sin(phi)
        cth, sth = math.cos(theta), math.sin(theta)
        cps, sps = math.cos(psi), math.sin(psi)
        a = (u1 / self.mass_kg) * np.array(
            [cphi * sth * cps + sphi * sps, cphi * sth * sps - sphi * cps, cphi * cth]
        )
        a[2] -= self.g_mps2
        a -= np.asarray(self.drag_nspm) * self.vel_mps / self.mass_kg
        a += self.bias_mps2
        self.pos_m = self.pos_m + self.vel_mps * dt_s + 0.5 * a * dt_s * dt_s
        self.vel_mps = self.vel_mps + a * dt_s
        self.yaw_rad += -math.radians(cmd.yawrate_dps) * dt_s  # cflib yaw rate is CW-positive
        self.roll_rad, self.pitch_rad = phi, theta
        self.t_s += dt_s
