"""The VL53L1x time-of-flight rangers: the Multi-ranger deck's five and the Flow deck's down one.

All are modelled as ideal rays from the body origin (the deck offsets of a few centimetres
are ignored) against the floor z = 0 and the wall, the solid half-space x >= wall_x; the
noise and the invalid codes are what the firmware logs (docs/fake-crazyflie.md, the sensors).
"""

from __future__ import annotations

import math
import random

from groundstation.sim import sensors_kernel as sk
from groundstation.sim.sensors.conventions import Rotation

RANGE_MIN_M = 0.04
"""VL53L1x minimum range: closer targets give no valid reading."""
RANGE_MAX_M = sk.RANGE_MAX_M
"""VL53L1x maximum range (long mode, dark): farther targets give no return."""
MULTIRANGER_INVALID_MM = 32767
"""What multiranger.c writes for any reading whose RangeStatus is not RANGE_VALID."""
ZRANGER_NO_TARGET_MM = sk.ZRANGER_NO_TARGET_MM
"""No-target code for the down ranger; cflib maps >= 8000 to None, the EKF drops >= 5000."""

_RANGE_STD_A_M = sk.RANGE_STD_A_M
_RANGE_STD_POINT_M = sk.RANGE_STD_POINT_M
_RANGE_STD_K = sk.RANGE_STD_K


def range_noise_std_m(distance_m: float) -> float:
    """VL53L1x noise std (m) at a distance, the curve zranger2.c feeds to the EKF.

    std(d) = 0.0025 * (1 + exp(k * (d - 2.5))), k = ln(0.2 / 0.0025) / 1.5, so 2.5 mm
    up close, 5 mm at 2.5 m and 0.2 m at 4 m. The exponent is capped so that absurd
    distances (a ray to infinity) cannot overflow.
    """
    arg = _RANGE_STD_K * (distance_m - _RANGE_STD_POINT_M)
    if arg > 50.0:
        arg = 50.0
    return _RANGE_STD_A_M * (1.0 + math.exp(arg))


def raycast_m(
    ox: float,
    oy: float,
    oz: float,
    dx: float,
    dy: float,
    dz: float,
    wall_x: float | None,
) -> float:
    """Distance along a unit ray to the nearest of the floor (z = 0) and wall (x = wall_x).

    The floor can only be hit by a descending ray and the wall only by a ray heading
    toward +x, so each plane costs one division at most. An origin already below the
    floor or inside the wall (penetration during a crash or a hard perch) reads 0, which
    is what a ranger pressed against a surface reports. ``math.inf`` means no hit.
    ``oy`` and ``dy`` are unused (both planes are parallel to y) but kept so call sites
    read like a real ray cast.
    """
    if oz < 0.0:
        return 0.0
    best = math.inf
    if dz < 0.0:
        best = -oz / dz
    if wall_x is not None:
        if ox > wall_x:
            return 0.0
        if dx > 0.0:
            t = (wall_x - ox) / dx
            if t < best:
                best = t
    return best


def down_ray_hits_m(
    x: float, y: float, z: float, R: Rotation, wall_x: float | None
) -> tuple[float, float]:
    """(nearest hit, wall hit) along -z_b, in m, for the Flow deck's camera and ranger.

    The caller feeds the first value to ``FlowSensor.measure`` as ``height_m`` and the
    second as ``wall_hit_m``; both share one ray so they are computed together. The wall
    value is ``math.inf`` when the down ray does not reach the wall.
    """
    dx = -R[2]
    dz = -R[8]
    nearest = raycast_m(x, y, z, dx, -R[5], dz, wall_x)
    if wall_x is None:
        return nearest, math.inf
    if x > wall_x:
        return nearest, 0.0
    wall = (wall_x - x) / dx if dx > 0.0 else math.inf
    return nearest, wall


