"""The onboard estimator's arithmetic, compiled: one flat float64 state array, updated in place.

``estimator.onboard.OnboardEstimator`` is the documented model (its docstrings give the
maths); this module is its machine code. The state lives in one array ``e`` (see ``E_*``) so
that the fake's 100 Hz loop can run the estimator in one compiled call (``step_100hz``) and
the Python object stays a thin view on the same numbers.

Bit for bit: the formulas are the Python ones, written in the same order (numba compiles
Python's own expression order, ``fastmath`` off, so no reassociation and no fused
multiply-add), and ``math``'s functions resolve to the same C library as CPython's.
``error_model="numpy"``: a division by zero gives inf/NaN instead of raising (the Python
model would have raised; no flight reaches one).

The state's layout (``E_*``), :func:`new_state` and the per-axis Kalman filter are in
``estimator_state_kernel``; they are re-exported here. numba compiles the functions and
constants used from other files into these kernels; ``kernel_cache`` drops the cached code
when any of those files changes.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from groundstation.sim.estimator_state_kernel import (  # the layout, the per-axis filter
    _JIT,
    E_ACC_LIN,
    E_ACC_MEAN,
    E_ACC_WORLD,
    E_ALIGN_PENDING,
    E_BIAS,
    E_CALIB,
    E_CALIB_ON,
    E_FLOW_TILT_GAIN,
    E_GYRO_MEAN,
    E_INV_ACC_FADE,
    E_KX,
    E_KY,
    E_KZ,
    E_OUT,
    E_Q,
    E_Q_XY,
    E_Q_Z,
    E_ROT,
    E_RPY,
    E_SINCE_FLOW_S,
    E_STILL_S,
    E_TILT_GAIN,
    E_TILT_INT_GAIN,
    E_V_PREV,
    N_E,  # noqa: F401  (re-exported)
    N_OUT,  # noqa: F401  (re-exported)
    PP,
    VV,
    P,
    V,
    _kf_position_update,
    _kf_predict,
    _kf_reset,
    _kf_velocity_update,
    new_state,
)
from groundstation.sim.sensors.conventions import GRAVITY_MPS2
from groundstation.sim.sensors_kernel import (
    FLOW_MODEL_MIN_HEIGHT_M,
    FLOW_NPIX,
    FLOW_RES,
    FLOW_STD_COUNTS,
    FLOW_THETAPIX_RAD,
    RANGE_STD_A_M,
    RANGE_STD_K,
    RANGE_STD_POINT_M,
)

_DEG_TO_RAD = math.pi / 180.0
_DEG = 180.0 / math.pi
_CALIB_SAMPLES = 100
_CALIB_MAX_VAR_DPS2 = 0.01
_CALIB_MAX_BIAS_DPS = 2.0
_TOF_MAX_MM = 5000
_TOF_MIN_R22 = 0.1
_TOF_CONE_HALF_RAD = math.radians(7.5)
_FLOW_OUTLIER_COUNTS = 100
_FLOW_MIN_R22 = 0.1
_FLOW_MOTION_VALID = 0xB0
_ACC_GATE_LO_G2 = 0.9 * 0.9
_ACC_GATE_HI_G2 = 1.1 * 1.1
_ACC_LIN_TAU_S = 0.2
_STILL_MAX_RATE2_RAD_S = math.radians(5.0) ** 2
_STILL_LO_G2 = 0.95 * 0.95
_STILL_HI_G2 = 1.05 * 1.05
_STILL_TIME_S = 1.0
_REALIGN_COS = math.cos(math.radians(20.0))
_FLOW_RECENT_S = 0.5
_FLOW_TILT_MAX_ACC_MPS2 = 2.0

_IMU_GYRO_SUM = 14
"""``inner_loop.IMU_GYRO_SUM``: gyro sums (3), accelerometer sums (3), sample count."""



# -- attitude (estimator.attitude) -------------------------------------------------------------
@njit(**_JIT)
def _set_quaternion_from_rpy(e, roll_rad, pitch_rad, yaw_rad):  # pragma: no cover - compiled
    cr = math.cos(0.5 * roll_rad)
    sr = math.sin(0.5 * roll_rad)
    cp = math.cos(0.5 * pitch_rad)
    sp = math.sin(0.5 * pitch_rad)
    cy = math.cos(0.5 * yaw_rad)
    sy = math.sin(0.5 * yaw_rad)
    e[E_Q] = cr * cp * cy + sr * sp * sy
    e[E_Q + 1] = sr * cp * cy - cr * sp * sy
    e[E_Q + 2] = cr * sp * cy + sr * cp * sy
    e[E_Q + 3] = cr * cp * sy - sr * sp * cy


@njit(**_JIT)
def _refresh_attitude(e):  # pragma: no cover - compiled
    """Normalise q and cache R and the Euler angles (``normalised_attitude``)."""
    qw, qx, qy, qz = e[E_Q], e[E_Q + 1], e[E_Q + 2], e[E_Q + 3]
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
    r0 = 1.0 - 2.0 * (yy + zz)
    r3 = 2.0 * (xy + wz)
    r7 = 2.0 * (yz + wx)
    r8 = 1.0 - 2.0 * (xx + yy)
    e[E_ROT] = r0
    e[E_ROT + 1] = 2.0 * (xy - wz)
    e[E_ROT + 2] = 2.0 * (xz + wy)
    e[E_ROT + 3] = r3
    e[E_ROT + 4] = 1.0 - 2.0 * (xx + zz)
    e[E_ROT + 5] = 2.0 * (yz - wx)
    e[E_ROT + 6] = r20
    e[E_ROT + 7] = r7
    e[E_ROT + 8] = r8
    e[E_RPY] = math.atan2(r7, r8)
    e[E_RPY + 1] = math.asin(-r20 if -1.0 <= r20 <= 1.0 else math.copysign(1.0, -r20))
    e[E_RPY + 2] = math.atan2(r3, r0)
    e[E_Q] = qw
    e[E_Q + 1] = qx
    e[E_Q + 2] = qy
    e[E_Q + 3] = qz


@njit(**_JIT)
def _calibrate_gyro(e, gx, gy, gz, acc_ok):  # pragma: no cover - compiled
    """``calibrate_gyro``: sets the bias and ends the calibration once still for 1 s."""
    c = E_CALIB
    if not acc_ok:
        for i in range(7):
            e[c + i] = 0.0
        return
    e[c] += 1.0
    e[c + 1] += gx
    e[c + 2] += gy
    e[c + 3] += gz
    e[c + 4] += gx * gx
    e[c + 5] += gy * gy
    e[c + 6] += gz * gz
    if e[c] < _CALIB_SAMPLES:
        return
    n = e[c]
    m0 = e[c + 1] / n
    m1 = e[c + 2] / n
    m2 = e[c + 3] / n
    still = (
        e[c + 4] / n - m0 * m0 < _CALIB_MAX_VAR_DPS2 and abs(m0) < _CALIB_MAX_BIAS_DPS
        and e[c + 5] / n - m1 * m1 < _CALIB_MAX_VAR_DPS2 and abs(m1) < _CALIB_MAX_BIAS_DPS
        and e[c + 6] / n - m2 * m2 < _CALIB_MAX_VAR_DPS2 and abs(m2) < _CALIB_MAX_BIAS_DPS
    )
    if still:
        e[E_BIAS] = m0 * _DEG_TO_RAD
        e[E_BIAS + 1] = m1 * _DEG_TO_RAD
        e[E_BIAS + 2] = m2 * _DEG_TO_RAD
        e[E_CALIB_ON] = 0.0
        return
    for i in range(7):
        e[c + i] = 0.0


@njit(**_JIT)
def _publish(e):  # pragma: no cover - compiled
    """The snapshot block, in ``EstimatorOutput``'s field order."""
    o = E_OUT
    e[o] = e[E_KX + P]
    e[o + 1] = e[E_KY + P]
    e[o + 2] = e[E_KZ + P]
    e[o + 3] = e[E_KX + V]
    e[o + 4] = e[E_KY + V]
    e[o + 5] = e[E_KZ + V]
    e[o + 6] = e[E_ACC_WORLD]
    e[o + 7] = e[E_ACC_WORLD + 1]
    e[o + 8] = e[E_ACC_WORLD + 2]
    e[o + 9] = e[E_RPY]
    e[o + 10] = e[E_RPY + 1]
    e[o + 11] = e[E_RPY + 2]
    e[o + 12] = e[E_Q + 1]
    e[o + 13] = e[E_Q + 2]
    e[o + 14] = e[E_Q + 3]
    e[o + 15] = e[E_Q]
    e[o + 16] = e[E_KX + PP]
    e[o + 17] = e[E_KY + PP]
    e[o + 18] = e[E_KZ + PP]


