"""The pivot model's feasibility verdict (:func:`controllers.perch.model.assess`) on cases
worked by hand.

The hand figures: a 40 g vehicle weighs W = 0.040 · 9.81 = 0.3924 N; the default vehicle's
RPYT cap is 60000 · 4 · 0.12 / 65535 = 0.4395 N (T/W 1.12). At θ = 1 rad (cos 0.5403,
sin 0.8415) the tip sticks above T_min = W / (cos θ + μ sin θ): 0.323 N at μ 0.8, 0.495 N at
μ 0.3; the thrust whose moment about the tip balances the weight's (lever a cos θ + h sin θ
= 0.0597 m against a = 0.0559 m) is 1.067 W = 0.419 N.
"""

from __future__ import annotations

import math

import pytest

from controllers.perch import MAX_TILT_DEG
from controllers.perch.model import (
    HOVER_MARGIN,
    Infeasible,
    assess,
    friction_window,
    pivot_model,
)
from controllers.types import VehicleModel

VEHICLE = VehicleModel()
W_40G = 0.040 * 9.81
LIMIT = math.radians(MAX_TILT_DEG)


def _model(tw: float):
    """The 40 g vehicle with a thrust map scaled so that its cap is ``tw`` × its weight."""
    return pivot_model(VEHICLE, W_40G, tw * W_40G / VEHICLE.u1_cap_n)


def _kinds(f) -> set[Infeasible]:
    return {k for k, _ in f.reasons}


def test_the_hand_figures():
    assert VEHICLE.u1_cap_n == pytest.approx(0.4395, abs=5e-5)
    assert VEHICLE.u1_cap_n / W_40G == pytest.approx(1.12, abs=0.002)
    t_min, t_max = friction_window(W_40G, 1.0, 0.8)
    assert t_min == pytest.approx(0.3234, abs=5e-4)
    assert t_max == math.inf  # μ sin θ > cos θ: pressing harder cannot slide it up
    assert friction_window(W_40G, 1.0, 0.3)[0] == pytest.approx(0.4950, abs=5e-4)
    assert _model(1.12).balance_thrust_n(1.0) == pytest.approx(0.4188, abs=5e-4)


def test_a_40_g_vehicle_with_tw_1_12_perches_on_rubber():
    f = assess(pivot_model(VEHICLE, W_40G, 1.0), 0.8, 1.0, LIMIT)
    assert f.ok, f.describe()
    assert f.thrust_to_weight == pytest.approx(1.12, abs=0.002)
    # the moment balance (0.419 N) lies inside the window [0.323, cap 0.4395]: it holds there
    assert f.hold_thrust_n == pytest.approx(0.4188, abs=5e-4)
    assert f.describe() == "feasible (T/W 1.12, hold at 0.419 N)"


def test_tw_0_95_can_neither_fly_nor_hold():
    f = assess(_model(0.95), 0.8, 1.0, LIMIT)
    assert not f.ok
    assert {Infeasible.HOVER, Infeasible.HOLD} <= _kinds(f)
    assert f.hold_thrust_n is None
    # hover: 0.95 < the margin; hold: the balance needs 0.419 N of a 0.373 N cap, and the
    # mixer's couple at the cap (≈ 0.001 N m) cannot make up the 0.0026 N m short
    assert f.thrust_to_weight < HOVER_MARGIN
    assert "thrust-to-weight 0.950 < 1.05" in f.describe()


def test_mu_0_3_at_1_rad_cannot_hold():
    f = assess(_model(1.12), 0.3, 1.0, LIMIT)
    assert _kinds(f) == {Infeasible.HOLD}
    assert "needs ≥ 0.495 N to stick" in f.describe() and "cap 0.439 N" in f.describe()


def test_a_pitch_beyond_the_tilt_limit_is_a_tumble():
    over = LIMIT + math.radians(0.5)
    f = assess(_model(1.5), 0.8, over, LIMIT)
    assert Infeasible.TUMBLE in _kinds(f)
    assert f"beyond the {MAX_TILT_DEG:.1f}° tilt limit" in f.describe()
    assert assess(_model(1.5), 0.8, LIMIT - math.radians(0.5), LIMIT).ok


def test_too_little_thrust_cannot_carry_the_pitch_up_over_the_weights_peak_lever():
    """At level a·T ≥ a·W needs only T/W ≥ 1, but the weight's lever about the tip grows to
    hypot(a, h) = 0.066 m near 0.56 rad: at T/W 1.06 the pitch-up from level stalls, at 1.12
    it carries (the hold at 1 rad aside)."""
    assert Infeasible.PITCH_UP in _kinds(assess(_model(1.06), 1.0, 1.0, LIMIT))
    assert Infeasible.PITCH_UP not in _kinds(assess(_model(1.12), 1.0, 1.0, LIMIT))


def test_a_margin_narrows_the_window():
    """The hold's margin inside the window's ends: at μ 0.45 the 40 g vehicle sticks above
    W / (0.540 + 0.379) = 0.427 N, under its 0.4395 N cap; 5 % more (0.448 N) is over it."""
    assert friction_window(W_40G, 1.0, 0.45)[0] == pytest.approx(0.4271, abs=5e-4)
    assert assess(_model(1.12), 0.45, 1.0, LIMIT).ok
    assert _kinds(assess(_model(1.12), 0.45, 1.0, LIMIT, margin=0.05)) == {Infeasible.HOLD}
