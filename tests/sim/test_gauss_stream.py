"""The sensors' Gaussian stream hands out ``random.Random.gauss``'s numbers bit for bit (the
fake's flights stay seed-for-seed identical only if it does)."""

from __future__ import annotations

import random
import struct

from groundstation.sim.sensors.gauss_stream import BLOCK, GaussStream


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


def test_the_stream_repeats_random_gauss_bit_for_bit_across_refills_and_compiled_draws():
    ref, stream = random.Random(7), GaussStream(random.Random(7))
    for i in range(2 * BLOCK + 100):  # three refills, a mix of means and deviations
        mu, sigma = (0.0, 1.0) if i % 3 else (1.5, 0.37)
        if i % 7 == 0:  # a compiled consumer: the next z by the cursor, then mu + z * sigma
            stream.ensure(1)
            j = stream.at.item(0)
            stream.at[0] = j + 1
            got = mu + stream.z.item(j) * sigma
        else:
            got = stream.gauss(mu, sigma)
        assert _bits(got) == _bits(ref.gauss(mu, sigma)), i


def test_a_pending_second_of_a_pair_is_handed_out_first():
    ref, rng = random.Random(3), random.Random(3)
    ref.gauss()
    rng.gauss()  # the generator now holds the pair's second number
    stream = GaussStream(rng)
    assert [stream.gauss() for _ in range(5)] == [ref.gauss() for _ in range(5)]
