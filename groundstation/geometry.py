"""Rotations between the project's Euler angles, rotation matrices and quaternions
(docs/frames.md).

Euler angles are right-handed Z-Y-X (yaw about z, then pitch about y, then roll about x),
in radians; quaternions are Hamilton, scalar first, ``(w, x, y, z)``, unless a name says
otherwise (:func:`quaternion_xyzw_from_euler` gives Foxglove's order). Pure ``math``: the
flight, the recording and the simulator share these without importing one another.
"""

from __future__ import annotations

import math


def euler_from_quaternion(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float]:
    """Right-handed ZYX Euler angles (roll, pitch, yaw) in radians of a unit quaternion; the
    pitch is clamped to ±π/2 at the gimbal lock."""
    sinp = 2.0 * (qw * qy - qz * qx)
    sinp = 1.0 if sinp > 1.0 else (-1.0 if sinp < -1.0 else sinp)
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    pitch = math.asin(sinp)
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


def rotation_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, ...]:
    """R = Rz(yaw)·Ry(pitch)·Rx(roll), body → world, row by row (9 floats): ``R[0:3]`` is
    the world x row, ``R[6:9]`` the world z row (``R[8]`` = cos roll · cos pitch)."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(yaw), math.sin(yaw)
    return (cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,
            sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf,
            -st, ct * sf, ct * cf)


def quaternion_from_euler(
    roll: float, pitch: float, yaw: float
) -> tuple[float, float, float, float]:
    """The unit quaternion ``(w, x, y, z)`` of ZYX Euler angles (radians)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def quaternion_xyzw_from_euler(
    roll: float, pitch: float, yaw: float
) -> tuple[float, float, float, float]:
    """The same quaternion as :func:`quaternion_from_euler`, in Foxglove's ``(x, y, z, w)``."""
    w, x, y, z = quaternion_from_euler(roll, pitch, yaw)
    return x, y, z, w