class MultiRanger:
    """Multi-ranger deck: five VL53L1x along +x_b, -x_b, +z_b, +y_b, -y_b.

    Stateless but for its noise scale (the VL53L1x noise curve times ``noise_scale``, 1 =
    nominal); the class exists so the simulator can swap or configure decks. Called at
    10 Hz by the caller, like multiranger.c.
    """

    __slots__ = ("_noise_scale",)

    def __init__(self, noise_scale: float = 1.0) -> None:
        self._noise_scale = noise_scale

    def measure(
        self,
        x: float,
        y: float,
        z: float,
        R: Rotation,
        wall_x: float | None,
        rng: random.Random,
        dropout: bool,
    ) -> tuple[int, int, int, int, int]:
        """(front, back, up, left, right) in uint16 mm, as ``range.*`` logs them.

        True distance beyond 4 m is no return; otherwise reading = d + N(0, std(d)) and a
        reading outside [0.04, 4.0] m, or any reading during a dropout, is 32767, the
        driver's invalid code.
        """
        if dropout:
            inv = MULTIRANGER_INVALID_MM
            return inv, inv, inv, inv, inv
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
        k = self._noise_scale
        front = _ranger_mm(raycast_m(x, y, z, r00, r10, r20, wall_x), rng, k)
        back = _ranger_mm(raycast_m(x, y, z, -r00, -r10, -r20, wall_x), rng, k)
        up = _ranger_mm(raycast_m(x, y, z, r02, r12, r22, wall_x), rng, k)
        left = _ranger_mm(raycast_m(x, y, z, r01, r11, r21, wall_x), rng, k)
        right = _ranger_mm(raycast_m(x, y, z, -r01, -r11, -r21, wall_x), rng, k)
        return front, back, up, left, right


def _ranger_mm(distance_m: float, rng: random.Random, noise_scale: float = 1.0) -> int:
    """One multi-ranger reading in mm from a true distance, or the invalid code."""
    if distance_m > RANGE_MAX_M:
        return MULTIRANGER_INVALID_MM
    reading_m = distance_m + rng.gauss(0.0, range_noise_std_m(distance_m) * noise_scale)
    if reading_m < RANGE_MIN_M or reading_m > RANGE_MAX_M:
        return MULTIRANGER_INVALID_MM
    return round(reading_m * 1000.0)


ZRANGER_CONE_HALF_RAD = sk.ZRANGER_CONE_HALF_RAD
"""The part of the VL53L1x's 27° field of view whose nearest return wins (mm_tof.c's 7.5°)."""


def zranger_distance_m(x: float, z: float, R: Rotation, wall_x: float | None) -> float:
    """True distance the down ranger reports: the floor by the cone model, the wall along
    the axis ray, whichever is nearer (``math.inf``: nothing within reach)."""
    if z < 0.0:
        return 0.0
    r22 = R[8]
    floor = math.inf
    if r22 > 0.0:
        cone = math.acos(r22 if r22 < 1.0 else 1.0) - ZRANGER_CONE_HALF_RAD
        floor = z / math.cos(cone) if cone > 0.0 else z
    wall = raycast_m(x, 0.0, z, -R[2], -R[5], 1.0, wall_x)  # dz > 0: the wall only
    return wall if wall < floor else floor


class ZRanger:
    """Down-looking VL53L1x on the Flow deck v2 (docs/fake-crazyflie.md, the sensors).

    The floor reads as the firmware's cone model has it, z / cos(max(0, tilt − 7.5°)): the
    sensor reports the nearest surface in its field of view, not the point on its axis, and
    the EKF inverts exactly this, so a tilted vehicle (the perch: θ = 1 rad) keeps an
    unbiased height. The wall is ray-cast along −z_b (nose-up near it, the ray meets the
    wall first), and the nearer return wins. The noise is the VL53L1x curve times
    ``noise_scale`` (1 = nominal). Called at 40 Hz; the arithmetic is compiled
    (``sensors_kernel``), where the fake's loop runs it from the physics state.
    """

    __slots__ = ("_noise_scale",)

    def __init__(self, noise_scale: float = 1.0) -> None:
        self._noise_scale = noise_scale

    def measure(
        self,
        x: float,
        y: float,
        z: float,
        R: Rotation,
        wall_x: float | None,
        rng: random.Random,
        dropout: bool,
    ) -> int:
        """``range.zrange`` in uint16 mm: nearest hit + N(0, std(d)), clamped at 0.

        No return within 4 m, or a dropout, gives 8190 (cflib: None; EKF: ignored).
        """
        if dropout:
            return ZRANGER_NO_TARGET_MM
        d = sk.zranger_distance_m(float(x), float(z), float(R[2]), float(R[5]), float(R[8]),
                                  wall_x is not None, 0.0 if wall_x is None else float(wall_x))
        if d > RANGE_MAX_M:
            return ZRANGER_NO_TARGET_MM
        return sk.zranger_reading_mm(d, self._noise_scale, rng.gauss(0.0, 1.0))

    @property
    def noise_scale(self) -> float:
        """The VL53L1x noise curve's multiplier (1 = nominal)."""
        return self._noise_scale
