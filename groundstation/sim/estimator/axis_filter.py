"""One world axis of the onboard estimator: a two-state (position, velocity) Kalman filter.

The state is a plain list ``[p, v, P_pp, P_pv, P_vv]`` (m, m/s and their covariance), updated
in place: the 100 Hz hot path allocates nothing. The prediction is constant-acceleration with
white-acceleration process noise, every variance capped as the firmware caps its covariance.
"""

from __future__ import annotations

import math

# Indices into the per-axis Kalman state lists [p, v, P_pp, P_pv, P_vv].
P, V, PP, PV, VV = 0, 1, 2, 3, 4
_MAX_COVARIANCE = 99.0
"""Cap on every variance, just below the firmware's MAX_COVARIANCE of 100."""


def kf_predict(
    s: list[float], acc_mps2: float, dt_s: float, q_pp: float, q_pv: float, q_vv: float
) -> None:
    """Constant-acceleration prediction of one axis, covariance capped (firmware style)."""
    p_pv = s[PV]
    p_vv = s[VV]
    s[P] += (s[V] + 0.5 * acc_mps2 * dt_s) * dt_s
    s[V] += acc_mps2 * dt_s
    p_pp = s[PP] + dt_s * (2.0 * p_pv + dt_s * p_vv) + q_pp
    p_pv = p_pv + dt_s * p_vv + q_pv
    p_vv = p_vv + q_vv
    if p_pp > _MAX_COVARIANCE or p_vv > _MAX_COVARIANCE:
        if p_pp > _MAX_COVARIANCE:
            p_pp = _MAX_COVARIANCE
        if p_vv > _MAX_COVARIANCE:
            p_vv = _MAX_COVARIANCE
        # Keep the 2x2 covariance positive semi-definite after clipping a diagonal.
        lim = math.sqrt(p_pp * p_vv)
        if p_pv > lim:
            p_pv = lim
        elif p_pv < -lim:
            p_pv = -lim
    s[PP] = p_pp
    s[PV] = p_pv
    s[VV] = p_vv


def kf_velocity_update(s: list[float], h: float, innovation: float, inv_s: float) -> None:
    """Apply one axis's share of a scalar measurement z = h * v + (other axes)."""
    p_pv = s[PV]
    p_vv = s[VV]
    k_p = p_pv * h * inv_s
    k_v = p_vv * h * inv_s
    s[P] += k_p * innovation
    s[V] += k_v * innovation
    s[PP] -= k_p * h * p_pv
    s[PV] = p_pv - k_p * h * p_vv
    s[VV] = p_vv - k_v * h * p_vv


def kf_position_update(s: list[float], h: float, meas_m: float, std_m: float) -> None:
    """Fuse one scalar measurement z = h * p with noise ``std_m`` (the down ranger)."""
    p_pp = s[PP]
    p_pv = s[PV]
    inv_s = 1.0 / (h * h * p_pp + std_m * std_m)
    innovation = meas_m - h * s[P]
    k_p = p_pp * h * inv_s
    k_v = p_pv * h * inv_s
    s[P] += k_p * innovation
    s[V] += k_v * innovation
    s[PP] = p_pp - k_p * h * p_pp
    s[PV] = p_pv - k_p * h * p_pv
    s[VV] -= k_v * h * p_pv
