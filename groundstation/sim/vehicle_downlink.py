"""The vehicle's side of the link towards the host: what goes down, and how the fake's link
faults treat it (docs/fake-crazyflie.md, faults).

Request/reply traffic (``_reply``) is reliable and immediate, as the radio's link-layer
retries make it; stream traffic (``_stream``: log data, console text) is subject to the
configured downlink loss, latency and jitter, drawn by :class:`~groundstation.sim.link_draws.
LinkDraws` so that a seeded run repeats, and delayed packets wait in a heap that the tick
scheduler releases in order. :class:`DownlinkSender` is a part of
:class:`~groundstation.sim.vehicle.SimVehicle`, which owns the state it uses (``downlink``,
``faults``, ``counters``, ``now_ms``, ``_blacked_out()``, the link draws and the delay heap)
and calls these under its lock.
"""

from __future__ import annotations

import heapq
from typing import TYPE_CHECKING, Any

from groundstation.sim.crtp.ports import PORT_CONSOLE, PORT_LOG, header

if TYPE_CHECKING:
    from groundstation.sim.downlink import Downlink

_LOG_DATA_HEADER = header(PORT_LOG, 2)


class DownlinkSender:
    """Sending towards the host, with the fake's link faults (see the module)."""

    downlink: Downlink | None
    faults: Any
    counters: Any
    now_ms: int
    _stats_window: list[int]
    _link: Any
    _down_last_release: dict[int, int]
    _seq: int
    _down_delayed: list[tuple[int, int, int, bytes]]

    def _reply(self, port: int, ch: int, data: bytes) -> None:
        """Request/reply traffic: reliable (link-layer retries), immediate."""
        dl = self.downlink
        if dl is None or self._blacked_out():
            return
        self.counters.down_packets += 1
        dl.put(header(port, ch), data)

    def _stream(self, port: int, ch: int, data: bytes) -> None:
        """Stream traffic: subject to downlink loss and latency."""
        if self.downlink is not None:
            self._stream_packet(header(port, ch), data)

    def _stream_packet(self, hdr: int, data: bytes) -> None:
        """One stream packet with its CRTP header ``hdr``, a downlink attached."""
        self.counters.down_packets += 1
        window = self._stats_window
        window[2] += 1
        f = self.faults
        now = self.now_ms
        if now / 1000.0 < f.blackout_until_s or (
            f.downlink_loss and self._link.draw(2, hdr, data, now) < f.downlink_loss
        ):
            self.counters.down_lost += 1
            window[3] += 1
            return
        delay = self._link.delay_ms(3, hdr, data, now) if f.latency_ms or f.jitter_ms else 0
        if delay:
            release = max(now + delay, self._down_last_release.get(hdr, 0))
            self._down_last_release[hdr] = release
            self._seq += 1
            heapq.heappush(self._down_delayed, (release, self._seq, hdr, data))
            return
        self.downlink.put(hdr, data)  # type: ignore[union-attr]

    def _stream_log(self, payloads: list[bytes]) -> None:
        """Log data packets, in order, as ``_stream`` sends each: the checks done once for
        all when no downlink fault is active (the common case), else packet by packet."""
        dl = self.downlink
        if dl is None or not payloads:
            return
        f = self.faults
        if (f.downlink_loss or f.latency_ms or f.jitter_ms
                or self.now_ms / 1000.0 < f.blackout_until_s):
            for data in payloads:
                self._stream_packet(_LOG_DATA_HEADER, data)
            return
        n = len(payloads)
        self.counters.down_packets += n
        self._stats_window[2] += n
        put = dl.put
        for data in payloads:
            put(_LOG_DATA_HEADER, data)

    def _console(self, text: str) -> None:
        raw = text.encode()
        for i in range(0, len(raw), 30):
            self._stream(PORT_CONSOLE, 0, raw[i : i + 30])

