"""The fake's 100 Hz sensors, compiled: the Flow deck's frame, the battery, and the stream of
standard normal samples they draw from.

``sensors.flow.FlowSensor`` and ``sensors.battery.Battery`` are the documented models (their
docstrings give them); their state lives in small float64 arrays (``F_*``, ``B_*``) that
these kernels update in place, so that the fake's 100 Hz loop runs both devices in one call
(``sensors_100hz``) while the Python objects stay thin views.

Random numbers: the sensors draw from ``random.Random.gauss``'s sequence (``mu + z·sigma``
with ``z`` the Box–Muller pair of two ``random()`` calls, as CPython computes it).
``sensors.gauss_stream.GaussStream`` draws that sequence of ``z`` ahead in blocks
(``fill_gauss``) and every consumer, compiled or not, takes the next one: the same numbers
in the same order as when each called ``gauss``.

Bit for bit: the formulas are the Python ones in the same order, ``fastmath`` off, and
``math``'s functions resolve to the same C library as CPython's; Python's ``round`` (half to
even) is ``np.rint``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

F_STD_COUNTS, F_RESIDUAL_X, F_RESIDUAL_Y = 0, 1, 2
N_F = 3
B_SOC, B_VBAT, B_CAPACITY_AS, B_RESISTANCE, B_NOISE_V = 0, 1, 2, 3, 4
N_B = 5

# the Flow deck v2's PMW3901 (sensors.flow)
FLOW_NPIX = 35.0  # pixels across the PMW3901 array
FLOW_THETAPIX_RAD = 0.71674  # 2*sin(42 deg / 2): the firmware's angular field-of-view constant
FLOW_RES = 0.1  # pixels per count: about 10 counts per pixel of motion
FLOW_STD_COUNTS = 2.0  # flowStdFixed: the firmware's assumed noise, also the fake's true noise
FLOW_MODEL_MIN_HEIGHT_M = 0.1  # the firmware clamps its height to >= 0.1 m in the flow model
FLOW_MIN_WORKING_DISTANCE_M = 0.08  # PMW3901 minimum working distance: closer is defocused
FLOW_WALL_MIN_M = 0.08  # a wall this close along the camera axis: an untrackable blur
FLOW_MOTION_VALID = 0xB0  # the motion register value the deck driver requires
FLOW_MAX_TILT_COS = math.cos(math.radians(45.0))
FLOW_DEFOCUSED_STD_COUNTS = 0.25
FLOW_SQUAL_GOOD = 100.0
FLOW_SQUAL_DEFOCUSED = 15.0
FLOW_SQUAL_STD = 3.0
_INT16_MIN = -32768
_INT16_MAX = 32767
FLOW_DRAWS = 3
"""Normal samples one flow frame draws (none when invalid)."""

# the LiPo cell (sensors.battery)
IDLE_CURRENT_A = 0.05
BASE_CURRENT_A = 0.24
CURRENT_PER_THRUST_A_PER_N = 7.4
LIPO_TABLE_V = (3.00, 3.78, 3.83, 3.87, 3.89, 3.92, 3.96, 4.00, 4.04, 4.10)
"""Firmware bat671723HS25C table: voltage at 0 %, 10 %, ..., 90 %."""
OCV_TABLE_V = (*LIPO_TABLE_V, 4.20)
"""OCV at SoC 0.0, 0.1, ..., 1.0: the firmware table extended with 4.2 V when full."""

# the VL53L1x rangers (sensors.rangers)
RANGE_MAX_M = 4.0  # long mode, dark: farther targets give no return
ZRANGER_NO_TARGET_MM = 8190
ZRANGER_CONE_HALF_RAD = math.radians(7.5)
RANGE_STD_A_M = 0.0025
RANGE_STD_POINT_M = 2.5
RANGE_STD_K = math.log(0.2 / 0.0025) / 1.5

DRAWS_100HZ = FLOW_DRAWS + 1
"""Most normal samples ``sensors_100hz`` takes from the stream."""

_TWOPI = 2.0 * math.pi
_JIT = {"cache": True, "fastmath": False, "error_model": "numpy"}


@njit(**_JIT)
def _uniform(w, i):  # pragma: no cover - compiled
    """``random.Random.random()`` from its two 32-bit Mersenne Twister words ``w[i]``,
    ``w[i + 1]``: (a·2²⁶ + b)·2⁻⁵³ with a = w[i] >> 5, b = w[i + 1] >> 6."""
    a = w[i] >> 5
    b = w[i + 1] >> 6
    return (a * 67108864.0 + b) * (1.0 / 9007199254740992.0)


@njit(**_JIT)
def fill_gauss(z, start, w):  # pragma: no cover - compiled
    """``z[start:]`` from the generator's 32-bit words ``w`` (four per pair), as
    ``random.Random.gauss`` makes its pairs from two ``random()`` calls u0, u1:
    x2pi = u0·2π, g2rad = √(−2·ln(1 − u1)), then cos(x2pi)·g2rad, sin(x2pi)·g2rad."""
    for k in range(w.size // 4):
        x2pi = _uniform(w, 4 * k) * _TWOPI
        g2rad = math.sqrt(-2.0 * math.log(1.0 - _uniform(w, 4 * k + 2)))
        z[start + 2 * k] = math.cos(x2pi) * g2rad
        z[start + 2 * k + 1] = math.sin(x2pi) * g2rad


# -- the flow deck (sensors.flow.FlowSensor.measure) -------------------------------------------
@njit(**_JIT)
def _flow_drawn(f, vbx, vby, wx, wy, height_m, dt_s, z1, z2, z3):  # pragma: no cover
    """The frame of a valid view, from its three normal samples: (deltaX, deltaY, squal)."""
    if height_m < FLOW_MIN_WORKING_DISTANCE_M:
        f[F_RESIDUAL_X] = 0.0
        f[F_RESIDUAL_Y] = 0.0
        delta_x = int(np.rint(0.0 + z1 * FLOW_DEFOCUSED_STD_COUNTS))
        delta_y = int(np.rint(0.0 + z2 * FLOW_DEFOCUSED_STD_COUNTS))
        squal = int(np.rint(FLOW_SQUAL_DEFOCUSED + (0.0 + z3 * FLOW_SQUAL_STD)))
        return delta_x, delta_y, min(max(squal, 0), 255)
    h = height_m if height_m > FLOW_MODEL_MIN_HEIGHT_M else FLOW_MODEL_MIN_HEIGHT_M
    gain = dt_s * FLOW_NPIX / (FLOW_THETAPIX_RAD * FLOW_RES)
    std = f[F_STD_COUNTS]
    px = gain * (vbx / h - wy) + (0.0 + z1 * std) + f[F_RESIDUAL_X]
    py = gain * (vby / h + wx) + (0.0 + z2 * std) + f[F_RESIDUAL_Y]
    accpx = int(np.rint(px))
    accpy = int(np.rint(py))
    f[F_RESIDUAL_X] = px - accpx
    f[F_RESIDUAL_Y] = py - accpy
    delta_x = min(max(-accpy, _INT16_MIN), _INT16_MAX)
    delta_y = min(max(-accpx, _INT16_MIN), _INT16_MAX)
    squal = int(np.rint(FLOW_SQUAL_GOOD + (0.0 + z3 * FLOW_SQUAL_STD)))
    return delta_x, delta_y, min(max(squal, 0), 255)


@njit(**_JIT)
def flow_drawn(f, vbx, vby, wx, wy, height_m, dt_s, z1, z2, z3):  # pragma: no cover
    """Entry point of ``_flow_drawn`` for ``FlowSensor.measure``."""
    return _flow_drawn(f, vbx, vby, wx, wy, height_m, dt_s, z1, z2, z3)


# -- the battery (sensors.battery.Battery.step) ------------------------------------------------
@njit(**_JIT)
def _ocv_v(soc):  # pragma: no cover - compiled
    s10 = soc * 10.0
    i = int(s10)
    if i >= 10:
        return OCV_TABLE_V[10]
    v0 = OCV_TABLE_V[i]
    return v0 + (OCV_TABLE_V[i + 1] - v0) * (s10 - i)


@njit(**_JIT)
def ocv_v(soc):  # pragma: no cover - compiled
    """Open-circuit voltage at a state of charge (``Battery.ocv_v``)."""
    return _ocv_v(soc)


@njit(**_JIT)
def _battery_step(b, total_thrust_n, dt_s, extra_sag_v, z):  # pragma: no cover - compiled
    if total_thrust_n > 0.0:
        current_a = BASE_CURRENT_A + CURRENT_PER_THRUST_A_PER_N * total_thrust_n
    else:
        current_a = IDLE_CURRENT_A
    soc = b[B_SOC] - current_a * dt_s / b[B_CAPACITY_AS]
    b[B_SOC] = soc if soc > 0.0 else 0.0
    b[B_VBAT] = (
        _ocv_v(b[B_SOC])
        - b[B_RESISTANCE] * current_a
        - extra_sag_v
        + (0.0 + z * b[B_NOISE_V])
    )


@njit(**_JIT)
def battery_step(b, total_thrust_n, dt_s, extra_sag_v, z):  # pragma: no cover - compiled
    """``Battery.step`` with its normal sample ``z``."""
    _battery_step(b, total_thrust_n, dt_s, extra_sag_v, z)


# -- both at 100 Hz (firmware.loops.loop_100hz) ------------------------------------------------
@njit(**_JIT)
def sensors_100hz(s, p, f, b, z, at, dropout, extra_sag_v):  # pragma: no cover - compiled
    """The flow frame (the down ray from the body origin against the floor and the wall,
    the body velocity and rates from the physics state ``s``, the scene from its parameters
    ``p``) then the battery step at the thrust of ``s``, dt = 0.01 s, drawing from ``z`` at
    ``at[0]`` (at most ``DRAWS_100HZ``). Returns (deltaX, deltaY, squal, motion)."""
    j = at[0]
    qw, qx, qy, qz = s[6], s[7], s[8], s[9]
    # physics.RigidBodyPhysics.rotation
    r0 = 1 - 2 * (qy * qy + qz * qz)
    r1 = 2 * (qx * qy - qw * qz)
    r2 = 2 * (qx * qz + qw * qy)
    r3 = 2 * (qx * qy + qw * qz)
    r4 = 1 - 2 * (qx * qx + qz * qz)
    r6 = 2 * (qx * qz - qw * qy)
    r7 = 2 * (qy * qz + qw * qx)
    r8 = 1 - 2 * (qx * qx + qy * qy)
    x, zpos = s[0], s[2]
    has_wall = p[20] != 0.0  # physics_kernel.PARAM_HAS_WALL
    wall_x = p[19]  # physics_kernel.PARAM_WALL_X
    # sensors.rangers.down_ray_hits_m (raycast_m along -z_b)
    dx = -r2
    dz = -r8
    if zpos < 0.0:
        nearest = 0.0
    else:
        nearest = math.inf
        if dz < 0.0:
            nearest = -zpos / dz
        if has_wall:
            if x > wall_x:
                nearest = 0.0
            elif dx > 0.0:
                t = (wall_x - x) / dx
                if t < nearest:
                    nearest = t
    if not has_wall:
        wall_hit = math.inf
    elif x > wall_x:
        wall_hit = 0.0
    else:
        wall_hit = (wall_x - x) / dx if dx > 0.0 else math.inf
    if dropout or r8 < FLOW_MAX_TILT_COS or wall_hit < FLOW_WALL_MIN_M:
        f[F_RESIDUAL_X] = 0.0
        f[F_RESIDUAL_Y] = 0.0
        delta_x, delta_y, squal, motion = 0, 0, 0, 0
    else:
        vx, vy, vz = s[3], s[4], s[5]
        vbx = r0 * vx + r3 * vy + r6 * vz
        vby = r1 * vx + r4 * vy + r7 * vz
        delta_x, delta_y, squal = _flow_drawn(
            f, vbx, vby, s[10], s[11], nearest, 0.01, z[j], z[j + 1], z[j + 2]
        )
        j += FLOW_DRAWS
        motion = FLOW_MOTION_VALID
    _battery_step(b, s[13] + s[14] + s[15] + s[16], 0.01, extra_sag_v, z[j])
    at[0] = j + 1
    return delta_x, delta_y, squal, motion


# -- the down ranger (sensors.rangers.ZRanger.measure) -----------------------------------------
@njit(**_JIT)
def _range_noise_std_m(distance_m):  # pragma: no cover - compiled
    """``sensors.rangers.range_noise_std_m``."""
    arg = RANGE_STD_K * (distance_m - RANGE_STD_POINT_M)
    if arg > 50.0:
        arg = 50.0
    return RANGE_STD_A_M * (1.0 + math.exp(arg))


@njit(**_JIT)
def _zranger_distance_m(x, zpos, r2, r5, r8, has_wall, wall_x):  # pragma: no cover
    """``sensors.rangers.zranger_distance_m``: the floor by the cone model, the wall along
    the axis ray, whichever is nearer."""
    if zpos < 0.0:
        return 0.0
    floor = math.inf
    if r8 > 0.0:
        cone = math.acos(r8 if r8 < 1.0 else 1.0) - ZRANGER_CONE_HALF_RAD
        floor = zpos / math.cos(cone) if cone > 0.0 else zpos
    # raycast_m(x, 0, z, -r2, -r5, 1.0, wall_x): dz > 0, the wall only
    wall = math.inf
    if has_wall:
        if x > wall_x:
            wall = 0.0
        elif -r2 > 0.0:
            t = (wall_x - x) / -r2
            if t < wall:
                wall = t
    return wall if wall < floor else floor


@njit(**_JIT)
def zranger_distance_m(x, zpos, r2, r5, r8, has_wall, wall_x):  # pragma: no cover
    """Entry point of ``_zranger_distance_m`` for ``ZRanger.measure``."""
    return _zranger_distance_m(x, zpos, r2, r5, r8, has_wall, wall_x)


@njit(**_JIT)
def zranger_reading_mm(d, noise_scale, z):  # pragma: no cover - compiled
    """``range.zrange`` for a true distance within reach and its normal sample ``z``."""
    reading_m = d + (0.0 + z * (_range_noise_std_m(d) * noise_scale))
    if reading_m <= 0.0:
        return 0
    return int(np.rint(reading_m * 1000.0))


@njit(**_JIT)
def zrange_40hz(s, p, noise_scale, z, at, dropout):  # pragma: no cover - compiled
    """The down ranger's reading (mm) for the physics state ``s`` and the scene of ``p``,
    drawing at most one sample from ``z`` at ``at[0]``."""
    if dropout:
        return ZRANGER_NO_TARGET_MM
    qw, qx, qy, qz = s[6], s[7], s[8], s[9]
    r2 = 2 * (qx * qz + qw * qy)
    r5 = 2 * (qy * qz - qw * qx)
    r8 = 1 - 2 * (qx * qx + qy * qy)
    d = _zranger_distance_m(s[0], s[2], r2, r5, r8, p[20] != 0.0, p[19])
    if d > RANGE_MAX_M:
        return ZRANGER_NO_TARGET_MM
    j = at[0]
    at[0] = j + 1
    return zranger_reading_mm(d, noise_scale, z[j])


def warm_up() -> None:
    """Load (or compile) the entry points the fake uses, see ``inner_loop.warm_up``."""
    s = np.zeros(25)
    s[6] = 1.0
    s[2] = 0.5
    z = np.zeros(8)
    fill_gauss(z, 0, np.arange(16, dtype=np.uint32))
    b = np.array([1.0, 4.0, 900.0, 0.18, 0.01])
    sensors_100hz(s, np.zeros(24), np.zeros(N_F), b, z, np.zeros(1, np.int64), False, 0.0)
    zrange_40hz(s, np.zeros(24), 1.0, z, np.zeros(1, np.int64), False)
    ocv_v(1.0)  # Battery() calls it when a vehicle is built
