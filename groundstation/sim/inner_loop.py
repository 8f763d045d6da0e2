"""The simulator's fast path, compiled: everything that runs faster than 100 Hz.

Between two events that need Python (a 100 Hz firmware tick, a ranger reading, a log packet,
a delayed link packet) the vehicle hands a run of 1 kHz ticks to ``run_ticks``: the IMU at
500 Hz, the firmware's attitude and rate PID at 500 Hz (attitude_pid_controller.c with the
gains of platform_defaults_cf2.h, in degrees and the legacy pitch sign), the legacy mixer with
its thrust cap, the battery-compensated thrust map, and the rigid-body step (2 kHz while in
wall contact). Keeping these in one compiled loop is what lets the whole vehicle run hundreds
of times faster than real time in CPython.

Arrays (float64 unless noted), all owned by ``SimVehicle``:
* ``ctl``: attitude-loop state, see ``CTL_*``; ``gains``: (6, 4) kp, ki, kd, i_limit for
  roll, pitch, yaw, roll rate, pitch rate, yaw rate;
* ``sp``: the active setpoint's attitude part, see ``SP_*``;
* ``att``: the onboard estimate (roll, legacy pitch, yaw) in degrees, refreshed at 100 Hz;
* ``imu``: see ``IMU_*``; ``noise``: standard normal samples, ``noise_at`` (int64[1]) the
  next one to use;
* ``mot``: see ``MOT_*``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from groundstation.sim import estimator_kernel as ek
from groundstation.sim import physics_kernel as pk
from groundstation.sim import sensors_kernel as sk

PID_ROLL, PID_PITCH, PID_YAW, PID_ROLL_RATE, PID_PITCH_RATE, PID_YAW_RATE = range(6)
DEFAULT_GAINS = (
    (6.0, 3.0, 0.0, 20.0),
    (6.0, 3.0, 0.0, 20.0),
    (6.0, 1.0, 0.35, 360.0),
    (250.0, 500.0, 2.5, 33.3),
    (250.0, 500.0, 2.5, 33.3),
    (120.0, 16.7, 0.0, 166.7),
)
CTL_ROLL_DES, CTL_PITCH_DES, CTL_YAW_DES, CTL_ACTUATOR_THRUST = 12, 13, 14, 15
CTL_OUT_ROLL, CTL_OUT_PITCH, CTL_OUT_YAW, CTL_OUT_THRUST = 16, 17, 18, 19
CTL_RATE_DES = 20  # 20..22
CTL_THRUST_ZERO = 23
"""Set when the output thrust was 0 (all PIDs reset); the 100 Hz loop resets its own."""
N_CTL = 24

(SP_MODE_X, SP_MODE_Y, SP_MODE_Z, SP_MODE_ROLL, SP_MODE_PITCH, SP_MODE_YAW, SP_ROLL,
 SP_PITCH, SP_YAW, SP_ROLL_RATE, SP_PITCH_RATE, SP_YAW_RATE, SP_THRUST) = range(13)
N_SP = 13

IMU_ACC_BIAS, IMU_GYRO_BIAS, IMU_ACC_STD, IMU_GYRO_STD = 0, 3, 6, 7
IMU_ACC, IMU_GYRO, IMU_GYRO_SUM, IMU_ACC_SUM, IMU_N = 8, 11, 14, 17, 20
N_IMU = 21

MOT_CMD, MOT_FORCE, MOT_F_AVAIL, MOT_N_PER_CMD, MOT_F_MIN, MOT_SCALE, MOT_ALLOWED = (
    0, 4, 8, 9, 10, 11, 15)
MOT_DIRECT = 16
"""Set while an onboard controller outside this loop (the paper's attitude laws) sets the
motor forces itself: the PID and the mixer here stand aside."""
N_MOT = 17

FW_S = 0
FW_P = FW_S + pk.N_STATE
FW_CTL = FW_P + pk.N_PARAM
FW_SP = FW_CTL + N_CTL
FW_ATT = FW_SP + N_SP
FW_IMU = FW_ATT + 3
FW_MOT = FW_IMU + N_IMU
N_FW = FW_MOT + N_MOT
"""``fw``: the physics state and parameters, ``ctl``, ``sp``, ``att``, ``imu`` and ``mot`` in
one array, the vehicle's arrays being its slices (``run_ticks_fw``)."""

NOISE_PER_TICK = 3
"""Upper bound of normal samples one tick consumes (6 per 500 Hz IMU sample)."""

_DISABLE, _ABS, _VELOCITY = 0.0, 1.0, 2.0
_DEG = 180.0 / math.pi
_INT16 = 32767.0
ATTITUDE_DT_S = 0.002


@njit(cache=True)
def _pid(ctl, gains, i, desired, measured, dt, wrap):  # pragma: no cover - compiled
    """pid.c ``pidUpdate``: P on error, D on measurement, clamped integral."""
    error = desired - measured
    if wrap:
        if error > 180.0:
            error -= 360.0
        elif error < -180.0:
            error += 360.0
    out = gains[i, 0] * error
    kd = gains[i, 2]
    if kd != 0.0:
        out -= kd * (measured - ctl[2 * i + 1]) / dt
    ctl[2 * i + 1] = measured
    integ = ctl[2 * i] + error * dt
    lim = gains[i, 3]
    if lim != 0.0:
        integ = min(max(integ, -lim), lim)
    ctl[2 * i] = integ
    return out + gains[i, 1] * integ


@njit(cache=True)
def _attitude(ctl, gains, sp, att, gyro_x, gyro_y, gyro_z):  # pragma: no cover - compiled
    """controller_pid.c at 500 Hz: angle loop → rate loop → int16 outputs."""
    dt = ATTITUDE_DT_S
    if sp[SP_MODE_YAW] == _VELOCITY:
        yaw = ctl[CTL_YAW_DES] + sp[SP_YAW_RATE] * dt
        while yaw > 180.0:
            yaw -= 360.0
        while yaw < -180.0:
            yaw += 360.0
        ctl[CTL_YAW_DES] = yaw
    elif sp[SP_MODE_YAW] == _ABS:
        ctl[CTL_YAW_DES] = sp[SP_YAW]
    if sp[SP_MODE_Z] == _DISABLE:
        ctl[CTL_ACTUATOR_THRUST] = sp[SP_THRUST]
    if sp[SP_MODE_X] == _DISABLE or sp[SP_MODE_Y] == _DISABLE:
        ctl[CTL_ROLL_DES] = sp[SP_ROLL]
        ctl[CTL_PITCH_DES] = sp[SP_PITCH]
    rr = _pid(ctl, gains, PID_ROLL, ctl[CTL_ROLL_DES], att[0], dt, False)
    pr = _pid(ctl, gains, PID_PITCH, ctl[CTL_PITCH_DES], att[1], dt, False)
    yr = _pid(ctl, gains, PID_YAW, ctl[CTL_YAW_DES], att[2], dt, True)
    if sp[SP_MODE_ROLL] == _VELOCITY:
        rr = sp[SP_ROLL_RATE]
        ctl[2 * PID_ROLL] = 0.0
        ctl[2 * PID_ROLL + 1] = 0.0
    if sp[SP_MODE_PITCH] == _VELOCITY:
        pr = sp[SP_PITCH_RATE]
        ctl[2 * PID_PITCH] = 0.0
        ctl[2 * PID_PITCH + 1] = 0.0
    ctl[CTL_RATE_DES] = rr
    ctl[CTL_RATE_DES + 1] = pr
    ctl[CTL_RATE_DES + 2] = yr
    out_r = _pid(ctl, gains, PID_ROLL_RATE, rr, gyro_x, dt, False)
    out_p = _pid(ctl, gains, PID_PITCH_RATE, pr, -gyro_y, dt, False)  # legacy pitch
    out_y = _pid(ctl, gains, PID_YAW_RATE, yr, gyro_z, dt, False)
    ctl[CTL_OUT_ROLL] = min(max(out_r, -_INT16), _INT16)
    ctl[CTL_OUT_PITCH] = min(max(out_p, -_INT16), _INT16)
    ctl[CTL_OUT_YAW] = -min(max(out_y, -_INT16), _INT16)
    ctl[CTL_OUT_THRUST] = ctl[CTL_ACTUATOR_THRUST]
    if ctl[CTL_OUT_THRUST] == 0.0:
        ctl[CTL_OUT_ROLL] = 0.0
        ctl[CTL_OUT_PITCH] = 0.0
        ctl[CTL_OUT_YAW] = 0.0
        for j in range(12):
            ctl[j] = 0.0
        ctl[CTL_YAW_DES] = att[2]
        ctl[CTL_THRUST_ZERO] = 1.0


@njit(cache=True)
def _motors(ctl, mot):  # pragma: no cover - compiled
    """Legacy mixer (r = roll/2, p = pitch/2, X mix), the cap that lowers all four motors
    together when one exceeds 65535, then the compensated map F = cmd/65535 · F_max."""
    thrust = ctl[CTL_OUT_THRUST]
    if thrust <= 0.0 or mot[MOT_ALLOWED] == 0.0:
        for i in range(4):
            mot[MOT_CMD + i] = 0.0
            mot[MOT_FORCE + i] = 0.0
        return
    r = ctl[CTL_OUT_ROLL] / 2.0
    p = ctl[CTL_OUT_PITCH] / 2.0
    y = ctl[CTL_OUT_YAW]
    m1 = thrust - r + p + y
    m2 = thrust - r - p - y
    m3 = thrust + r - p + y
    m4 = thrust + r + p - y
    top = max(max(m1, m2), max(m3, m4))
    if top > 65535.0:
        d = top - 65535.0
        m1 -= d
        m2 -= d
        m3 -= d
        m4 -= d
    mot[MOT_CMD] = max(m1, 0.0)
    mot[MOT_CMD + 1] = max(m2, 0.0)
    mot[MOT_CMD + 2] = max(m3, 0.0)
    mot[MOT_CMD + 3] = max(m4, 0.0)
    k, fmin, favail = mot[MOT_N_PER_CMD], mot[MOT_F_MIN], mot[MOT_F_AVAIL]
    for i in range(4):
        fi = mot[MOT_CMD + i] * k
        if fi < fmin:
            fi = 0.0
        elif fi > favail:
            fi = favail
        mot[MOT_FORCE + i] = fi * mot[MOT_SCALE + i]


@njit(cache=True)
def _ticks(
    n, t_first, s, p, contacts, anchors, gx, gy, gz, ctl, gains, sp, att, imu, noise,
    noise_at, mot,
):  # pragma: no cover - compiled
    """Ticks ``t_first`` … ``t_first + n − 1`` (ms): IMU and control at even ticks, physics
    every tick."""
    j = noise_at[0]
    for k in range(n):
        t = t_first + k
        if t % 2 == 0:
            a_std, g_std = imu[IMU_ACC_STD], imu[IMU_GYRO_STD]
            for axis in range(3):
                acc = s[17 + axis] / pk.G_MPS2 + imu[IMU_ACC_BIAS + axis] + a_std * noise[j]
                gyr = s[10 + axis] * _DEG + imu[IMU_GYRO_BIAS + axis] + g_std * noise[j + 1]
                j += 2
                imu[IMU_ACC + axis] = acc
                imu[IMU_GYRO + axis] = gyr
                imu[IMU_ACC_SUM + axis] += acc
                imu[IMU_GYRO_SUM + axis] += gyr
            imu[IMU_N] += 1.0
            if mot[MOT_DIRECT] == 0.0:
                if mot[MOT_ALLOWED] != 0.0:
                    _attitude(ctl, gains, sp, att, imu[IMU_GYRO], imu[IMU_GYRO + 1],
                              imu[IMU_GYRO + 2])
                _motors(ctl, mot)
            elif mot[MOT_ALLOWED] == 0.0:
                for i in range(4):
                    mot[MOT_CMD + i] = 0.0
                    mot[MOT_FORCE + i] = 0.0
        f1, f2 = mot[MOT_FORCE], mot[MOT_FORCE + 1]
        f3, f4 = mot[MOT_FORCE + 2], mot[MOT_FORCE + 3]
        if s[20] > 0.0:  # in wall contact: 2 kHz for the stiff contact springs
            pk.step(s, p, contacts, anchors, 0.0005, f1, f2, f3, f4, gx, gy, gz)
            pk.step(s, p, contacts, anchors, 0.0005, f1, f2, f3, f4, gx, gy, gz)
        else:
            pk.step(s, p, contacts, anchors, 0.001, f1, f2, f3, f4, gx, gy, gz)
    noise_at[0] = j


@njit(cache=True)
def run_ticks(
    n, t_first, s, p, contacts, anchors, gx, gy, gz, ctl, gains, sp, att, imu, noise,
    noise_at, mot,
):  # pragma: no cover - compiled
    """Ticks ``t_first`` … ``t_first + n − 1`` (ms) on separate arrays (the layout above)."""
    _ticks(n, t_first, s, p, contacts, anchors, gx, gy, gz, ctl, gains, sp, att, imu, noise,
           noise_at, mot)


@njit(cache=True)
def run_ticks_fw(n, t_first, fw, contacts, anchors, gains, gx, gy, gz, noise, noise_at
                 ):  # pragma: no cover - compiled
    """``run_ticks`` with ``s``, ``p``, ``ctl``, ``sp``, ``att``, ``imu`` and ``mot`` as the
    slices of one array ``fw`` (``FW_*``): the vehicle's tick hands over six arrays instead
    of twelve (numba's call overhead grows with each array argument)."""
    _ticks(n, t_first, fw[FW_S : FW_S + pk.N_STATE], fw[FW_P : FW_P + pk.N_PARAM], contacts,
           anchors, gx, gy, gz, fw[FW_CTL : FW_CTL + N_CTL], gains, fw[FW_SP : FW_SP + N_SP],
           fw[FW_ATT : FW_ATT + 3], fw[FW_IMU : FW_IMU + N_IMU], noise, noise_at,
           fw[FW_MOT : FW_MOT + N_MOT])


@njit(cache=True)
def firmware_100hz(s, p, f, b, z, at, dropout, extra_sag_v, e, imu, att
                   ):  # pragma: no cover - compiled
    """The compiled part of the 100 Hz firmware loop in one call: the flow frame and the
    battery (``sensors_kernel.sensors_100hz`` on the physics state ``s``, its parameters
    ``p``, the flow deck's ``f``, the battery's ``b``, the sensors' draws ``z`` from ``at[0]``)
    then the estimator's step (``estimator_kernel.step_100hz`` on ``e``, ``imu``, ``att``).
    Returns (deltaX, deltaY, squal, motion, outlier): the flow frame, and 1 when the
    estimator rejected it as an outlier."""
    dx, dy, squal, motion = sk.sensors_100hz(s, p, f, b, z, at, dropout, extra_sag_v)
    outlier = ek.step_100hz(e, imu, dx, dy, motion, att)
    return dx, dy, squal, motion, outlier


def new_gains() -> np.ndarray:
    return np.array(DEFAULT_GAINS, dtype=np.float64)


def warm_up() -> None:
    """Load (or compile, the first time on a machine) the machine code now, so that the first
    simulated tick does not stall a connection for the ~0.7 s numba needs to load it."""
    s = pk.new_state()
    p = np.zeros(pk.N_PARAM)
    p[pk.PARAM_MASS] = 0.03
    p[pk.PARAM_JX] = p[pk.PARAM_JY] = p[pk.PARAM_JZ] = 1e-5
    p[pk.PARAM_TAU_UP] = p[pk.PARAM_TAU_DOWN] = 0.05
    fw = np.zeros(N_FW)
    fw[FW_S : FW_S + pk.N_STATE] = s
    fw[FW_P : FW_P + pk.N_PARAM] = p
    run_ticks_fw(2, 1, fw, np.zeros((1, 3)), np.zeros((1, 4)), new_gains(), 0.0, 0.0, 0.0,
                 np.zeros(8), np.zeros(1, np.int64))
    ek.warm_up()
    sk.warm_up()
    z = np.zeros(8)
    firmware_100hz(fw[FW_S : FW_P], fw[FW_P : FW_CTL], np.zeros(sk.N_F),
                   np.array([1.0, 4.0, 900.0, 0.18, 0.01]), z, np.zeros(1, np.int64), False, 0.0,
                   ek.new_state(0.5, 0.05, 0.3, 2.0, 0.25, 1.0), np.zeros(N_IMU), np.zeros(3))
