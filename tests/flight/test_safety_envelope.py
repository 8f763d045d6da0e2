"""The safety envelope: whatever the controller produced, what leaves is finite and in range."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.flight.safety import EnvelopeLimits, SafetyEnvelope

ANY = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**9, 10**9))
LIMITS = EnvelopeLimits(max_tilt_free_deg=30.0, max_tilt_perch_deg=58.0)


@settings(max_examples=400, deadline=None)
@given(st.lists(st.tuples(ANY, ANY, ANY, ANY, st.sampled_from(["free", "perch", "ground"]),
                          st.booleans()), min_size=1, max_size=30))
def test_no_nan_or_out_of_range_setpoint_ever_leaves(commands):
    env = SafetyEnvelope(LIMITS)
    for roll, pitch, yaw, thrust, phase, rate_mode in commands:
        sp = env.apply(roll, pitch, yaw, thrust, phase, 0.01, rate_mode)
        values = sp.as_tuple()
        assert all(math.isfinite(v) for v in values)
        # angles never beyond the perch limit (the free limit is reached at the rate limit
        # after a perch); body rates never beyond the rate limit
        bound = LIMITS.max_body_rate_dps if sp.rate_mode else LIMITS.max_tilt_perch_deg
        assert abs(sp.roll_deg) <= bound + 1e-9
        assert abs(sp.pitch_deg) <= bound + 1e-9
        assert abs(sp.yawrate_dps) <= LIMITS.max_yaw_rate_dps
        assert isinstance(sp.thrust, int) and 0 <= sp.thrust <= LIMITS.thrust_max


def test_a_nan_repeats_the_last_good_setpoint():
    env = SafetyEnvelope(LIMITS)
    env.apply(1.0, 2.0, 3.0, 40000, "free", 0.01)
    sp = env.apply(math.nan, 2.0, 3.0, 40000, "free", 0.01)
    assert (sp.roll_deg, sp.pitch_deg, sp.thrust) == (1.0, 2.0, 40000)
    assert sp.yawrate_dps == 0.0 and "nan_guard" in sp.flags
    assert env.nan_guards == 1


def test_free_flight_tilt_is_clamped_but_the_perch_may_reach_58_degrees():
    env = SafetyEnvelope(LIMITS)
    for _ in range(20):
        free = env.apply(0.0, 57.0, 0.0, 50000, "free", 0.01)
    assert free.pitch_deg == 30.0 and "tilt_clamped" in free.flags
    for _ in range(20):
        perch = env.apply(0.0, 57.0, 0.0, 50000, "perch", 0.01)
    assert perch.pitch_deg == 57.0


def test_angle_steps_are_rate_limited():
    env = SafetyEnvelope(LIMITS)
    sp = env.apply(0.0, 57.0, 0.0, 50000, "perch", 0.01)
    assert sp.pitch_deg == 7.2 and "rate_limited" in sp.flags  # 720 deg/s × 10 ms
