"""The sensors' normal samples, ``random.Random.gauss``'s sequence drawn ahead in blocks.

Every sensor of the fake draws its noise as ``mu + z·sigma`` from one seeded
``random.Random`` (same seed, same numbers). ``gauss`` is pure Python and the compiled 100 Hz
loop cannot call it, so this stream computes the same sequence of ``z`` ahead
(``sensors_kernel.fill_gauss``: CPython's Box–Muller pairs from the generator's own
Mersenne Twister words, two per ``random()``) and hands them out in order, to compiled
consumers through ``z`` and the cursor ``at`` and to Python ones through ``gauss``. As long
as every consumer draws from the stream (never from the generator itself), each gets exactly
the number it got before.
"""

from __future__ import annotations

import random

import numpy as np

from groundstation.sim import sensors_kernel as sk

BLOCK = 4096
"""Samples drawn at a time (about 5 s of the fake's flight)."""


class GaussStream:
    """``gauss(mu, sigma)`` like ``random.Random.gauss``, from samples drawn ahead."""

    __slots__ = ("_rng", "at", "z")

    def __init__(self, rng: random.Random) -> None:
        self._rng = rng
        self.z = np.zeros(0)
        """The samples drawn ahead; ``z[at[0]]`` is the next one."""
        self.at = np.zeros(1, dtype=np.int64)
        pending = rng.gauss_next  # type: ignore[attr-defined]
        if pending is not None:  # the generator holds the second of a pair already
            rng.gauss_next = None  # type: ignore[attr-defined]
            self.z = np.array([pending])

    def ensure(self, n: int) -> None:
        """At least ``n`` samples ahead (call before handing ``z``/``at`` to compiled code)."""
        if self.at.item(0) + n > self.z.size:
            self._refill()

    def _refill(self) -> None:
        left = self.z[self.at.item(0) :]
        # the generator's next 32-bit words in the order random() would take them
        # (getrandbits fills its integer from the least significant word up)
        words = np.frombuffer(
            self._rng.getrandbits(64 * BLOCK).to_bytes(8 * BLOCK, "little"), dtype="<u4"
        )
        z = np.empty(left.size + BLOCK)
        z[: left.size] = left
        sk.fill_gauss(z, left.size, words)
        self.z = z
        self.at[0] = 0

    def gauss(self, mu: float = 0.0, sigma: float = 1.0) -> float:
        """The next sample, as ``mu + z * sigma`` (``random.Random.gauss``'s expression)."""
        i = self.at.item(0)
        if i >= self.z.size:
            self._refill()
            i = 0
        self.at[0] = i + 1
        return mu + self.z.item(i) * sigma
