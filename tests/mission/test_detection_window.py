"""The detector's still window, kept as it streams, gives what the window's definition gives:
the same numbers, to the bit, as a direct computation over the samples of the last
``still_window_s`` (the flights depend on them being exactly these)."""

from __future__ import annotations

import math
import random

from groundstation.mission.detection import ContactDetector, DetectionConfig, Telemetry


def _direct(samples: list[tuple[float, float | None, float, float]], cfg: DetectionConfig,
            ) -> tuple[float | None, float | None, float | None]:
    """(pitch rate, climb rate, wall speed) from the kept samples (t, h, pitch, z), by the
    definition: the two-pass least-squares slope, the end-to-end rates."""
    t = samples[-1][0]
    span = t - samples[0][0]
    if span < 0.6 * cfg.still_window_s:
        return None, None, None
    pitch_rate = (samples[-1][2] - samples[0][2]) / span
    n = len(samples)
    mt = sum(s[0] for s in samples) / n
    mz = sum(s[3] for s in samples) / n
    den = sum((s[0] - mt) ** 2 for s in samples)
    climb = sum((s[0] - mt) * (s[3] - mz) for s in samples) / den if den > 0.0 else None
    ranged = [(s[0], s[1]) for s in samples if s[1] is not None]
    wall = None
    if len(ranged) >= 2 and ranged[-1][0] - ranged[0][0] >= 0.3 * cfg.still_window_s:
        wall = (ranged[-1][1] - ranged[0][1]) / (ranged[-1][0] - ranged[0][0])
    return pitch_rate, climb, wall


def test_the_streaming_window_matches_the_direct_computation_bit_for_bit():
    rng = random.Random(7)
    cfg = DetectionConfig()
    d = ContactDetector(cfg)
    kept: list[tuple[float, float | None, float, float]] = []
    t = 0.0
    for _ in range(400):
        t += rng.choice((0.01, 0.01, 0.02, 0.0))  # repeated and skipped ticks too
        r = rng.choice((None, rng.uniform(0.05, 0.3), math.nan, 0.0))
        pitch = rng.uniform(-0.1, 1.1)
        z = 1.0 + rng.gauss(0.0, 0.01)
        d.update(Telemetry(t, (1.0, 0.0, z), (0.0, 0.0, 0.0), (0.0, pitch, 0.0), r), 1.0)
        h = r * math.cos(pitch) if r is not None and math.isfinite(r) and r > 0.0 else None
        kept.append((t, h, pitch, z))
        while t - kept[0][0] > cfg.still_window_s + 1e-9:
            kept.pop(0)
        assert (d.pitch_rate_radps, d.climb_rate_mps, d.wall_speed_mps) == _direct(kept, cfg)


def test_the_perched_test_stops_where_the_listed_conditions_say():
    """The per-tick perched test (first failing condition ends it) and the list of failing
    conditions agree on every sample: contact or not, level or pitched, still or not."""
    rng = random.Random(11)
    d = ContactDetector()
    t = 0.0
    seen = set()
    for _ in range(600):
        t += 0.01
        pitch = rng.choice((0.0, 0.05, 0.95, 1.0, 1.05, 1.2))
        roll = rng.choice((0.0, 0.02, 0.15))
        v = rng.choice((0.0, 0.01, 0.2))
        r = rng.choice((None, 0.09, 0.3, 2.0))
        tel = Telemetry(t, (1.0, 0.0, 1.0 + rng.gauss(0.0, 0.002)), (v, 0.0, v / 3),
                        (roll, pitch, 0.0), r)
        d.update(tel, 1.0)
        for theta_d in (0.0, 1.0):
            holds = d._conditions_hold(tel, pitch, theta_d)
            assert holds == (not d.perched_conditions(tel, theta_d))
            seen.add((holds, d.contact))
    assert seen == {(False, False), (False, True), (True, True)}  # every case was met


def test_telemetry_keeps_its_fields_defaults_and_frozenness():
    import dataclasses

    import pytest

    tel = Telemetry(1.0, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.1, 0.0), front_range_m=0.3)
    assert (tel.acc_g, tel.battery_v, tel.front_range_m) == (None, None, 0.3)
    assert tel == Telemetry(t_s=1.0, pos_m=(0.0, 0.0, 1.0), vel_mps=(0.0, 0.0, 0.0),
                            rpy_rad=(0.0, 0.1, 0.0), front_range_m=0.3)
    assert dataclasses.replace(tel, battery_v=3.9).battery_v == 3.9
    with pytest.raises(dataclasses.FrozenInstanceError):
        tel.t_s = 2.0  # type: ignore[misc]


def test_tilt_clamps_as_min_and_max_did():
    from groundstation.mission.detection import tilt_rad

    for roll, pitch in ((0.0, 0.0), (0.3, -1.2), (math.pi, 0.0), (1e-9, 3.0), (math.nan, 0.1)):
        c = math.cos(roll) * math.cos(pitch)
        assert tilt_rad(roll, pitch) == math.acos(max(-1.0, min(1.0, c)))