# -- the estimator's interface (OnboardEstimator) ----------------------------------------------
@njit(**_JIT)
def reset(e, x, y, z, yaw_rad):  # pragma: no cover - compiled
    """``OnboardEstimator.reset``."""
    half = 0.5 * yaw_rad
    e[E_Q] = math.cos(half)
    e[E_Q + 1] = 0.0
    e[E_Q + 2] = 0.0
    e[E_Q + 3] = math.sin(half)
    _kf_reset(e, E_KX, x, 0.01)
    _kf_reset(e, E_KY, y, 0.01)
    _kf_reset(e, E_KZ, z, 1.0)
    for i in range(3):
        e[E_ACC_WORLD + i] = 0.0
    e[E_ACC_LIN] = 0.0
    e[E_ACC_LIN + 1] = 0.0
    e[E_V_PREV] = 0.0
    e[E_V_PREV + 1] = 0.0
    e[E_STILL_S] = 0.0
    e[E_SINCE_FLOW_S] = math.inf
    e[E_ALIGN_PENDING] = 1.0
    _refresh_attitude(e)
    _publish(e)


@njit(**_JIT)
def set_attitude(e, roll_rad, pitch_rad, yaw_rad):  # pragma: no cover - compiled
    """``OnboardEstimator.set_attitude``."""
    _set_quaternion_from_rpy(e, roll_rad, pitch_rad, yaw_rad)
    e[E_ALIGN_PENDING] = 0.0
    _refresh_attitude(e)
    _publish(e)


