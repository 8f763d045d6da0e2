"""The free-flight height guard near the wall (pure: geometry, hold, release)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.flight.estimation.height_guard import HeightGuard, HeightGuardConfig
from groundstation.flight.state import Measured

DT_S = 0.01
Z_M = 1.5
NOSE_UP_5DEG = -math.radians(5.0)
"""Project sign (docs/frames.md): θ < 0 is nose up, which swings the −z_b ray toward +x."""


def test_the_ray_meets_the_wall_only_nose_up_and_near_it():
    g = HeightGuard()
    # 1.5 m up, 5° nose-up: the ray reaches 0.131 m ahead; 0.8 of the distance counts
    assert g.ray_on_wall(Z_M, NOSE_UP_5DEG, 0.10)
    assert not g.ray_on_wall(Z_M, NOSE_UP_5DEG, 0.20)
    assert not g.ray_on_wall(Z_M, -NOSE_UP_5DEG, 0.05)  # nose down: the ray goes back
    assert not g.ray_on_wall(Z_M, 0.0, 0.05)
    assert not g.ray_on_wall(Z_M, -0.5, None)  # no wall seen
    assert not g.ray_on_wall(Z_M, -0.5, 0.5)  # beyond near_m
    reach = Z_M * math.tan(-NOSE_UP_5DEG)
    d = reach / HeightGuardConfig().reach_margin
    horizontal = d / math.cos(NOSE_UP_5DEG)
    assert g.ray_on_wall(Z_M, NOSE_UP_5DEG, horizontal * 0.999)
    assert not g.ray_on_wall(Z_M, NOSE_UP_5DEG, horizontal * 1.01)


def _run(guard: HeightGuard, z_of_t, pitch_of_t, range_m: float, t_end_s: float,
         enabled: bool = True):
    out = []
    for k in range(round(t_end_s / DT_S)):
        t = k * DT_S
        out.append((t, guard.update(t, z_of_t(t), -1.0, pitch_of_t(t), range_m, enabled)))
    return out


def test_holds_the_height_from_before_the_ray_met_the_wall_until_it_is_good_again():
    """A bump kicks the nose up 5° for 0.2 s at t = 1 s; the estimate (fed the wall) falls
    to 0.3 m from the next tick and recovers 0.4 s after the kick."""
    def pitch(t: float) -> float:
        return NOSE_UP_5DEG if 1.0 <= t < 1.2 else 0.0

    def z(t: float) -> float:
        return 0.3 if 1.01 <= t < 1.6 else Z_M

    cfg = HeightGuardConfig(max_s=1.5)  # longer than the episode: the agreement releases it
    out = _run(HeightGuard(cfg), z, pitch, 0.08, 3.0)
    held = [(t, h) for t, h in out if h.held]
    assert held[0][0] == pytest.approx(1.0)
    assert all(h.z_m == Z_M and h.vz_mps == 0.0 for _, h in held)
    # released once the ray has been off for settle_s (from 1.2 s) and the estimate agrees
    # again (from 1.6 s): the later of the two
    assert held[-1][0] == pytest.approx(1.6 - DT_S, abs=1e-9)
    after = [h for t, h in out if t >= 1.6]
    assert all(not h.held and h.z_m == Z_M and h.vz_mps == -1.0 for h in after)
    before = [h for t, h in out if t < 1.0]
    assert all(not h.held and h.vz_mps == -1.0 for h in before)


def test_never_holds_longer_than_max_s():
    cfg = HeightGuardConfig(max_s=0.5)
    out = _run(HeightGuard(cfg), lambda t: 0.3 if t > 1.0 else Z_M,
               lambda t: NOSE_UP_5DEG if t >= 1.0 else 0.0, 0.08, 3.0)
    held_t = [t for t, h in out if h.held]
    assert held_t[0] == pytest.approx(1.0) and held_t[-1] == pytest.approx(1.5 - DT_S)
    assert not out[-1][1].held and out[-1][1].z_m == 0.3  # the estimate, however bad


def test_a_hold_that_ran_out_on_the_wall_does_not_restart_from_a_bad_estimate():
    """The ray stays on the wall past max_s: the estimate (0.3 m, the wall) comes back, and
    no new hold may take it as the height from before; once the ray has left the wall a
    later episode is guarded again."""
    cfg = HeightGuardConfig(max_s=0.5)

    def pitch(t: float) -> float:
        return NOSE_UP_5DEG if (1.0 <= t < 2.0 or t >= 2.5) else 0.0

    def z(t: float) -> float:
        return 0.3 if 1.01 <= t < 2.2 else Z_M

    out = _run(HeightGuard(cfg), z, pitch, 0.08, 3.0)
    held_t = [t for t, h in out if h.held]
    first = [t for t in held_t if t < 2.5]
    assert first[0] == pytest.approx(1.0) and first[-1] == pytest.approx(1.5 - DT_S)
    assert all(not h.held for t, h in out if 1.5 <= t < 2.5)  # 0.3 m was never held
    second = [h for t, h in out if t >= 2.5 and h.held]
    assert second and all(h.z_m == Z_M for h in second)


def test_disabled_passes_the_estimate_through_and_drops_a_hold():
    g = HeightGuard()
    out = _run(g, lambda t: Z_M, lambda t: NOSE_UP_5DEG, 0.08, 0.5, enabled=False)
    assert not any(h.held for _, h in out)
    g.update(1.0, Z_M, 0.0, NOSE_UP_5DEG, 0.08, True)
    assert g.holding
    h = g.update(1.01, 0.4, 0.0, NOSE_UP_5DEG, 0.08, False)
    assert not g.holding and h.z_m == 0.4


def test_a_non_finite_estimate_is_never_held_or_hidden():
    g = HeightGuard()
    g.update(0.0, Z_M, 0.0, NOSE_UP_5DEG, 0.08)
    h = g.update(0.01, math.nan, 0.0, NOSE_UP_5DEG, 0.08)
    assert not h.held and math.isnan(h.z_m)  # the NaN failsafe must see it


def test_measured_with_height_replaces_z_and_vz_only():
    m = Measured(None, np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 0.3]), np.zeros(3),
                 np.zeros(3), True, True)
    h = m.with_height(1.5, 0.0)
    assert h.pos_m.tolist() == [1.0, 2.0, 1.5] and h.vel_mps.tolist() == [0.1, 0.2, 0.0]
    assert m.pos_m.tolist() == [1.0, 2.0, 3.0]  # the original is untouched
