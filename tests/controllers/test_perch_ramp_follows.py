"""The perch controller's pitch ramp: steps are ramped, smooth references are followed."""

from __future__ import annotations

import pytest

from controllers.perch import PitchRamp


def test_a_smoothly_ramping_target_is_followed_without_stalling():
    ramp = PitchRamp(0.4)
    out = []
    for k in range(101):  # the mission ramps θ_d from 0 to 1 rad over 0.4 s at 100 Hz
        t = k * 0.01
        s = min(t / 0.4, 1.0)
        target = 10 * s**3 - 15 * s**4 + 6 * s**5
        out.append(ramp.track(t, target, 0.0, 1.2)[0])
    assert out[45] > 0.9  # 0.45 s: not stalled behind a restarting ramp
    assert out[-1] == pytest.approx(1.0, abs=1e-9)


def test_a_jump_in_the_target_starts_a_new_ramp_from_where_it_is():
    ramp = PitchRamp(0.4)
    for k in range(60):
        ramp.track(k * 0.01, 1.0, 0.0, 1.2)
    theta, _, _ = ramp.track(0.60, 0.8, 0.0, 1.2)  # pose change: 1.0 → 0.8
    assert theta == pytest.approx(1.0, abs=1e-6)
    assert ramp.track(1.1, 0.8, 0.0, 1.2)[0] == pytest.approx(0.8, abs=1e-9)


def test_a_ramping_target_is_followed_from_the_first_tick():
    # the executor's own θ_d ramp starting at the current pitch: no second ramp of lag on top
    ramp = PitchRamp(0.4)
    out = [ramp.track(k * 0.01, min(1.0, 0.04 * k), 0.0, 1.2)[0] for k in range(30)]
    assert out == pytest.approx([min(1.0, 0.04 * k) for k in range(30)], abs=1e-9)
