"""A flight keeps nothing per tick: its memory is bounded whatever its length."""

from __future__ import annotations

import gc
import tracemalloc

import numpy as np
import pytest

from groundstation.flight.telemetry_out import TickTiming
from groundstation.flight.timings import EXACT_TICKS, RECENT_TIMINGS, TickTimings
from groundstation.mission import loader

from .conftest import MISSIONS

PER_TICK_LIMIT_B = 60
"""Retained bytes a tick allowed between the two samples (it was over 1 kB a tick)."""
FIRST_SAMPLE_S = 12.0
"""Mission time of the first sample: after the bounded buffers are full (the recent tick
timings keep 10 s, :data:`RECENT_TIMINGS`), so what still grows after it is retained per
tick. Sampled earlier, their filling reads as 60-70 B a tick."""
SECOND_SAMPLE_S = 2 * FIRST_SAMPLE_S
"""12 s later: 1200 ticks, over which a few kB of allocator noise is a few B a tick."""


def test_a_longer_lockstep_flight_retains_nothing_more(tmp_path):
    from groundstation.flight.session import FlightOptions, FlightSession

    text = (MISSIONS / "hover.yaml").read_text()
    mission, problems = loader.check_text(
        text.replace("  - hover:\n      duration_s: 5", "  - hover:\n      duration_s: 23"),
        "long-hover.yaml")
    assert mission is not None, problems
    samples: dict[float, int] = {}

    def on_tick(_session, t_s: float) -> None:
        for at in (FIRST_SAMPLE_S, SECOND_SAMPLE_S):  # mission time; the hover ends at 25 s
            if at not in samples and t_s >= at:
                gc.collect()
                samples[at] = tracemalloc.get_traced_memory()[0]

    tracemalloc.start(1)
    try:
        session = FlightSession(mission, FlightOptions(speed="max", seed=0, record=False,
                                                       log_dir=str(tmp_path), on_tick=on_tick))
        result = session.run()
    finally:
        tracemalloc.stop()
    assert result.ok, result.reason
    per_tick = (samples[SECOND_SAMPLE_S] - samples[FIRST_SAMPLE_S]) \
        / ((SECOND_SAMPLE_S - FIRST_SAMPLE_S) * mission.loop_rate_hz)
    print(f"{per_tick:.1f} B a tick retained between {FIRST_SAMPLE_S:.0f} and "
          f"{SECOND_SAMPLE_S:.0f} s")
    assert per_tick < PER_TICK_LIMIT_B, f"{per_tick:.0f} B a tick retained"


def _timing(k: int, late_ns: int) -> TickTiming:
    return TickTiming(k, 10_000_000 * k, 10_000_000 * k + late_ns, 0, 0, 0.0, False)


def test_the_timings_count_every_tick_and_keep_the_recent():
    timings = TickTimings()
    late = [(k * 7919) % 3_000_000 for k in range(EXACT_TICKS + 5000)]
    for k, ns in enumerate(late[:EXACT_TICKS]):
        timings.append(_timing(k, ns))
    exact = np.array(late[:EXACT_TICKS]) / 1e6
    assert timings.lateness_ms() == (float(np.percentile(exact, 50)),
                                     float(np.percentile(exact, 99)), float(exact.max()))
    for k, ns in enumerate(late[EXACT_TICKS:], EXACT_TICKS):
        timings.append(_timing(k, ns))
    assert len(timings) == len(late)
    assert timings[-1].tick == len(late) - 1 and len(timings[-100:]) == 100
    with pytest.raises(IndexError):
        timings[len(late) - RECENT_TIMINGS - 1]
    p50, p99, top = timings.lateness_ms()
    every = np.array(late) / 1e6
    assert top == float(every.max())
    assert p50 == pytest.approx(float(np.percentile(every, 50)), abs=0.011)
    assert p99 == pytest.approx(float(np.percentile(every, 99)), abs=0.011)
