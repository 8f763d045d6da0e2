"""The onboard estimator's state layout and its per-axis Kalman filter, compiled: the part
of ``estimator_kernel`` that every other estimator kernel reads.

The state lives in one flat float64 array ``e``; the offsets below name its parts, and
:func:`new_state` makes a fresh one. The per-axis (p, v) filter is
``estimator.onboard``'s: a constant-acceleration predict with the process noise added to the
covariance (clamped at ``_MAX_COVARIANCE``, the correlation kept feasible), a velocity update
(flow) and a position update (the down ranger), each written in the Python model's order
(``fastmath`` off, no reassociation, no fused multiply-add: bit for bit).

Layout of ``e`` (float64):
  E_Q..+3 quaternion (w, x, y, z); E_BIAS..+2 gyro bias (rad/s); E_CALIB..+6 the boot
  calibration's running sums (count, 3 sums, 3 sums of squares; deg/s) and E_CALIB_ON (1
  until the bias is found); E_KX, E_KY, E_KZ: per-axis Kalman states [p, v, P_pp, P_pv, P_vv];
  E_ROT..+8 rotation (row-major), E_RPY..+2 Euler angles (rad), E_ACC_WORLD..+2 (g, gravity
  removed), E_ACC_LIN..+1 (m/s²), E_V_PREV..+1 (m/s), E_STILL_S, E_SINCE_FLOW_S,
  E_ALIGN_PENDING; tuning E_TILT_GAIN, E_TILT_INT_GAIN, E_FLOW_TILT_GAIN, E_INV_ACC_FADE,
  E_Q_XY, E_Q_Z; E_OUT..+18 the published snapshot in ``EstimatorOutput``'s field order;
  E_GYRO_MEAN..+2 (deg/s) and E_ACC_MEAN..+2 (g): the last 100 Hz step's mean IMU sample.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

E_Q = 0
E_BIAS = 4
E_CALIB = 7
E_CALIB_ON = 14
E_KX = 15
E_KY = 20
E_KZ = 25
E_ROT = 30
E_RPY = 39
E_ACC_WORLD = 42
E_ACC_LIN = 45
E_V_PREV = 47
E_STILL_S = 49
E_SINCE_FLOW_S = 50
E_ALIGN_PENDING = 51
E_TILT_GAIN = 52
E_TILT_INT_GAIN = 53
E_FLOW_TILT_GAIN = 54
E_INV_ACC_FADE = 55
E_Q_XY = 56
E_Q_Z = 57
E_OUT = 58
N_OUT = 19
E_GYRO_MEAN = 77
E_ACC_MEAN = 80
N_E = 83

# offsets in a per-axis Kalman state
P, V, PP, PV, VV = 0, 1, 2, 3, 4
_MAX_COVARIANCE = 99.0


_JIT = {"cache": True, "fastmath": False, "error_model": "numpy"}


def new_state(
    tilt_gain: float, tilt_int_gain: float, flow_tilt_gain: float, inv_acc_fade: float,
    q_xy: float, q_z: float,
) -> np.ndarray:
    """A fresh state array with its tuning set and the boot calibration armed (not reset:
    call ``reset`` next)."""
    e = np.zeros(N_E)
    e[E_Q] = 1.0
    e[E_CALIB_ON] = 1.0
    e[E_ROT] = e[E_ROT + 4] = e[E_ROT + 8] = 1.0
    e[E_SINCE_FLOW_S] = math.inf
    e[E_ALIGN_PENDING] = 1.0
    e[E_TILT_GAIN] = tilt_gain
    e[E_TILT_INT_GAIN] = tilt_int_gain
    e[E_FLOW_TILT_GAIN] = flow_tilt_gain
    e[E_INV_ACC_FADE] = inv_acc_fade
    e[E_Q_XY] = q_xy
    e[E_Q_Z] = q_z
    return e


# -- the per-axis (p, v) filter (estimator.axis_filter) ----------------------------------------
@njit(**_JIT)
def _kf_predict(e, o, acc_mps2, dt_s, q_pp, q_pv, q_vv):  # pragma: no cover - compiled
    p_pv = e[o + PV]
    p_vv = e[o + VV]
    e[o + P] += (e[o + V] + 0.5 * acc_mps2 * dt_s) * dt_s
    e[o + V] += acc_mps2 * dt_s
    p_pp = e[o + PP] + dt_s * (2.0 * p_pv + dt_s * p_vv) + q_pp
    p_pv = p_pv + dt_s * p_vv + q_pv
    p_vv = p_vv + q_vv
    if p_pp > _MAX_COVARIANCE or p_vv > _MAX_COVARIANCE:
        if p_pp > _MAX_COVARIANCE:
            p_pp = _MAX_COVARIANCE
        if p_vv > _MAX_COVARIANCE:
            p_vv = _MAX_COVARIANCE
        lim = math.sqrt(p_pp * p_vv)
        if p_pv > lim:
            p_pv = lim
        elif p_pv < -lim:
            p_pv = -lim
    e[o + PP] = p_pp
    e[o + PV] = p_pv
    e[o + VV] = p_vv


@njit(**_JIT)
def _kf_velocity_update(e, o, h, innovation, inv_s):  # pragma: no cover - compiled
    p_pv = e[o + PV]
    p_vv = e[o + VV]
    k_p = p_pv * h * inv_s
    k_v = p_vv * h * inv_s
    e[o + P] += k_p * innovation
    e[o + V] += k_v * innovation
    e[o + PP] -= k_p * h * p_pv
    e[o + PV] = p_pv - k_p * h * p_vv
    e[o + VV] = p_vv - k_v * h * p_vv


@njit(**_JIT)
def _kf_position_update(e, o, h, meas_m, std_m):  # pragma: no cover - compiled
    p_pp = e[o + PP]
    p_pv = e[o + PV]
    inv_s = 1.0 / (h * h * p_pp + std_m * std_m)
    innovation = meas_m - h * e[o + P]
    k_p = p_pp * h * inv_s
    k_v = p_pv * h * inv_s
    e[o + P] += k_p * innovation
    e[o + V] += k_v * innovation
    e[o + PP] = p_pp - k_p * h * p_pp
    e[o + PV] = p_pv - k_p * h * p_pv
    e[o + VV] -= k_v * h * p_pv


@njit(**_JIT)
def _kf_reset(e, o, p, var_p):  # pragma: no cover - compiled
    e[o + P] = p
    e[o + V] = 0.0
    e[o + PP] = var_p
    e[o + PV] = 0.0
    e[o + VV] = 1e-4