@njit(**_JIT)
def _predict(e, g0, g1, g2, ax, ay, az, dt_s):  # pragma: no cover - compiled
    n2 = ax * ax + ay * ay + az * az
    # horizontal acceleration actually achieved (prediction plus flow corrections since the
    # last predict), low-passed: it gates the accelerometer's tilt correction below
    inv_dt = 1.0 / dt_s
    alpha = dt_s / (dt_s + _ACC_LIN_TAU_S)
    alx, aly = e[E_ACC_LIN], e[E_ACC_LIN + 1]
    alx += alpha * ((e[E_KX + V] - e[E_V_PREV]) * inv_dt - alx)
    aly += alpha * ((e[E_KY + V] - e[E_V_PREV + 1]) * inv_dt - aly)
    e[E_ACC_LIN] = alx
    e[E_ACC_LIN + 1] = aly
    if e[E_CALIB_ON] != 0.0:
        acc_ok = _ACC_GATE_LO_G2 < n2 < _ACC_GATE_HI_G2
        _calibrate_gyro(e, g0, g1, g2, acc_ok)
    wx = g0 * _DEG_TO_RAD - e[E_BIAS]
    wy = g1 * _DEG_TO_RAD - e[E_BIAS + 1]
    wz = g2 * _DEG_TO_RAD - e[E_BIAS + 2]
    if (
        wx * wx + wy * wy + wz * wz < _STILL_MAX_RATE2_RAD_S
        and _STILL_LO_G2 < n2 < _STILL_HI_G2
    ):
        e[E_STILL_S] += dt_s
    else:
        e[E_STILL_S] = 0.0
    e[E_SINCE_FLOW_S] += dt_s
    if _ACC_GATE_LO_G2 < n2 < _ACC_GATE_HI_G2:
        inv_n = 1.0 / math.sqrt(n2)
        ux = ax * inv_n
        uy = ay * inv_n
        uz = az * inv_n
        still = e[E_STILL_S] >= _STILL_TIME_S
        if e[E_ALIGN_PENDING] != 0.0 or (
            still and ux * e[E_ROT + 6] + uy * e[E_ROT + 7] + uz * e[E_ROT + 8] < _REALIGN_COS
        ):
            # coarse alignment (the first sample after a reset, or a still drone > 20° off
            # gravity): roll and pitch from the specific force, yaw kept
            e[E_ALIGN_PENDING] = 0.0
            roll = math.atan2(uy, uz)
            pitch = math.atan2(-ux, math.sqrt(uy * uy + uz * uz))
            _set_quaternion_from_rpy(e, roll, pitch, e[E_RPY + 2])
            _refresh_attitude(e)
            e[E_ACC_LIN] = 0.0
            e[E_ACC_LIN + 1] = 0.0
        # the correction fades out with the achieved horizontal acceleration (|acc| ≈ 1 g does
        # not prove the drone unaccelerated); without recent flow that figure is dead
        # reckoning, and a still drone gets the full correction
        if still and e[E_SINCE_FLOW_S] > _FLOW_RECENT_S:
            weight = 1.0
        else:
            alx, aly = e[E_ACC_LIN], e[E_ACC_LIN + 1]
            weight = 1.0 - math.sqrt(alx * alx + aly * aly) * e[E_INV_ACC_FADE]
        if weight > 0.0:
            # Mahony: e = measured up × estimated up (third row of R), in body axes
            vx, vy, vz = e[E_ROT + 6], e[E_ROT + 7], e[E_ROT + 8]
            ex = (uy * vz - uz * vy) * weight
            ey = (uz * vx - ux * vz) * weight
            ez = (ux * vy - uy * vx) * weight
            ki_dt = e[E_TILT_INT_GAIN] * dt_s
            e[E_BIAS] -= ki_dt * ex
            e[E_BIAS + 1] -= ki_dt * ey
            e[E_BIAS + 2] -= ki_dt * ez
            kp = e[E_TILT_GAIN]
            wx += kp * ex
            wy += kp * ey
            wz += kp * ez
    # exact quaternion increment for a constant body rate over dt: q <- q * dq
    rate = math.sqrt(wx * wx + wy * wy + wz * wz)
    half_angle = 0.5 * rate * dt_s
    if half_angle > 1e-9:
        sc = math.sin(half_angle) / rate
        dw = math.cos(half_angle)
    else:
        sc = 0.5 * dt_s
        dw = 1.0
    dx = wx * sc
    dy = wy * sc
    dz = wz * sc
    qw, qx, qy, qz = e[E_Q], e[E_Q + 1], e[E_Q + 2], e[E_Q + 3]
    e[E_Q] = qw * dw - qx * dx - qy * dy - qz * dz
    e[E_Q + 1] = qw * dx + qx * dw + qy * dz - qz * dy
    e[E_Q + 2] = qw * dy - qx * dz + qy * dw + qz * dx
    e[E_Q + 3] = qw * dz + qx * dy - qy * dx + qz * dw
    _refresh_attitude(e)
    r = e[E_ROT : E_ROT + 9]
    awx = r[0] * ax + r[1] * ay + r[2] * az
    awy = r[3] * ax + r[4] * ay + r[5] * az
    awz = r[6] * ax + r[7] * ay + r[8] * az - 1.0
    e[E_ACC_WORLD] = awx
    e[E_ACC_WORLD + 1] = awy
    e[E_ACC_WORLD + 2] = awz
    dt2 = dt_s * dt_s
    qxy = e[E_Q_XY]
    qz_ = e[E_Q_Z]
    q_pp = 0.25 * dt2 * dt2
    q_pv = 0.5 * dt2 * dt_s
    _kf_predict(e, E_KX, awx * GRAVITY_MPS2, dt_s, qxy * q_pp, qxy * q_pv, qxy * dt2)
    _kf_predict(e, E_KY, awy * GRAVITY_MPS2, dt_s, qxy * q_pp, qxy * q_pv, qxy * dt2)
    e[E_V_PREV] = e[E_KX + V] - awx * GRAVITY_MPS2 * dt_s
    e[E_V_PREV + 1] = e[E_KY + V] - awy * GRAVITY_MPS2 * dt_s
    _kf_predict(e, E_KZ, awz * GRAVITY_MPS2, dt_s, qz_ * q_pp, qz_ * q_pv, qz_ * dt2)


