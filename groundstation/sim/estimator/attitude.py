"""The onboard estimator's attitude arithmetic: quaternions, the rotation matrix, Euler angles,
and the boot-time gyro calibration (docs/frames.md: body->world, right-handed ZYX angles)."""

from __future__ import annotations

import math

from groundstation.sim.sensors import Rotation

Vec3 = tuple[float, float, float]

_DEG_TO_RAD = math.pi / 180.0
_CALIB_SAMPLES = 100
"""Boot gyro calibration window: 100 predicts = 1 s of 100 Hz mean samples."""
_CALIB_MAX_VAR_DPS2 = 0.01
"""Still if each axis of the 100 Hz mean gyro varies by less than 0.1 deg/s (std)."""
_CALIB_MAX_BIAS_DPS = 2.0
"""A BMI088 offset is well below this; a larger mean means a slow turn, not a bias."""


def quaternion_from_rpy(roll_rad: float, pitch_rad: float, yaw_rad: float) -> list[float]:
    """``[w, x, y, z]`` of right-handed ZYX Euler angles (rad)."""
    cr = math.cos(0.5 * roll_rad)
    sr = math.sin(0.5 * roll_rad)
    cp = math.cos(0.5 * pitch_rad)
    sp = math.sin(0.5 * pitch_rad)
    cy = math.cos(0.5 * yaw_rad)
    sy = math.sin(0.5 * yaw_rad)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


def normalised_attitude(q: list[float]) -> tuple[list[float], Rotation, Vec3]:
    """q normalised, its body->world rotation matrix (row-major) and (roll, pitch, yaw)."""
    qw, qx, qy, qz = q
    inv_n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    qw *= inv_n
    qx *= inv_n
    qy *= inv_n
    qz *= inv_n
    xx = qx * qx
    yy = qy * qy
    zz = qz * qz
    xy = qx * qy
    xz = qx * qz
    yz = qy * qz
    wx = qw * qx
    wy = qw * qy
    wz = qw * qz
    r20 = 2.0 * (xz - wy)
    rot = (
        1.0 - 2.0 * (yy + zz),
        2.0 * (xy - wz),
        2.0 * (xz + wy),
        2.0 * (xy + wz),
        1.0 - 2.0 * (xx + zz),
        2.0 * (yz - wx),
        r20,
        2.0 * (yz + wx),
        1.0 - 2.0 * (xx + yy),
    )
    r = rot
    rpy = (
        math.atan2(r[7], r[8]),
        math.asin(-r20 if -1.0 <= r20 <= 1.0 else math.copysign(1.0, -r20)),
        math.atan2(r[3], r[0]),
    )
    return [qw, qx, qy, qz], rot, rpy


def calibrate_gyro(c: list[float], gyro_dps: Vec3, acc_ok: bool) -> list[float] | None:
    """Boot-time gyro bias calibration, like the firmware's processGyroBias.

    Accumulates 1 s of samples; if the drone was still (low variance, small mean,
    |acc| near 1 g) the mean becomes the bias of all three axes, once. Otherwise the
    window restarts. Until then the tilt-correction integral is the only bias
    estimate. ``c`` holds the window's running sums (count, three sums, three sums of
    squares; deg/s) and is updated in place; the bias (rad/s) is returned once found.
    """
    if not acc_ok:
        c[:] = [0.0] * 7
        return None
    gx, gy, gz = gyro_dps
    c[0] += 1.0
    c[1] += gx
    c[2] += gy
    c[3] += gz
    c[4] += gx * gx
    c[5] += gy * gy
    c[6] += gz * gz
    if c[0] < _CALIB_SAMPLES:
        return None
    n = c[0]
    means = (c[1] / n, c[2] / n, c[3] / n)
    still = all(
        c[4 + i] / n - means[i] * means[i] < _CALIB_MAX_VAR_DPS2
        and abs(means[i]) < _CALIB_MAX_BIAS_DPS
        for i in range(3)
    )
    if still:
        return [m * _DEG_TO_RAD for m in means]
    c[:] = [0.0] * 7
    return None
