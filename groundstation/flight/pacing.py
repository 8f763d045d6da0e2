"""When each control tick runs: absolute deadlines, the phase lock to the telemetry, overruns.

Tick k is due at ``t0 + k·period``, so a late tick never shifts the ones after it
(docs/architecture.md, the tick pipeline). In real time the ticks are phase-locked to the
telemetry: the loop wakes ``TRIGGER_WINDOW_NS`` before the deadline and starts the tick as
soon as the state sample arrives (or at the deadline without one), and t0 drifts slowly so
that samples land mid-window: telemetry-to-setpoint latency is then the wake-up time, not up
to a period of waiting. Lateness is measured from when the tick was due: the sample's arrival
within the window, else the deadline. A tick later than a whole period is an overrun: the
ticks it covered are skipped and counted, never run in a burst. In lockstep the clock only
moves when the loop sleeps, so the deadlines are met exactly.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import NamedTuple, Protocol

from groundstation.flight.clock import Clock

TRIGGER_WINDOW_NS = 8_000_000
"""Real time: the loop waits up to this long before a deadline for the state sample; the phase
lock keeps arrivals mid-window, so ±4 ms of radio and scheduling jitter still catch the tick."""
WINDOW_MAX_FRACTION = (4, 5)
"""The window is at most this fraction of the period (numerator, denominator), so that a fast
loop still has time to compute after the sample."""
PHASE_JUMP_FRACTION = 4
"""An arrival further than window/4 from mid-window moves t0 there at once (the start, a
reconnection); nearer, t0 follows slowly (crystal drift)."""
PHASE_GAIN_DIVISOR = 20
"""Near mid-window t0 moves by a twentieth of the error per tick, at most ``PHASE_STEP_NS``."""
PHASE_STEP_NS = 20_000
"""Largest shift of the loop's phase per tick when locking onto the telemetry."""


class TriggerSource(Protocol):
    """The telemetry's "a state sample arrived" signal (:class:`TelemetryStore`)."""

    @property
    def fresh(self) -> _EventLike: ...
    @property
    def trigger_rx_ns(self) -> int: ...


class _EventLike(Protocol):
    def is_set(self) -> bool: ...
    def clear(self) -> None: ...
    def wait(self, timeout: float | None = None) -> bool: ...


class Beat(NamedTuple):
    """One tick's timing as the pacer decided it (clock nanoseconds). A named tuple: one is
    built every tick."""

    k: int
    """The tick's index (after skipping the ticks an overrun covered)."""
    deadline_ns: int
    """When the tick is due on the grid (the mission clock reads this)."""
    due_ns: int
    """When it was due in fact: the sample's arrival within the window, else the deadline."""
    start_ns: int
    """When it started."""
    overrun: bool
    """It started more than a period late."""


_new = tuple.__new__
"""``_new(Beat, (k, deadline_ns, due_ns, start_ns, overrun))``: a :class:`Beat` without the
named tuple's keyword-capable ``__new__`` (a third of the cost, once a tick)."""


class Pacer:
    """The loop's deadlines (see the module docstring). :meth:`wait` sleeps until the next
    tick and returns its :class:`Beat`; :meth:`advance` moves to the following one."""

    def __init__(self, clock: Clock, period_ns: int, store: TriggerSource,
                 *, phase_locked: bool, naive: bool = False) -> None:
        self.clock = clock
        self.period_ns = period_ns
        self.store = store
        self.phase_locked = phase_locked
        """Real time: wait for the telemetry (lockstep: the deadlines alone)."""
        self.naive = naive and phase_locked
        """``sleep(period)`` after each tick, the common script pattern (the benchmark's
        baseline): no deadlines, no overruns, it just drifts."""
        num, den = WINDOW_MAX_FRACTION
        self.window_ns = min(TRIGGER_WINDOW_NS, period_ns * num // den)
        self.t0_ns = clock.now_ns() + period_ns
        self.k = 0
        self.overruns = 0
        self.skipped_ticks = 0

    def wait(self) -> Beat:
        """Sleep until tick ``k`` is due (and, phase-locked, its sample is in); account for
        an overrun."""
        clock = self.clock
        period = self.period_ns
        deadline = self.t0_ns + self.k * period
        due = deadline
        if not self.phase_locked:  # lockstep: the deadline alone (naive implies phase-locked)
            clock.sleep_until_ns(deadline)
        elif self.naive:
            if self.k:
                time.sleep(period / 1e9)
        else:
            window = self.window_ns
            store = self.store
            clock.sleep_until_ns(deadline - window)
            remaining = deadline - clock.now_ns()
            if remaining > 0:
                store.fresh.wait(remaining / 1e9)
            rx = store.trigger_rx_ns
            if store.fresh.is_set():
                store.fresh.clear()
                due = min(deadline, max(rx, deadline - window))
                # steer t0 so arrivals sit in the middle of the window: jump there when
                # far off, then follow crystal drift slowly
                err = rx - (deadline - window // 2)
                if abs(err) > window // PHASE_JUMP_FRACTION:
                    self.t0_ns += err
                else:
                    self.t0_ns += max(-PHASE_STEP_NS,
                                      min(PHASE_STEP_NS, err // PHASE_GAIN_DIVISOR))
            else:
                clock.sleep_until_ns(deadline)
        start = clock.now_ns()
        if start - due > period and not self.naive:  # an overrun
            missed = (start - due) // period
            self.overruns += 1
            self.skipped_ticks += int(missed)
            self.k += int(missed)
            return _new(Beat, (self.k, self.t0_ns + self.k * period, due, start, True))
        return _new(Beat, (self.k, deadline, due, start, False))

    def advance(self) -> None:
        """On to the next tick."""
        self.k += 1


LOCKSTEP_POLL_S = 0.01
"""Lockstep: :func:`wait_for` advances the simulator in steps this long between polls."""
REALTIME_POLL_S = 0.005
"""Real time: :func:`wait_for` polls this often."""


def wait_for(clock: Clock, cond: Callable[[], bool], timeout_s: float) -> bool:
    """Poll ``cond`` for up to ``timeout_s``; in lockstep the simulator is advanced
    meanwhile (``LOCKSTEP_POLL_S`` per poll), in real time it runs on its own."""
    if clock.lockstep:
        steps = int(timeout_s / LOCKSTEP_POLL_S)
        step_ns = round(LOCKSTEP_POLL_S * 1e9)
        for _ in range(steps):
            if cond():
                return True
            clock.sleep_until_ns(clock.now_ns() + step_ns)
        return cond()
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(REALTIME_POLL_S)
    return cond()