@njit(**_JIT)
def predict(e, g0, g1, g2, ax, ay, az, dt_s):  # pragma: no cover - compiled
    """``OnboardEstimator.predict`` (mean gyro deg/s, mean accelerometer g, body frame)."""
    _predict(e, g0, g1, g2, ax, ay, az, dt_s)
    _publish(e)


@njit(**_JIT)
def _update_flow(e, delta_x, delta_y, dt_s, g0, g1):  # pragma: no cover - compiled
    accpx = -delta_y
    accpy = -delta_x
    if (
        accpx >= _FLOW_OUTLIER_COUNTS
        or accpx <= -_FLOW_OUTLIER_COUNTS
        or accpy >= _FLOW_OUTLIER_COUNTS
        or accpy <= -_FLOW_OUTLIER_COUNTS
    ):
        return False
    r00, r01 = e[E_ROT], e[E_ROT + 1]
    r10, r11 = e[E_ROT + 3], e[E_ROT + 4]
    r20, r21, r22 = e[E_ROT + 6], e[E_ROT + 7], e[E_ROT + 8]
    if r22 <= _FLOW_MIN_R22:
        return False
    wx = g0 * _DEG_TO_RAD - e[E_BIAS]
    wy = g1 * _DEG_TO_RAD - e[E_BIAS + 1]
    kx = E_KX
    ky = E_KY
    z = e[E_KZ + P]
    h = z if z > FLOW_MODEL_MIN_HEIGHT_M else FLOW_MODEL_MIN_HEIGHT_M
    counts_to_rad = FLOW_RES * FLOW_THETAPIX_RAD / (dt_s * FLOW_NPIX)
    scale = h / r22
    std_mps = FLOW_STD_COUNTS * counts_to_rad * scale
    var_meas = std_mps * std_mps
    vz = e[E_KZ + V]
    vx0 = e[kx + V]
    vy0 = e[ky + V]
    # body x: v_bx = r00·vx + r10·vy + r20·vz (the columns of R are the body axes)
    meas = (accpx * counts_to_rad + wy) * scale
    innovation = meas - (r00 * e[kx + V] + r10 * e[ky + V] + r20 * vz)
    inv_s = 1.0 / (r00 * r00 * e[kx + VV] + r10 * r10 * e[ky + VV] + var_meas)
    _kf_velocity_update(e, kx, r00, innovation, inv_s)
    _kf_velocity_update(e, ky, r10, innovation, inv_s)
    meas = (accpy * counts_to_rad - wx) * scale
    innovation = meas - (r01 * e[kx + V] + r11 * e[ky + V] + r21 * vz)
    inv_s = 1.0 / (r01 * r01 * e[kx + VV] + r11 * r11 * e[ky + VV] + var_meas)
    _kf_velocity_update(e, kx, r01, innovation, inv_s)
    _kf_velocity_update(e, ky, r11, innovation, inv_s)
    e[E_SINCE_FLOW_S] = 0.0
    k_c = e[E_FLOW_TILT_GAIN]
    if k_c > 0.0:
        # velocity-aided tilt correction: rotate the attitude (q <- dq * q, a small rotation
        # about world x, y) against the velocity corrections, each clipped to 2 m/s² worth
        k = 0.5 * k_c / GRAVITY_MPS2
        lim = _FLOW_TILT_MAX_ACC_MPS2 * dt_s
        dvx = e[kx + V] - vx0
        dvy = e[ky + V] - vy0
        dvx = -lim if dvx < -lim else (lim if dvx > lim else dvx)
        dvy = -lim if dvy < -lim else (lim if dvy > lim else dvy)
        hx = -k * dvy
        hy = k * dvx
        qw, qx, qy, qz = e[E_Q], e[E_Q + 1], e[E_Q + 2], e[E_Q + 3]
        e[E_Q] = qw - hx * qx - hy * qy
        e[E_Q + 1] = qx + hx * qw + hy * qz
        e[E_Q + 2] = qy + hy * qw - hx * qz
        e[E_Q + 3] = qz + hx * qy - hy * qx
        _refresh_attitude(e)
    return True


