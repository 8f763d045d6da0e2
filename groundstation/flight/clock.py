"""One clock interface for the control loop, real or simulated (docs/architecture.md, the
control loop).

The loop only ever asks for ``now_ns()`` and ``sleep_until_ns(deadline)``: deadlines are
absolute (tick k is due at ``t0 + k·period``), so a late tick never shifts the ones after it,
and the same loop code runs on the wall clock and in lockstep with the simulator.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

from groundstation.recording.timebase import TimeBase

SPIN_NS = 200_000
"""The last 0.2 ms before a deadline are spent yielding instead of sleeping: Linux's
``clock_nanosleep`` overshoots by 50-100 µs, which alone would use a tenth of the 1 ms budget."""


class Clock(Protocol):
    lockstep: bool

    def now_ns(self) -> int:
        """Monotonic nanoseconds since an arbitrary origin."""
        ...

    def sleep_until_ns(self, deadline_ns: int) -> None:
        """Return at (not before) ``deadline_ns``; at once if it has passed."""
        ...


class RealClock:
    """``time.perf_counter_ns`` with absolute deadlines."""

    lockstep = False

    def now_ns(self) -> int:
        return time.perf_counter_ns()

    def sleep_until_ns(self, deadline_ns: int) -> None:
        perf = time.perf_counter_ns
        while True:
            remaining = deadline_ns - perf()
            if remaining <= 0:
                return
            if remaining > SPIN_NS:
                time.sleep((remaining - SPIN_NS) * 1e-9)
            else:
                time.sleep(0)  # yield the GIL; cflib's threads keep running


class VirtualClock:
    """Simulated time that only moves when the loop sleeps: each sleep advances the lockstep
    simulator by exactly the time asked for, so a seeded run repeats bit for bit."""

    lockstep = True

    def __init__(self, advance_s: Callable[[float], None], start_ns: int = 0) -> None:
        self._advance_s = advance_s
        self._now_ns = start_ns

    def now_ns(self) -> int:
        return self._now_ns

    def sleep_until_ns(self, deadline_ns: int) -> None:
        if deadline_ns > self._now_ns:
            self._advance_s((deadline_ns - self._now_ns) * 1e-9)
            self._now_ns = deadline_ns


class ClockTimeBase(TimeBase):
    """Recording timestamps from a :class:`Clock`: wall time at the start plus clock time, so a
    lockstep recording's log times depend on the seed only (and the start date)."""

    def __init__(self, clock: Clock) -> None:
        super().__init__()
        object.__setattr__(self, "_clock", clock)
        object.__setattr__(self, "_clock0_ns", clock.now_ns())

    def now_ns(self) -> int:
        clock: Clock = self._clock  # type: ignore[attr-defined]
        return self.log_ns(clock.now_ns())

    def log_ns(self, clock_ns: int) -> int:
        """The log time of an instant read on the clock earlier (e.g. a packet's arrival)."""
        return self.wall0_ns + (clock_ns - self._clock0_ns)  # type: ignore[attr-defined]
