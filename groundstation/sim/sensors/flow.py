"""The PMW3901 optical flow sensor of the Flow deck v2 (docs/fake-crazyflie.md, the sensors)."""

from __future__ import annotations

import math
import random

import numpy as np

from groundstation.sim import sensors_kernel as sk
from groundstation.sim.sensors.conventions import Rotation, Vec3
from groundstation.sim.sensors_kernel import (
    FLOW_MIN_WORKING_DISTANCE_M,
    FLOW_MODEL_MIN_HEIGHT_M,
    FLOW_MOTION_VALID,
    FLOW_NPIX,
    FLOW_RES,
    FLOW_STD_COUNTS,
    FLOW_THETAPIX_RAD,
    FLOW_WALL_MIN_M,
)

__all__ = [
    "FLOW_MIN_WORKING_DISTANCE_M",
    "FLOW_MODEL_MIN_HEIGHT_M",
    "FLOW_MOTION_VALID",
    "FLOW_NPIX",
    "FLOW_RES",
    "FLOW_STD_COUNTS",
    "FLOW_THETAPIX_RAD",
    "FLOW_WALL_MIN_M",
    "FlowSensor",
]


class FlowSensor:
    """PMW3901 on the Flow deck v2, generated from the firmware's own model.

    The true flow at the image centre is v_perp / d - omega, where d is the distance
    along the camera axis to whatever surface it sees. For the floor d = z / R22, so this
    equals the firmware's v_b * R22 / z exactly and the EKF inverts it without bias at any
    tilt. The caller passes d (the un-noised down-ray distance from ``down_ray_hits_m``)
    as ``height_m``; like the firmware the fake clamps it at 0.1 m.

    Wall check: the caller passes ``wall_hit_m`` (second value of ``down_ray_hits_m``)
    instead of the sensor ray-casting itself, because the caller already casts the down
    ray for the ZRanger and ``measure`` does not know the position.

    ``noise_scale`` multiplies the true flow noise (``FLOW_STD_COUNTS``, 1 = nominal); the
    firmware keeps assuming the nominal one.

    Called at 100 Hz with dt = 0.01 s, like flowdeck_v1v2.c.
    """

    __slots__ = ("f",)

    def __init__(self, noise_scale: float = 1.0) -> None:
        self.f = np.zeros(sk.N_F)
        """The state the compiled frame updates (``sensors_kernel.F_*``): the true noise
        (counts) and the sub-count motion not yet reported (counts). Like a mouse sensor,
        the PMW3901 accumulates motion between reads and reports whole counts, so slow
        motion comes out as an occasional count instead of none. Rounding each frame afresh
        would hide any speed below half a count per frame (0.15 m/s at 1.5 m), a dead zone
        that the onboard EKF and the host's position loop turn into a lateral limit
        cycle."""
        self.f[sk.F_STD_COUNTS] = FLOW_STD_COUNTS * noise_scale

    def measure(
        self,
        v_body: Vec3,
        omega_body_rad_s: Vec3,
        height_m: float,
        R: Rotation,
        dt_s: float,
        rng: random.Random,
        dropout: bool,
        wall_hit_m: float = math.inf,
    ) -> tuple[int, int, int, int]:
        """(deltaX, deltaY, squal, motion) as ``motion.*`` logs them.

        Invalid (0, 0, 0, 0): dropout, tilt > 45 deg, or the wall within 0.08 m along the
        camera axis. Closer than 0.08 m to the surface (sitting on the floor) the image
        is defocused: the sensor still flags motion 0xB0 but reports near-zero deltas
        (rounded N(0, 0.25) counts) and a low squal, so the estimator sees zero velocity
        while landed instead of losing flow. Otherwise accpx/accpy = model + N(0, 2)
        counts, deltaX = -accpy, deltaY = -accpx, int16-clamped, squal ~ 100.
        """
        if dropout or R[8] < sk.FLOW_MAX_TILT_COS or wall_hit_m < FLOW_WALL_MIN_M:
            self.f[sk.F_RESIDUAL_X] = self.f[sk.F_RESIDUAL_Y] = 0.0
            return 0, 0, 0, 0
        g = rng.gauss
        z1, z2, z3 = g(0.0, 1.0), g(0.0, 1.0), g(0.0, 1.0)
        dx, dy, squal = sk.flow_drawn(
            self.f, float(v_body[0]), float(v_body[1]), float(omega_body_rad_s[0]),
            float(omega_body_rad_s[1]), float(height_m), float(dt_s), z1, z2, z3,
        )
        return dx, dy, squal, FLOW_MOTION_VALID
