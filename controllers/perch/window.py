"""The friction window: the thrust range that keeps a thrust-pressed perch stuck, and the
collective thrust of the angle-mode perch while in contact (docs/perch-physics.md, the friction
window)."""

from __future__ import annotations

import math

from controllers.base import FLAG_COS_FLOOR, FLAG_PERCH_INFEASIBLE, FLAG_PERCH_WINDOW
from controllers.perch.model import friction_window as _window

_cos = math.cos
_sin = math.sin

WINDOW_MARGIN = 0.05
"""Fraction kept inside the friction window at both ends: μ is an assumed value."""

MIN_COS_TILT = 0.3
"""Floor of cos φ·cos θ in U1 = m(u_z + g)/(cos φ cos θ): past 72° of tilt the division would
ask for a thrust no rotor has."""

SHARE_FROM_RAD = 0.6
"""In contact, friction starts to share the weight above this pitch, rad: below it the
bumper's normal force has a nose-up moment (the tip is above the CoM) and the thrust carries the
weight alone, so that the wall does not fight the pitch-up."""

SHARE_FULL_RAD = 0.9
"""In contact, friction shares the weight fully (the T_min law) above this pitch, rad."""


def friction_window(
    mass_kg: float, g_mps2: float, theta_rad: float, mu: float
) -> tuple[float, float]:
    """Thrust range [T_min, T_max] (N) that keeps a thrust-pressed perch of this mass stuck:
    :func:`controllers.perch.model.friction_window` of its weight."""
    return _window(mass_kg * g_mps2, theta_rad, mu)


def contact_thrust(
    mass_kg: float,
    g_mps2: float,
    u_z: float,
    cos_roll: float,
    pitch_rad: float,
    mu: float,
    lo_n: float,
    hi_n: float,
    flags: list[str],
) -> tuple[float, float, float, tuple[float, float]]:
    """(U1, lower bound, upper bound, (T_min, T_max)) of the angle-mode perch in contact, N.

    The z law's vertical force m(u_z + g) is shared by the thrust (T cos θ) and the wall's
    friction (up to μ·N = μ T sin θ): the least thrust that delivers it is
    m(u_z + g)/(cos φ (cos θ + μ sin θ)), the window's T_min at u_z = 0, so the perch holds z
    below the RPYT cap (m(u_z + g)/cos θ would ask 1.85 mg at 1 rad). Friction acts at the
    bumper, ahead of the CoM, as a nose-up moment; below :data:`SHARE_FROM_RAD` the thrust
    carries the weight alone, as far as the cap allows, and the share blends in smoothly up to
    :data:`SHARE_FULL_RAD`. The bounds ``lo_n``, ``hi_n`` of the output stage are narrowed to
    the window, inside :data:`WINDOW_MARGIN`; ``flags`` gets what shaped the thrust.
    """
    th_w = pitch_rad if pitch_rad > 0.0 else 0.0  # max(0, θ)
    a, b = SHARE_FROM_RAD, SHARE_FULL_RAD
    k = 0.0 if th_w <= a else (1.0 if th_w >= b else (th_w - a) / (b - a))
    k = k * k * (3.0 - 2.0 * k)
    den = cos_roll * (_cos(th_w) + k * mu * _sin(th_w))
    if den < MIN_COS_TILT:
        den = MIN_COS_TILT
        flags.append(FLAG_COS_FLOOR)
    u1 = mass_kg * (u_z + g_mps2) / den
    t_min, t_max = friction_window(mass_kg, g_mps2, th_w, mu)
    lo = t_min * (1.0 + WINDOW_MARGIN)
    lo = lo if lo > lo_n else lo_n  # max(lo_n, T_min·(1 + margin))
    hi = hi_n
    flags.append(FLAG_PERCH_WINDOW)
    if lo > hi:
        lo = hi  # not enough friction assumed: press as hard as allowed
        flags.append(FLAG_PERCH_INFEASIBLE)
    t_hi = t_max * (1.0 - WINDOW_MARGIN)
    if t_hi > lo:
        # the slide-up bound only where it is above the slide-down one: nearly level
        # (touching, before the pitch-up) the two meet at the weight, and clamping there
        # would leave no thrust to hold z
        hi = t_hi if t_hi < hi else hi  # min(hi, t_hi)
    return u1, lo, hi, (t_min, t_max)
