"""The compiled core of the rigid-body physics: one integration step on flat arrays.

``numba`` compiles it on first use (and caches the machine code next to this file), because a
1 kHz step in plain CPython costs about 4 µs and the simulator must run hundreds of times
faster than real time. Frames and signs are documented once, in ``physics.py``.

State vector ``s`` (float64):
  0–2 position (m, world), 3–5 velocity (m/s, world), 6–9 quaternion (w, x, y, z),
  10–12 angular rate (rad/s, body), 13–16 motor thrusts (N, after the lag),
  17–19 specific force (m/s², body: what the accelerometer measures),
  20 wall normal force (N), 21 wall friction force (N), 22 sliding (0/1), 23 on floor (0/1),
  24 time (s).
Parameters ``p`` (float64): see ``PARAM_*`` below. Contacts ``c``: (n, 3) body points (m).
Contact memory ``a``: (n, 4): anchored (0/1), anchor y, anchor z, sliding (0/1).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

G_MPS2 = 9.81
FLOOR_FRICTION = 0.8
REST_THRUST_FRACTION = 0.3
"""Below this fraction of the weight, a vehicle on the floor stands level on its legs."""

N_STATE = 25
(PARAM_MASS, PARAM_JX, PARAM_JY, PARAM_JZ, PARAM_ARM, PARAM_KYAW, PARAM_GEAR_H,
 PARAM_TAU_UP, PARAM_TAU_DOWN, PARAM_KXY, PARAM_KZ, PARAM_KROT, PARAM_KN, PARAM_CN,
 PARAM_KT, PARAM_CT, PARAM_MU_S, PARAM_MU_K, PARAM_REACH, PARAM_WALL_X, PARAM_HAS_WALL,
 PARAM_WIND_X, PARAM_WIND_Y, PARAM_WIND_Z) = range(24)
N_PARAM = 24


def new_state() -> np.ndarray:
    s = np.zeros(N_STATE)
    s[6] = 1.0
    return s


@njit(cache=True)
def _wall_contact(s, p, c, a, r, wall_x, out):  # pragma: no cover - compiled
    """Penalty normal force plus stick–slip friction at every body contact point.

    A stuck point hangs on an anchor spring (a regularised Coulomb law would creep down at
    rest); when the spring would need more than μs·N the point slips with μk·N against its
    sliding velocity (docs/perch-physics.md, the friction window). Writes world force and
    torque into ``out``.
    """
    kn, cn, kt, ct = p[PARAM_KN], p[PARAM_CN], p[PARAM_KT], p[PARAM_CT]
    mu_s, mu_k = p[PARAM_MU_S], p[PARAM_MU_K]
    wx, wy, wz = s[10], s[11], s[12]
    owx = r[0] * wx + r[1] * wy + r[2] * wz
    owy = r[3] * wx + r[4] * wy + r[5] * wz
    owz = r[6] * wx + r[7] * wy + r[8] * wz
    fx = fy = fz = tx = ty = tz = 0.0
    normal_total = 0.0
    friction_total = 0.0
    any_slide = 0.0
    for k in range(c.shape[0]):
        bx, by, bz = c[k, 0], c[k, 1], c[k, 2]
        rx = r[0] * bx + r[1] * by + r[2] * bz
        ry = r[3] * bx + r[4] * by + r[5] * bz
        rz = r[6] * bx + r[7] * by + r[8] * bz
        depth = s[0] + rx - wall_x
        if depth <= 0.0:
            a[k, 0] = 0.0
            a[k, 3] = 0.0
            continue
        pvx = s[3] + owy * rz - owz * ry
        pvy = s[4] + owz * rx - owx * rz
        pvz = s[5] + owx * ry - owy * rx
        n = kn * depth + cn * pvx
        if n <= 0.0:
            continue
        py = s[1] + ry
        pz = s[2] + rz
        if a[k, 0] == 0.0:
            a[k, 0] = 1.0
            a[k, 1] = py
            a[k, 2] = pz
        ty_req = -kt * (py - a[k, 1]) - ct * pvy
        tz_req = -kt * (pz - a[k, 2]) - ct * pvz
        mag = math.sqrt(ty_req * ty_req + tz_req * tz_req)
        sliding = a[k, 3] != 0.0
        speed = math.sqrt(pvy * pvy + pvz * pvz)
        if sliding and speed < 1e-3 and mag <= mu_s * n:
            sliding = False
            a[k, 1] = py
            a[k, 2] = pz
            ty_req = -ct * pvy
            tz_req = -ct * pvz
            mag = math.sqrt(ty_req * ty_req + tz_req * tz_req)
        if not sliding and mag > mu_s * n:
            sliding = True
        if sliding:
            if speed > 1e-6:
                ffy = -mu_k * n * pvy / speed
                ffz = -mu_k * n * pvz / speed
            else:
                ffy = mu_k * n * ty_req / mag
                ffz = mu_k * n * tz_req / mag
            a[k, 1] = py
            a[k, 2] = pz
            any_slide = 1.0
        else:
            ffy = ty_req
            ffz = tz_req
        a[k, 3] = 1.0 if sliding else 0.0
        cfx = -n
        fx += cfx
        fy += ffy
        fz += ffz
        tx += ry * ffz - rz * ffy
        ty += rz * cfx - rx * ffz
        tz += rx * ffy - ry * cfx
        normal_total += n
        friction_total += math.sqrt(ffy * ffy + ffz * ffz)
    out[0], out[1], out[2], out[3], out[4], out[5] = fx, fy, fz, tx, ty, tz
    s[20] = normal_total
    s[21] = friction_total
    s[22] = any_slide


@njit(cache=True)
def step(s, p, c, a, dt, fr1, fr2, fr3, fr4, gx, gy, gz):  # pragma: no cover - compiled
    """Advance the state by ``dt`` with requested per-motor thrusts and the current gust."""
    # motors: first-order lag, slower down than up
    a_up = dt / (p[PARAM_TAU_UP] + dt)
    a_dn = dt / (p[PARAM_TAU_DOWN] + dt)
    f0, f1, f2, f3 = s[13], s[14], s[15], s[16]
    f0 += (fr1 - f0) * (a_up if fr1 > f0 else a_dn)
    f1 += (fr2 - f1) * (a_up if fr2 > f1 else a_dn)
    f2 += (fr3 - f2) * (a_up if fr3 > f2 else a_dn)
    f3 += (fr4 - f3) * (a_up if fr4 > f3 else a_dn)
    s[13], s[14], s[15], s[16] = f0, f1, f2, f3
    thrust = f0 + f1 + f2 + f3
    arm = p[PARAM_ARM]
    tx = arm * (-f0 - f1 + f2 + f3)
    ty = arm * (-f0 + f1 + f2 - f3)
    tz = p[PARAM_KYAW] * (-f0 + f1 - f2 + f3)

    qw, qx, qy, qz = s[6], s[7], s[8], s[9]
    r = np.empty(9)
    r[0] = 1 - 2 * (qy * qy + qz * qz)
    r[1] = 2 * (qx * qy - qw * qz)
    r[2] = 2 * (qx * qz + qw * qy)
    r[3] = 2 * (qx * qy + qw * qz)
    r[4] = 1 - 2 * (qx * qx + qz * qz)
    r[5] = 2 * (qy * qz - qw * qx)
    r[6] = 2 * (qx * qz - qw * qy)
    r[7] = 2 * (qy * qz + qw * qx)
    r[8] = 1 - 2 * (qx * qx + qy * qy)

    vx, vy, vz = s[3], s[4], s[5]
    ux = vx - p[PARAM_WIND_X] - gx
    uy = vy - p[PARAM_WIND_Y] - gy
    uz = vz - p[PARAM_WIND_Z] - gz
    bx = r[0] * ux + r[3] * uy + r[6] * uz
    by = r[1] * ux + r[4] * uy + r[7] * uz
    bz = r[2] * ux + r[5] * uy + r[8] * uz
    kxy, kz = p[PARAM_KXY], p[PARAM_KZ]
    fbx = -kxy * bx
    fby = -kxy * by
    fbz = thrust - kz * bz
    fx = r[0] * fbx + r[1] * fby + r[2] * fbz
    fy = r[3] * fbx + r[4] * fby + r[5] * fbz
    fz = r[6] * fbx + r[7] * fby + r[8] * fbz

    wx, wy, wz = s[10], s[11], s[12]
    kr = p[PARAM_KROT]
    tx -= kr * wx
    ty -= kr * wy
    tz -= kr * wz

    s[20] = 0.0
    s[21] = 0.0
    s[22] = 0.0
    if p[PARAM_HAS_WALL] != 0.0 and s[0] + p[PARAM_REACH] > p[PARAM_WALL_X]:
        out = np.empty(6)
        _wall_contact(s, p, c, a, r, p[PARAM_WALL_X], out)
        fx += out[0]
        fy += out[1]
        fz += out[2]
        tx += r[0] * out[3] + r[3] * out[4] + r[6] * out[5]
        ty += r[1] * out[3] + r[4] * out[4] + r[7] * out[5]
        tz += r[2] * out[3] + r[5] * out[4] + r[8] * out[5]
    else:
        for k in range(a.shape[0]):
            a[k, 0] = 0.0
            a[k, 3] = 0.0

    m = p[PARAM_MASS]
    ax = fx / m
    ay = fy / m
    az = fz / m - G_MPS2

    # the floor: the vehicle stands on its landing gear and never sinks through the floor
    gear_h = p[PARAM_GEAR_H]
    pz_next = s[2] + (vz + az * dt) * dt
    floor_n = 0.0
    on_floor = pz_next <= gear_h
    if on_floor:
        if az < 0.0:
            floor_n = -az * m
            az = 0.0
        sp = math.sqrt(vx * vx + vy * vy)
        if sp > 0.0:
            dv = min(sp, FLOOR_FRICTION * floor_n / m * dt)
            ax -= dv / dt * vx / sp
            ay -= dv / dt * vy / sp
    sfz = fz + floor_n
    s[17] = (r[0] * fx + r[3] * fy + r[6] * sfz) / m
    s[18] = (r[1] * fx + r[4] * fy + r[7] * sfz) / m
    s[19] = (r[2] * fx + r[5] * fy + r[8] * sfz) / m

    vx += ax * dt
    vy += ay * dt
    vz += az * dt
    s[0] += vx * dt
    s[1] += vy * dt
    pz = s[2] + vz * dt
    if pz <= gear_h:
        pz = gear_h
        if vz < 0.0:
            vz = 0.0
    s[2] = pz
    s[3], s[4], s[5] = vx, vy, vz

    jx, jy, jz = p[PARAM_JX], p[PARAM_JY], p[PARAM_JZ]
    wx += (tx - (jz - jy) * wy * wz) / jx * dt
    wy += (ty - (jx - jz) * wz * wx) / jy * dt
    wz += (tz - (jy - jx) * wx * wy) / jz * dt

    if on_floor and thrust < m * G_MPS2 * REST_THRUST_FRACTION:
        # standing on the gear with the motors near idle: the attitude settles level. With
        # more thrust the body may pivot on its legs (and take off tilted), as a real
        # Crazyflie does when its controller asks for a tilt on the ground.
        yaw = math.atan2(r[3], r[0])
        qw, qx, qy, qz = math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)
        wx = 0.0
        wy = 0.0
        wz *= 0.5
    h = 0.5 * dt
    nqw = qw + h * (-qx * wx - qy * wy - qz * wz)
    nqx = qx + h * (qw * wx + qy * wz - qz * wy)
    nqy = qy + h * (qw * wy - qx * wz + qz * wx)
    nqz = qz + h * (qw * wz + qx * wy - qy * wx)
    n = 1.0 / math.sqrt(nqw * nqw + nqx * nqx + nqy * nqy + nqz * nqz)
    s[6], s[7], s[8], s[9] = nqw * n, nqx * n, nqy * n, nqz * n
    s[10], s[11], s[12] = wx, wy, wz
    s[23] = 1.0 if on_floor else 0.0
    s[24] += dt
