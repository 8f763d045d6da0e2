"""What every sensor model shares: the rotation and vector types and gravity (docs/frames.md)."""

from __future__ import annotations

Rotation = tuple[float, float, float, float, float, float, float, float, float]
"""Body->world rotation matrix, row-major (r00, r01, r02, r10, ..., r22)."""

Vec3 = tuple[float, float, float]

GRAVITY_MPS2 = 9.81
"""Gravity used to convert specific force to g (9.81, as the firmware has it; not 9.80665)."""
