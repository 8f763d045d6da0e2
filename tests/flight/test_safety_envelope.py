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


def _reference_apply(last, roll, pitch, yaw, thrust, phase, dt_s, rate_mode, lim=LIMITS):
    """The envelope as first written (builtin min/max, a set of flags): the written-out
    clamps of :meth:`SafetyEnvelope.apply` must give the very same setpoint."""
    finite = all(isinstance(x, (int, float)) and math.isfinite(x)
                 for x in (roll, pitch, yaw, thrust))
    if not finite:
        if last.rate_mode:
            return (0.0, 0.0, 0.0, last.thrust, frozenset({"nan_guard"}), True)
        return (last.roll_deg, last.pitch_deg, 0.0, last.thrust, frozenset({"nan_guard"}), False)
    flags = set()
    y = min(max(yaw, -lim.max_yaw_rate_dps), lim.max_yaw_rate_dps)
    t = round(min(max(thrust, 0.0), float(lim.thrust_max)))
    if rate_mode:
        b = lim.max_body_rate_dps
        r, p = min(max(roll, -b), b), min(max(pitch, -b), b)
        if (r, p) != (roll, pitch):
            flags.add("rate_clamped")
        return (float(r), float(p), float(y), t, frozenset(flags), True)
    tilt = lim.max_tilt_perch_deg if phase == "perch" else lim.max_tilt_free_deg
    r, p = min(max(roll, -tilt), tilt), min(max(pitch, -tilt), tilt)
    if (r, p) != (roll, pitch):
        flags.add("tilt_clamped")
    step = lim.max_angle_rate_dps * max(dt_s, 0.0)
    if step > 0.0 and not last.rate_mode:
        r2 = min(max(r, last.roll_deg - step), last.roll_deg + step)
        p2 = min(max(p, last.pitch_deg - step), last.pitch_deg + step)
        if (r2, p2) != (r, p):
            flags.add("rate_limited")
        r, p = r2, p2
    if y != yaw:
        flags.add("yaw_rate_clamped")
    if abs(t - thrust) >= 1.0:
        flags.add("thrust_clamped")
    return (float(r), float(p), float(y), t, frozenset(flags), False)


EDGES = st.one_of(ANY, st.sampled_from([
    0.0, -0.0, 1.0, -1.0, 0.5, 7.2, -7.2, 30.0, -30.0, 58.0, -58.0, 200.0, -200.0, 300.0,
    -300.0, 60000, 60001, 60001.0, 60000.5, 59999.5, -1, -0.5, 1e300, -1e300, math.nan]))
"""Values on and about every limit, so each flag's boundary is met."""


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(EDGES, EDGES, EDGES, EDGES, st.sampled_from(["free", "perch"]),
                          st.booleans(), st.sampled_from([0.01, 0.0, -0.01, 0.1])),
                min_size=1, max_size=10))
def test_the_written_out_clamps_equal_min_and_max(commands):
    env = SafetyEnvelope(LIMITS)
    for roll, pitch, yaw, thrust, phase, rate_mode, dt_s in commands:
        want = _reference_apply(env.last, roll, pitch, yaw, thrust, phase, dt_s, rate_mode)
        got = env.apply(roll, pitch, yaw, thrust, phase, dt_s, rate_mode)
        assert tuple(got) == want
        assert [type(v) for v in got] == [type(v) for v in want]
        assert all(math.copysign(1.0, a) == math.copysign(1.0, b)
                   for a, b in zip(got[:3], want[:3], strict=True))