@njit(**_JIT)
def update_flow(e, delta_x, delta_y, dt_s, g0, g1):  # pragma: no cover - compiled
    """``OnboardEstimator.update_flow``: True if the frame was fused."""
    used = _update_flow(e, delta_x, delta_y, dt_s, g0, g1)
    _publish(e)
    return used


@njit(**_JIT)
def update_tof(e, zrange_mm):  # pragma: no cover - compiled
    """``OnboardEstimator.update_tof``: True if the reading was fused."""
    if zrange_mm >= _TOF_MAX_MM:
        return False
    r22 = e[E_ROT + 8]
    if r22 <= _TOF_MIN_R22:
        return False
    cone = math.acos(r22 if r22 < 1.0 else 1.0) - _TOF_CONE_HALF_RAD
    h = 1.0 / math.cos(cone) if cone > 0.0 else 1.0
    meas_m = zrange_mm * 0.001
    # sensors.rangers.range_noise_std_m
    arg = RANGE_STD_K * (meas_m - RANGE_STD_POINT_M)
    if arg > 50.0:
        arg = 50.0
    std_m = RANGE_STD_A_M * (1.0 + math.exp(arg))
    _kf_position_update(e, E_KZ, h, meas_m, std_m)
    _publish(e)
    return True


@njit(**_JIT)
def step_100hz(e, imu, dx, dy, motion, att):  # pragma: no cover - compiled
    """The fake's 100 Hz estimator step (``firmware.loops.loop_100hz``): the mean of the
    IMU samples since the last step (their sums in ``imu``, zeroed here), the prediction,
    the flow frame (``motion`` 0xB0: valid; one with |delta| ≥ 100 counts is an outlier
    and is not fused), the snapshot, and the attitude for the 500 Hz loop in ``att`` (deg,
    legacy pitch). Returns 1 for an outlier frame, else 0."""
    s = _IMU_GYRO_SUM
    n = imu[s + 6]
    k = 1.0 / (n if n != 0.0 else 1.0)
    g0, g1, g2 = imu[s] * k, imu[s + 1] * k, imu[s + 2] * k
    a0, a1, a2 = imu[s + 3] * k, imu[s + 4] * k, imu[s + 5] * k
    for i in range(7):
        imu[s + i] = 0.0
    e[E_GYRO_MEAN] = g0
    e[E_GYRO_MEAN + 1] = g1
    e[E_GYRO_MEAN + 2] = g2
    e[E_ACC_MEAN] = a0
    e[E_ACC_MEAN + 1] = a1
    e[E_ACC_MEAN + 2] = a2
    _predict(e, g0, g1, g2, a0, a1, a2, 0.01)
    outlier = 0
    if motion == _FLOW_MOTION_VALID:
        if abs(dx) >= 100 or abs(dy) >= 100:
            outlier = 1
        else:
            _update_flow(e, dx, dy, 0.01, g0, g1)
    _publish(e)
    att[0] = e[E_RPY] * _DEG
    att[1] = -e[E_RPY + 1] * _DEG
    att[2] = e[E_RPY + 2] * _DEG
    return outlier


def warm_up() -> None:
    """Load (or compile) the entry points the fake uses, see ``inner_loop.warm_up``."""
    e = new_state(0.5, 0.05, 0.3, 2.0, 0.25, 1.0)
    reset(e, 0.0, 0.0, 0.0, 0.0)
    step_100hz(e, np.zeros(21), 0, 0, 0, np.zeros(3))
    update_tof(e, 300)
