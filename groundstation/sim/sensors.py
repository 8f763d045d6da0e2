"""Sensor models for the simulated Crazyflie 2.1 (doc sections 2.6, 3.1-3.4).

Everything here runs inside the 1 kHz simulation loop, which must run about 200x faster
than real time in CPython. That is why the hot paths use plain floats and ``math`` (no
numpy), return tuples instead of records, and draw randomness only from a
``random.Random`` passed in by the caller (same seed, same numbers).

Frames (project-wide): world x toward the wall, y left, z up; the floor is the plane
z = 0 and free space is z > 0. Body frame x forward, y left, z up. A wall is the solid
half-space x >= wall_x (``wall_x is None``: no wall). Orientation is the body->world
rotation matrix R as a row-major 9-tuple, so ``world = R @ body`` and the columns of R
are the body axes expressed in the world frame.

All rangers are modelled as ideal rays from the body origin (the deck offsets of a few
centimetres are ignored); the noise and the invalid codes are what the firmware logs.
"""

from __future__ import annotations

import math
import random

__all__ = [
    "FLOW_MIN_WORKING_DISTANCE_M",
    "FLOW_MODEL_MIN_HEIGHT_M",
    "FLOW_MOTION_VALID",
    "FLOW_NPIX",
    "FLOW_RES",
    "FLOW_STD_COUNTS",
    "FLOW_THETAPIX_RAD",
    "FLOW_WALL_MIN_M",
    "GRAVITY_MPS2",
    "MULTIRANGER_INVALID_MM",
    "PM_BATTERY",
    "PM_CRITICAL_V",
    "PM_LOW_POWER",
    "PM_LOW_VOLTAGE_V",
    "PM_SHUTDOWN",
    "RANGE_MAX_M",
    "RANGE_MIN_M",
    "ZRANGER_NO_TARGET_MM",
    "Battery",
    "FlowSensor",
    "Imu",
    "MultiRanger",
    "Rotation",
    "ZRanger",
    "down_ray_hits_m",
    "range_noise_std_m",
    "raycast_m",
]

Rotation = tuple[float, float, float, float, float, float, float, float, float]
"""Body->world rotation matrix, row-major (r00, r01, r02, r10, ..., r22)."""

Vec3 = tuple[float, float, float]

GRAVITY_MPS2 = 9.81
"""Gravity used to convert specific force to g (the brief fixes 9.81, not 9.80665)."""

# --- VL53L1x time-of-flight rangers (doc 3.2, 3.3) -------------------------------------
RANGE_MIN_M = 0.04
"""VL53L1x minimum range: closer targets give no valid reading."""
RANGE_MAX_M = 4.0
"""VL53L1x maximum range (long mode, dark): farther targets give no return."""
MULTIRANGER_INVALID_MM = 32767
"""What multiranger.c writes for any reading whose RangeStatus is not RANGE_VALID."""
ZRANGER_NO_TARGET_MM = 8190
"""No-target code for the down ranger; cflib maps >= 8000 to None, the EKF drops >= 5000."""

_RANGE_STD_A_M = 0.0025
_RANGE_STD_POINT_M = 2.5
_RANGE_STD_K = math.log(0.2 / 0.0025) / 1.5

# --- PMW3901 optical flow (doc 3.1, mm_flow.c since 2023) -------------------------------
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

# --- Power management (doc 2.7, 3.4; pm_stm32f4.c) --------------------------------------
PM_BATTERY = 0
PM_LOW_POWER = 3
PM_SHUTDOWN = 4
PM_LOW_VOLTAGE_V = 3.2
PM_CRITICAL_V = 3.0
_PM_TIMEOUT_S = 5.0

_LIPO_TABLE_V = (3.00, 3.78, 3.83, 3.87, 3.89, 3.92, 3.96, 4.00, 4.04, 4.10)
"""Firmware bat671723HS25C table: voltage at 0 %, 10 %, ..., 90 %."""
_OCV_TABLE_V = (*_LIPO_TABLE_V, 4.20)
"""OCV at SoC 0.0, 0.1, ..., 1.0: the firmware table extended with 4.2 V when full."""

