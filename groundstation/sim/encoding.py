"""Compressed encodings the firmware uses on the link (quaternions in 32 bits)."""

from __future__ import annotations

import math

_SQRT1_2 = math.sqrt(0.5)


def compress_quaternion(qx: float, qy: float, qz: float, qw: float) -> int:
    """The firmware's ``quatcompress``: index of the largest component, then three 10-bit
    fields (sign + 9-bit magnitude in units of 1/(511·√2))."""
    q = (qx, qy, qz, qw)
    largest = max(range(4), key=lambda i: abs(q[i]))
    negate = q[largest] < 0
    comp = largest
    for i in range(4):
        if i != largest:
            negbit = int((q[i] < 0) ^ negate)
            mag = int(511 * (abs(q[i]) / _SQRT1_2) + 0.5)
            comp = (comp << 10) | (negbit << 9) | min(mag, 511)
    return comp & 0xFFFFFFFF
