"""The link's fault draws (which stream packets are lost, and how late the rest arrive) and
its counters (what crossed it).

Every draw is a function of the seed, the direction, the sim time, the packet's bytes and how
many identical packets came before it in that millisecond, not of the order in which packets
reach the fake: the host's threads interleave cflib's own packets with the flight loop's
differently from one run to the next, and with a sequential generator every later draw would
shift, so a lossy lockstep flight would not repeat (docs/fake-crazyflie.md, link faults).
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

from groundstation.sim.faults import Faults

_KEY = struct.Struct("<qBqB")
"""A draw's key before the packet's bytes: seed, direction, sim time (ms), header."""
_FIRST = bytes(4)
"""The count suffix of the first such packet in its millisecond (0, 4 bytes)."""
_BLAKE2B_8 = hashlib.blake2b(digest_size=8)
"""An empty 8-byte BLAKE2b: each draw hashes into a copy (cheaper than building one)."""


@dataclass
class LinkCounters:
    """What crossed the simulated link, for tests and link-health displays."""

    up_packets: int = 0
    up_lost: int = 0
    down_packets: int = 0
    down_lost: int = 0
    ignored: int = 0
    """Unknown, short or malformed packets: dropped without any effect."""
    setpoints: int = 0


class LinkDraws:
    """The per-packet draws of one vehicle's link faults (``faults`` is read at every draw)."""

    def __init__(self, seed: int, faults: Faults) -> None:
        self._seed = seed
        self.faults = faults
        self._draw_ms = -1
        self._draw_seen: dict[bytes, int] = {}

    def delay_ms(self, direction: int, hdr: int, data: bytes, now_ms: int) -> int:
        """Added one-way latency of a stream packet, ms: latency plus a uniform share of
        the jitter (``direction`` 1 up, 3 down)."""
        f = self.faults
        if not f.latency_ms and not f.jitter_ms:
            return 0
        jitter = self.draw(direction, hdr, data, now_ms) * f.jitter_ms if f.jitter_ms else 0.0
        return round(f.latency_ms + jitter)

    def draw(self, direction: int, hdr: int, data: bytes, now_ms: int) -> float:
        """A uniform draw in [0, 1) for one packet's loss or jitter, from the seed, the
        direction (0/1 up loss/jitter, 2/3 down), the sim time, the packet's bytes and how
        many identical packets came before it in this millisecond."""
        if self._draw_ms != now_ms:
            self._draw_ms = now_ms
            self._draw_seen.clear()
        key = _KEY.pack(self._seed, direction, now_ms, hdr & 0xFF) + data
        seen = self._draw_seen
        n = seen.get(key, 0)
        seen[key] = n + 1
        h = _BLAKE2B_8.copy()
        h.update(key)
        h.update(n.to_bytes(4, "little") if n else _FIRST)
        return int.from_bytes(h.digest(), "little") / 18446744073709551616.0
