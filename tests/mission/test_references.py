"""Reference segments: boundary values, the min-jerk speed limit, blends and stops."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.mission.references import (
    Quintic,
    RefSample,
    Segment,
    blend_duration_s,
    min_jerk_duration_s,
    min_jerk_peak_speed_mps,
    quintic_coeffs,
)


def test_min_jerk_coefficients_are_the_textbook_ones():
    c = quintic_coeffs(0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0)
    assert c == pytest.approx((0.0, 0.0, 0.0, 10.0, -15.0, 6.0))


@pytest.mark.parametrize("start", [(0.0, 0.0, 0.0), (0.3, 0.4, -0.5), (-1.0, -0.2, 2.0)])
@pytest.mark.parametrize("end", [(1.0, 0.0, 0.0), (0.2, 0.3, 0.0)])
def test_quintic_meets_both_boundaries(start, end):
    q = Quintic.between(2.0, 1.7, start, end)
    assert q.sample(2.0) == pytest.approx(start, abs=1e-12)
    assert q.sample(2.0 + 1.7) == pytest.approx(end, abs=1e-9)


def test_after_the_end_a_quintic_moves_on_at_its_end_velocity():
    q = Quintic.between(0.0, 1.0, (0.0, 0.0, 0.0), (0.5, 1.0, 0.0))
    p, v, a = q.sample(3.0)
    assert (p, v, a) == pytest.approx((2.5, 1.0, 0.0))


def test_min_jerk_peak_speed_is_1_875_d_over_t():
    d, T = 0.8, 2.0
    q = Quintic.between(0.0, T, (0.0, 0.0, 0.0), (d, 0.0, 0.0))
    speeds = [q.sample(t)[1] for t in np.linspace(0.0, T, 2001)]
    assert max(speeds) == pytest.approx(min_jerk_peak_speed_mps(d, T), rel=1e-6)
    assert max(speeds) == pytest.approx(1.875 * d / T, rel=1e-6)


@pytest.mark.parametrize("d,v", [(0.85, 0.3), (0.1, 0.5), (2.0, 1.5)])
def test_duration_from_the_speed_limit_keeps_the_peak_at_the_limit(d, v):
    T = min_jerk_duration_s(d, v)
    seg = Segment.to_pose(RefSample.at_rest((0.0, 0.0, 1.0)), 0.0, (d, 0.0, 1.0), 0.0, T)
    speeds = [seg.sample(t).speed_mps for t in np.linspace(0.0, T, 4001)]
    assert max(speeds) <= v * (1.0 + 1e-9)
    assert max(speeds) == pytest.approx(v, rel=1e-4)


def test_min_jerk_duration_rejects_a_zero_speed():
    with pytest.raises(ValueError):
        min_jerk_duration_s(1.0, 0.0)


def test_to_pose_from_a_moving_start_is_continuous_and_ends_at_rest():
    start = RefSample(np.array([0.1, 0.2, 1.0]), np.array([0.3, 0.0, -0.1]),
                      np.array([0.2, 0.0, 0.0]), 0.4, 0.5, -1.0)
    seg = Segment.to_pose(start, 1.0, (0.5, 0.2, 1.2), 1.0, (1.5, 0.5, 1.0, 0.4))
    s0 = seg.sample(1.0)
    np.testing.assert_allclose(s0.pos_m, start.pos_m)
    np.testing.assert_allclose(s0.vel_mps, start.vel_mps)
    np.testing.assert_allclose(s0.acc_mps2, start.acc_mps2)
    theta = (s0.theta_rad, s0.theta_rate_radps, s0.theta_acc_radps2)
    assert theta == pytest.approx((0.4, 0.5, -1.0))
    assert seg.end_s == pytest.approx(2.5)
    end = seg.sample(2.5)
    np.testing.assert_allclose(end.pos_m, (0.5, 0.2, 1.2), atol=1e-12)
    np.testing.assert_allclose(end.vel_mps, 0.0, atol=1e-12)
    assert end.theta_rad == pytest.approx(1.0)
    assert seg.theta_goal_rad == pytest.approx(1.0)
    np.testing.assert_allclose(seg.pos_goal_m, (0.5, 0.2, 1.2))


def test_velocity_blend_reaches_the_cruise_speed_smoothly_and_cruises():
    start = RefSample.at_rest((0.0, 0.0, 1.0))
    T = blend_duration_s(0.3, 1.0)
    seg = Segment.velocity_blend(start, 0.0, (0.3, 0.0, 0.0), T)
    ts = np.linspace(0.0, T, 1001)
    vx = np.array([seg.sample(t).vel_mps[0] for t in ts])
    ax = np.array([seg.sample(t).acc_mps2[0] for t in ts])
    assert np.all(np.diff(vx) >= -1e-12)  # monotone: never above the cruise speed
    assert vx[-1] == pytest.approx(0.3)
    assert ax.max() == pytest.approx(1.0, rel=1e-3)  # the peak acceleration is the limit
    later = seg.sample(T + 2.0)
    assert later.vel_mps[0] == pytest.approx(0.3)
    assert later.pos_m[0] == pytest.approx(seg.sample(T).pos_m[0] + 0.6)


def test_stop_comes_to_rest_half_way_without_overshoot():
    start = RefSample(np.array([0.5, 0.0, 1.0]), np.array([0.3, 0.0, 0.0]), np.zeros(3))
    seg = Segment.stop(start, 0.0, 1.0)
    xs = [seg.sample(t).pos_m[0] for t in np.linspace(0.0, 1.0, 501)]
    assert np.all(np.diff(xs) >= -1e-12)
    assert xs[-1] == pytest.approx(0.5 + 0.15)
    np.testing.assert_allclose(seg.sample(5.0).vel_mps, 0.0, atol=1e-12)


def test_hold_at_rest_is_constant():
    s = RefSample.at_rest((1.0, 2.0, 3.0), 0.7)
    seg = Segment.stop(s, 0.0, 1.0)
    later = seg.sample(10.0)
    np.testing.assert_allclose(later.pos_m, (1.0, 2.0, 3.0))
    assert later.theta_rad == 0.7
    assert seg.finished(0.0)


def test_the_track_samples_a_segment_once_per_instant():
    from groundstation.mission.executor.track import Track
    from groundstation.mission.references import RefSample, Segment

    track = Track(RefSample.at_rest((0.0, 0.0, 1.0)), lambda *a: None)
    track.segment = Segment.to_pose(track.start, 0.0, (1.0, 0.0, 1.0), 0.0, 2.0)
    s = track.current(0.5)
    assert track.current(0.5) is s
    assert track.current(0.6) is not s
    again = track.current(0.5)
    assert again is not s and (again.pos_m == s.pos_m).all()
    track.segment = Segment.hold(again, 0.5)
    assert track.current(0.5) is not again


def _horner(c: tuple[float, ...], t: float) -> tuple[float, float, float]:
    """(p, ṗ, p̈) of Σ cᵢ tⁱ, Horner from c₅ down, every factor applied as written."""
    c0, c1, c2, c3, c4, c5 = c
    return (c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * c5)))),
            c1 + t * (2.0 * c2 + t * (3.0 * c3 + t * (4.0 * c4 + t * 5.0 * c5))),
            2.0 * c2 + t * (6.0 * c3 + t * (12.0 * c4 + t * 20.0 * c5)))


def test_a_quintic_samples_its_polynomial_to_the_bit():
    """The factors and end values a quintic computes once, when built, give exactly what the
    polynomial gives at each sample (the flights depend on these floats): before the start,
    inside, at the end and after it."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        start = tuple(float(v) for v in rng.normal(size=3))
        end = (float(rng.normal()), float(rng.normal()), 0.0)
        t0, T = float(rng.uniform(0.0, 5.0)), float(rng.uniform(0.05, 3.0))
        q = Quintic.between(t0, T, start, end)
        for t in (t0 - 0.3, t0, *rng.uniform(t0, t0 + T, size=5), t0 + T, t0 + T + 0.7):
            t = float(t)
            dt = t - t0
            if dt <= 0.0:
                want = _horner(q.coeffs, 0.0)
            elif dt <= T:
                want = _horner(q.coeffs, dt)
            else:
                p, v, _ = _horner(q.coeffs, T)
                want = (p + v * (dt - T), v, 0.0)
            assert q.sample(t) == want
        assert q.end_value() == _horner(q.coeffs, T)
