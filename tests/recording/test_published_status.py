"""The published status (``StatusPublisher.tick``): refreshed at 10 Hz of ticks, and at once on
the tick the state, the step, the message or the failsafe changes."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from groundstation.flight.status import FlightState, FlightStatus
from groundstation.flight.telemetry_out import STATUS_EVERY, StatusPublisher, TickTiming

TIMINGS = [TickTiming(k, 0, 1000 * k, 0, 0, 0.0, False) for k in range(100)]


def _tick(pub: StatusPublisher, k: int, *, step: int = 0, held: bool = False) -> None:
    m = SimpleNamespace(finite=True, complete=True, telemetry=None,
                        pos_m=np.array([0.0, 0.0, 0.01 * k]), vel_mps=np.zeros(3),
                        rpy_rad=np.zeros(3))
    out = SimpleNamespace(phase="free", step_index=step, step_name=f"s{step}", activity="",
                          reference=SimpleNamespace(pos_m=np.array([0.0, 0.0, 1.0]),
                                                    theta_d_rad=0.0))
    executor = SimpleNamespace(detector=SimpleNamespace(contact=False, perched=False),
                               done=False, failed=False)
    pub.tick(0.01 * k, m, out, SimpleNamespace(as_tuple=lambda: (0.0, 0.0, 0.0, 30000)), {},
             0.0, executor=executor, held=held, timings=TIMINGS[:k], overruns=0, recorder=None,
             link_stats={}, ctl=SimpleNamespace(internals=lambda: {}))


def test_the_status_is_refreshed_every_tenth_tick_and_on_a_change():
    pushed: list[tuple[int, str, int, str]] = []
    pub = StatusPublisher(lambda st: pushed.append((st.ticks, st.state, st.step_index,
                                                    st.message)))
    pub.set_state(FlightState.FLYING, "taking off")
    for k in range(1, 31):
        _tick(pub, k)
    assert [p[0] for p in pushed[1:]] == [10, 20, 30]
    assert pub.status.pos_m == (0.0, 0.0, 0.3)
    assert pub.status.lateness_max_ms == 0.019  # refreshed at tick 20: the 20 ticks before
    pushed.clear()
    _tick(pub, 31, step=1)  # a new step: now
    pub.status.message = "contact"
    _tick(pub, 32, step=1)  # a new message: now
    _tick(pub, 33, step=1, held=True)  # held: now
    _tick(pub, 34, step=1, held=True)
    assert pushed == [(31, FlightState.FLYING, 1, "taking off"),
                      (32, FlightState.FLYING, 1, "contact"),
                      (33, FlightState.HELD, 1, "contact")]
    assert STATUS_EVERY == 10 and isinstance(pub.status, FlightStatus)


def test_the_published_lateness_is_the_last_window_of_every_tick_read_incrementally():
    import random

    from groundstation.flight.telemetry_out import LATENESS_QUANTILE, LATENESS_WINDOW
    from groundstation.flight.timings import TickTimings

    rng = random.Random(3)
    timings = TickTimings()
    pub = StatusPublisher(None)
    checked = 0
    for k in range(1, 731):
        timings.append(TickTiming(k, 0, rng.randrange(0, 5_000_000), 0, 0, 0.0, False))
        if k % 20 == 0 or rng.random() < 0.05:  # refreshes, and calls in between
            recent = sorted(pub._recent_lateness(timings))
            want = sorted((t.start_ns - t.scheduled_ns) / 1e6
                          for t in timings[-LATENESS_WINDOW:])
            assert recent == want
            assert recent[int(LATENESS_QUANTILE * (len(recent) - 1))] == \
                want[int(LATENESS_QUANTILE * (len(want) - 1))]
            checked += 1
    assert checked > 36
    fresh = TickTimings()  # a new flight's timings: from scratch
    fresh.append(TickTiming(1, 0, 7_000_000, 0, 0, 0.0, False))
    assert list(pub._recent_lateness(fresh)) == [7.0]