_INT16_MIN = -32768
_INT16_MAX = 32767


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
    """Multi-ranger deck: five VL53L1x along +x_b, -x_b, +z_b, +y_b, -y_b (doc 3.3).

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


ZRANGER_CONE_HALF_RAD = math.radians(7.5)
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
    """Down-looking VL53L1x on the Flow deck v2 (doc 3.2).

    The floor reads as the firmware's cone model has it, z / cos(max(0, tilt − 7.5°)): the
    sensor reports the nearest surface in its field of view, not the point on its axis, and
    the EKF inverts exactly this, so a tilted vehicle (the perch: θ = 1 rad) keeps an
    unbiased height. The wall is ray-cast along −z_b (nose-up near it, the ray meets the
    wall first), and the nearer return wins. The noise is the VL53L1x curve times
    ``noise_scale`` (1 = nominal). Called at 40 Hz.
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
        d = zranger_distance_m(x, z, R, wall_x)
        if d > RANGE_MAX_M:
            return ZRANGER_NO_TARGET_MM
        reading_m = d + rng.gauss(0.0, range_noise_std_m(d) * self._noise_scale)
        if reading_m <= 0.0:
            return 0
        return round(reading_m * 1000.0)


class FlowSensor:
    """PMW3901 on the Flow deck v2, generated from the firmware's own model (doc 3.1).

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


class Imu:
    """BMI088 accelerometer (g) and gyro (deg/s): white noise and a constant bias.

    The bias is drawn once per instance (a given airframe keeps its offsets for a flight)
    from the rng passed to the constructor. The samples themselves are taken at 500 Hz in
    the compiled inner loop (``groundstation.sim.inner_loop.run_ticks``), which reads these
    parameters: acc = specific force / g + bias + noise (resting on the floor +1 g on z, in
    free fall 0), gyro = body rate in deg/s + bias + noise.
    """

    __slots__ = ("_acc_bias_g", "_acc_noise_g", "_gyro_bias_dps", "_gyro_noise_dps")

    def __init__(
        self,
        rng: random.Random,
        acc_noise_g: float = 0.005,
        acc_bias_std_g: float = 0.002,
        gyro_noise_dps: float = 0.1,
        gyro_bias_std_dps: float = 0.05,
        noise_scale: float = 1.0,
    ) -> None:
        """``noise_scale`` multiplies both white-noise levels (not the biases); 1 = nominal."""
        g = rng.gauss
        self._acc_bias_g: Vec3 = (
            g(0.0, acc_bias_std_g),
            g(0.0, acc_bias_std_g),
            g(0.0, acc_bias_std_g),
        )
        self._gyro_bias_dps: Vec3 = (
            g(0.0, gyro_bias_std_dps),
            g(0.0, gyro_bias_std_dps),
            g(0.0, gyro_bias_std_dps),
        )
        self._acc_noise_g = acc_noise_g * noise_scale
        self._gyro_noise_dps = gyro_noise_dps * noise_scale

    @property
    def acc_bias_g(self) -> Vec3:
        """The constant accelerometer bias of this instance (for tests and diagnostics)."""
        return self._acc_bias_g

    @property
    def gyro_bias_dps(self) -> Vec3:
        """The constant gyro bias of this instance (for tests and diagnostics)."""
        return self._gyro_bias_dps

    @property
    def acc_noise_g(self) -> float:
        """White-noise standard deviation of each accelerometer axis (g)."""
        return self._acc_noise_g

    @property
    def gyro_noise_dps(self) -> float:
        """White-noise standard deviation of each gyro axis (deg/s)."""
        return self._gyro_noise_dps


class Battery:
    """Single LiPo cell under load, doc 3.4: V = OCV(SoC) - R*I + noise.

    I = 0.24 A + 7.4 A/N * total thrust while the motors spin (fit to Bitcraze's bench
    data), 0.05 A idle. This gives ~0.45 V of sag at hover, which matters because the
    firmware's thrust compensation and ``pm.vbat``-based tests see the loaded voltage.
    ``pm_state`` mirrors pm_stm32f4.c: low power after 5 s below the low threshold
    (recovers if the voltage comes back), shutdown after 5 s below critical (latched).
    Called at 1 kHz.
    """

    __slots__ = (
        "_capacity_as",
        "_crit_since_s",
        "_low_since_s",
        "_noise_v",
        "_resistance_ohm",
        "_rng",
        "_shutdown",
        "_soc",
        "_vbat_v",
    )

    IDLE_CURRENT_A = 0.05
    BASE_CURRENT_A = 0.24
    CURRENT_PER_THRUST_A_PER_N = 7.4

    def __init__(
        self,
        rng: random.Random,
        capacity_ah: float = 0.25,
        resistance_ohm: float = 0.18,
        soc: float = 1.0,
        noise_v: float = 0.01,
        noise_scale: float = 1.0,
    ) -> None:
        """``noise_scale`` multiplies the voltage noise ``noise_v``; 1 = nominal."""
        self._rng = rng
        self._capacity_as = capacity_ah * 3600.0
        self._resistance_ohm = resistance_ohm
        self._soc = min(max(soc, 0.0), 1.0)
        self._noise_v = noise_v * noise_scale
        self._vbat_v = self.ocv_v - resistance_ohm * self.IDLE_CURRENT_A
        self._low_since_s: float | None = None
        self._crit_since_s: float | None = None
        self._shutdown = False

    @property
    def soc(self) -> float:
        """State of charge, 0..1."""
        return self._soc

    @property
    def ocv_v(self) -> float:
        """Open-circuit voltage: piecewise linear over the firmware table, 4.2 V full."""
        s10 = self._soc * 10.0
        i = int(s10)
        if i >= 10:
            return _OCV_TABLE_V[10]
        v0 = _OCV_TABLE_V[i]
        return v0 + (_OCV_TABLE_V[i + 1] - v0) * (s10 - i)

    @property
    def vbat_v(self) -> float:
        """Loaded terminal voltage (``pm.vbat``), noise included, as of the last step."""
        return self._vbat_v

    def step(self, total_thrust_n: float, dt_s: float, extra_sag_v: float = 0.0) -> None:
        """Drain the cell for dt at the current this thrust draws and resample vbat.

        ``extra_sag_v`` lets scenarios model a tired or cold cell without a new class.
        """
        if total_thrust_n > 0.0:
            current_a = self.BASE_CURRENT_A + self.CURRENT_PER_THRUST_A_PER_N * total_thrust_n
        else:
            current_a = self.IDLE_CURRENT_A
        soc = self._soc - current_a * dt_s / self._capacity_as
        self._soc = soc if soc > 0.0 else 0.0
        self._vbat_v = (
            self.ocv_v
            - self._resistance_ohm * current_a
            - extra_sag_v
            + self._rng.gauss(0.0, self._noise_v)
        )

    def level_percent(self) -> int:
        """``pm.batteryLevel``: pmBatteryChargeFromVoltage(vbat) * 10, on loaded voltage."""
        v = self._vbat_v
        if v < _LIPO_TABLE_V[0]:
            return 0
        if v > _LIPO_TABLE_V[9]:
            return 90
        charge = 0
        while v > _LIPO_TABLE_V[charge]:
            charge += 1
        return charge * 10

    def pm_state(self, low_voltage_v: float, critical_v: float, now_s: float) -> int:
        """``pm.state``: 0 battery, 3 low power, 4 shutdown (5 s persistence each).

        Like the firmware, the "since" timestamps are refreshed whenever the voltage is
        above the threshold at a call, so the caller's call rate is the polling rate
        (the firmware polls every 100 ms).
        """
        if self._shutdown:
            return PM_SHUTDOWN
        v = self._vbat_v
        if self._low_since_s is None or v > low_voltage_v:
            self._low_since_s = now_s
        if self._crit_since_s is None or v > critical_v:
            self._crit_since_s = now_s
        if now_s - self._crit_since_s > _PM_TIMEOUT_S:
            self._shutdown = True
            return PM_SHUTDOWN
        if now_s - self._low_since_s > _PM_TIMEOUT_S:
            return PM_LOW_POWER
        return PM_BATTERY
