"""The control loop's tick timings, in bounded memory: the recent ticks for the console's
figures and the whole flight's lateness statistics for the result.

Lateness is a tick's start minus its schedule (clock ns; the result reports ms). The
result's p50 / p99 are numpy's (linear interpolation) over every tick of a flight up to
:data:`EXACT_TICKS` ticks; beyond, over a fixed histogram of :data:`HIST_BIN_NS` bins (each
percentile then the upper edge of its bin: within 10 µs). The maximum is always exact.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from itertools import islice
from typing import overload

import numpy as np

from groundstation.flight.telemetry_out import TickTiming

RECENT_TIMINGS = 1000
"""The last ticks kept whole (10 s at 100 Hz): the console's window reads the last 100."""
EXACT_TICKS = 30_000
"""Lateness kept per tick up to this many ticks (5 min at 100 Hz, 240 kB)."""
HIST_BIN_NS = 10_000
"""The histogram's bin, 10 µs."""
HIST_BINS = 100_000
"""Bins up to 1 s of lateness (800 kB, reserved with the timings); later ticks count in the
last bin."""


class TickTimings(Sequence[TickTiming]):
    """Every tick's :class:`TickTiming` appended; ``len`` counts them all, indexing reaches
    only the last :data:`RECENT_TIMINGS` (an older index raises ``IndexError``)."""

    def __init__(self) -> None:
        self._recent: deque[TickTiming] = deque(maxlen=RECENT_TIMINGS)
        self._n = 0
        self._exact = np.zeros(EXACT_TICKS, np.int64)
        self._hist = np.zeros(HIST_BINS, np.int64)
        self._hist.fill(0)  # its pages touched now, not when the flight reaches EXACT_TICKS
        self._binned = False
        self._max_ns: int | None = None

    def append(self, t: TickTiming) -> None:
        late = t.start_ns - t.scheduled_ns
        if self._n < EXACT_TICKS:
            self._exact[self._n] = late
        else:
            if not self._binned:  # the exact series is full: from now on, bins
                self._binned = True
                self._hist += np.bincount(_bins(self._exact), minlength=HIST_BINS)
            self._hist[min(max(late // HIST_BIN_NS, 0), HIST_BINS - 1)] += 1  # as _bins
        self._max_ns = late if self._max_ns is None or late > self._max_ns else self._max_ns
        self._n += 1
        self._recent.append(t)

    def __len__(self) -> int:
        return self._n

    @overload
    def __getitem__(self, i: int) -> TickTiming: ...
    @overload
    def __getitem__(self, i: slice) -> list[TickTiming]: ...

    def __getitem__(self, i: int | slice) -> TickTiming | list[TickTiming]:
        first = self._n - len(self._recent)
        if isinstance(i, slice):
            return self._slice(range(self._n)[i], first)
        k = i + self._n if i < 0 else i
        if not first <= k < self._n:
            raise IndexError(f"tick timing {i} is not kept (the last {RECENT_TIMINGS} are)")
        return self._recent[k - first]

    def _slice(self, r: range, first: int) -> list[TickTiming]:
        """The timings of the indexes ``r`` (all kept, else ``IndexError``), read from the
        deque's nearer end in one pass (the console's window is its last few)."""
        if not r:
            return []
        lo, hi = min(r[0], r[-1]), max(r[0], r[-1])
        if lo < first or hi >= self._n:
            bad = lo if lo < first else hi
            raise IndexError(f"tick timing {bad} is not kept (the last {RECENT_TIMINGS} are)")
        recent = self._recent
        # the kept span [lo, hi] as positions from the deque's right end
        tail = list(islice(reversed(recent), self._n - 1 - hi, self._n - lo))
        tail.reverse()
        return tail[::r.step]

    def lateness_ms(self) -> tuple[float, float, float]:
        """(p50, p99, max) of every tick's lateness, ms (zeros without ticks)."""
        if self._n == 0:
            return 0.0, 0.0, 0.0
        top = float(self._max_ns) / 1e6 if self._max_ns is not None else 0.0
        if not self._binned:
            lat = self._exact[:self._n] / 1e6
            return float(np.percentile(lat, 50)), float(np.percentile(lat, 99)), top
        cum = np.cumsum(self._hist)

        def pct(q: float) -> float:
            b = int(np.searchsorted(cum, q / 100 * (self._n - 1), side="right"))
            return min((b + 1) * HIST_BIN_NS / 1e6, top)

        return pct(50), pct(99), top


def _bins(late_ns: np.ndarray) -> np.ndarray:
    return np.clip(late_ns // HIST_BIN_NS, 0, HIST_BINS - 1)
