"""The PMW3901 optical flow sensor of the Flow deck v2 (docs/fake-crazyflie.md, the sensors)."""

from __future__ import annotations

import math
import random

from groundstation.sim.sensors.conventions import Rotation, Vec3

FLOW_NPIX = 35.0
"""Pixels across the PMW3901 array."""
FLOW_THETAPIX_RAD = 0.71674
"""2*sin(42 deg / 2): the firmware's angular field-of-view constant."""
FLOW_RES = 0.1
"""Pixels per count: the sensor reports about 10 counts per pixel of motion."""
FLOW_STD_COUNTS = 2.0
"""flowStdFixed: the firmware's assumed noise, also used as the fake's true noise."""
FLOW_MODEL_MIN_HEIGHT_M = 0.1
"""The firmware clamps its height to >= 0.1 m in the flow model; the fake does the same."""
FLOW_MIN_WORKING_DISTANCE_M = 0.08
"""PMW3901 minimum working distance: closer than this the image is defocused."""
FLOW_WALL_MIN_M = 0.08
"""A wall this close along the camera axis fills the view with an untrackable blur."""
FLOW_MOTION_VALID = 0xB0
"""motion register value the flow deck driver requires before queueing a measurement."""
_FLOW_MAX_TILT_COS = math.cos(math.radians(45.0))
_FLOW_DEFOCUSED_STD_COUNTS = 0.25
_FLOW_SQUAL_GOOD = 100.0
_FLOW_SQUAL_DEFOCUSED = 15.0
_FLOW_SQUAL_STD = 3.0

_INT16_MIN = -32768
_INT16_MAX = 32767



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

    __slots__ = ("_flow_std_counts", "_residual_x", "_residual_y")

    def __init__(self, noise_scale: float = 1.0) -> None:
        self._flow_std_counts = FLOW_STD_COUNTS * noise_scale
        self._residual_x = 0.0
        self._residual_y = 0.0
        """Sub-count motion not yet reported (counts): like a mouse sensor, the PMW3901
        accumulates motion between reads and reports whole counts, so slow motion comes out
        as an occasional count instead of none. Rounding each frame afresh would hide any
        speed below half a count per frame (0.15 m/s at 1.5 m), a dead zone that the
        onboard EKF and the host's position loop turn into a lateral limit cycle."""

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
        r22 = R[8]
        if dropout or r22 < _FLOW_MAX_TILT_COS or wall_hit_m < FLOW_WALL_MIN_M:
            self._residual_x = self._residual_y = 0.0
            return 0, 0, 0, 0
        gauss = rng.gauss
        if height_m < FLOW_MIN_WORKING_DISTANCE_M:
            self._residual_x = self._residual_y = 0.0
            delta_x = round(gauss(0.0, _FLOW_DEFOCUSED_STD_COUNTS))
            delta_y = round(gauss(0.0, _FLOW_DEFOCUSED_STD_COUNTS))
            squal = round(_FLOW_SQUAL_DEFOCUSED + gauss(0.0, _FLOW_SQUAL_STD))
            return delta_x, delta_y, min(max(squal, 0), 255), FLOW_MOTION_VALID
        h = height_m if height_m > FLOW_MODEL_MIN_HEIGHT_M else FLOW_MODEL_MIN_HEIGHT_M
        gain = dt_s * FLOW_NPIX / (FLOW_THETAPIX_RAD * FLOW_RES)
        std = self._flow_std_counts
        px = gain * (v_body[0] / h - omega_body_rad_s[1]) + gauss(0.0, std) + self._residual_x
        py = gain * (v_body[1] / h + omega_body_rad_s[0]) + gauss(0.0, std) + self._residual_y
        accpx = round(px)
        accpy = round(py)
        self._residual_x = px - accpx
        self._residual_y = py - accpy
        delta_x = min(max(-accpy, _INT16_MIN), _INT16_MAX)
        delta_y = min(max(-accpx, _INT16_MIN), _INT16_MAX)
        squal = round(_FLOW_SQUAL_GOOD + gauss(0.0, _FLOW_SQUAL_STD))
        return delta_x, delta_y, min(max(squal, 0), 255), FLOW_MOTION_VALID
