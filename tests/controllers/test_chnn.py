"""The Chebyshev network: basis, bounds, robust modifications, safe handling of bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from controllers.chnn import ChebyshevNetwork, chebyshev_basis, chebyshev_polynomials, n_terms

finite_or_inf = st.floats(allow_nan=False, allow_infinity=True)


@pytest.mark.parametrize("s", np.linspace(-1.0, 1.0, 41))
def test_recursion_equals_cos_n_arccos_s_to_1e_12(s: float) -> None:
    t = chebyshev_polynomials(float(s), 8)
    for n, value in enumerate(t):
        assert value == pytest.approx(math.cos(n * math.acos(s)), abs=1e-12)


def test_default_basis_has_7_terms_with_one_shared_t0() -> None:
    beta = chebyshev_basis((0.2, -0.3), (0.5, 1.0))
    s1, s2 = math.tanh(0.4), math.tanh(-0.3)
    expected = [1.0, s1, 2 * s1**2 - 1, 4 * s1**3 - 3 * s1, s2, 2 * s2**2 - 1, 4 * s2**3 - 3 * s2]
    assert beta.shape == (7,)
    np.testing.assert_allclose(beta, expected, atol=1e-12)


def test_cross_terms_give_the_16_term_tensor_basis() -> None:
    assert n_terms(2, 3, True) == 16
    beta = chebyshev_basis((0.2, -0.3), (0.5, 1.0), cross_terms=True)
    t1 = chebyshev_polynomials(math.tanh(0.4), 3)
    t2 = chebyshev_polynomials(math.tanh(-0.3), 3)
    tensor = sorted(a * b for a in t1 for b in t2)
    assert beta.shape == (16,)
    np.testing.assert_allclose(sorted(beta), tensor, atol=1e-12)


@pytest.mark.parametrize("cross", [False, True])
def test_network_output_is_weights_dot_basis(cross: bool) -> None:
    net = ChebyshevNetwork((0.5, 1.0), cross_terms=cross)
    w = np.linspace(-0.3, 0.4, net.n_terms)
    net.set_weights(w)
    f = net.output(0.3, -0.7)
    assert f == pytest.approx(float(w @ chebyshev_basis((0.3, -0.7), (0.5, 1.0),
                                                        cross_terms=cross)), abs=1e-12)


@given(e=finite_or_inf, e_dot=finite_or_inf, order=st.integers(1, 6), cross=st.booleans())
def test_every_basis_term_is_within_minus_one_and_one_for_any_input(
    e: float, e_dot: float, order: int, cross: bool
) -> None:
    beta = chebyshev_basis((e, e_dot), (0.5, 1.0), order=order, cross_terms=cross)
    assert np.all(np.abs(beta) <= 1.0)
    if math.isfinite(e) and math.isfinite(e_dot):  # the network refuses ±inf (safe output)
        net = ChebyshevNetwork((0.5, 1.0), order=order, cross_terms=cross)
        net.output(e, e_dot)
        assert np.all(np.abs(net.beta) <= 1.0)


@given(e=st.floats(-1e6, 1e6), e_dot=st.floats(-1e6, 1e6))
def test_unrolled_default_basis_matches_the_generic_one(e: float, e_dot: float) -> None:
    net = ChebyshevNetwork((0.5, 1.0))
    net.output(e, e_dot)
    np.testing.assert_allclose(net.beta, chebyshev_basis((e, e_dot), (0.5, 1.0)), atol=1e-12)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_gives_zero_output_and_no_update(bad: float) -> None:
    net = ChebyshevNetwork((0.5, 1.0), dead_zone=0.0)
    net.set_weights([0.1] * 7)
    assert net.output(bad, 0.0) == 0.0
    assert net.last_nonfinite
    assert net.update(1.0, 0.01) is False
    np.testing.assert_array_equal(net.weights, [0.1] * 7)


def test_update_is_forward_euler_of_minus_d_beta_e() -> None:
    net = ChebyshevNetwork((0.5, 1.0), learning_rate=2.0, modification="none", w_max=0.0,
                           dead_zone=0.0)
    net.output(0.1, 0.2)
    beta = net.beta
    assert net.update(0.5, 0.01)
    np.testing.assert_allclose(net.weights, -2.0 * 0.01 * beta * 0.5, atol=1e-15)


def test_positive_e_drives_the_t0_weight_down_like_an_integrator_of_minus_e() -> None:
    # e = desired − actual > 0 means the plant lags: f is smaller than f̂ assumed → f̂ must drop
    net = ChebyshevNetwork((0.5, 1.0), modification="none", w_max=0.0, dead_zone=0.0)
    for _ in range(100):
        net.output(0.0, 0.0)
        net.update(0.1, 0.01)
    assert net.weights[0] == pytest.approx(-3.0 * 0.1 * 1.0, rel=1e-9)


def test_sigma_modification_leaks_weights_toward_zero_when_e_is_zero() -> None:
    net = ChebyshevNetwork((0.5, 1.0), modification="sigma", sigma=0.05, learning_rate=3.0,
                           dead_zone=0.0, w_max=0.0)
    net.set_weights([1.0] * 7)
    net.output(0.0, 0.0)
    # E = 1e-12 (≈ 0): only the leak acts, w ← w(1 − D·σ·dt)
    net.update(1e-12, 0.01)
    np.testing.assert_allclose(net.weights, 1.0 - 3.0 * 0.05 * 0.01, atol=1e-9)


def test_e_modification_leak_vanishes_with_e() -> None:
    net = ChebyshevNetwork((0.5, 1.0), modification="e-mod", kappa=0.1, dead_zone=0.0,
                           w_max=0.0)
    net.set_weights([1.0] * 7)
    net.output(0.0, 0.0)
    net.update(1e-12, 0.01)
    np.testing.assert_allclose(net.weights, 1.0, atol=1e-12)


def test_projection_keeps_the_weight_norm_at_w_max() -> None:
    net = ChebyshevNetwork((0.5, 1.0), modification="none", w_max=1.5, dead_zone=0.0,
                           learning_rate=20.0)
    for _ in range(2000):
        net.output(0.4, 0.4)
        net.update(5.0, 0.01)
    assert net.w_norm == pytest.approx(1.5, abs=1e-12)
    assert net.last_projected


def test_dead_zone_skips_updates_below_e0() -> None:
    net = ChebyshevNetwork((0.5, 1.0), dead_zone=0.05)
    net.output(0.01, 0.0)
    assert net.update(0.049, 0.01) is False
    assert net.update(0.051, 0.01) is True


def test_freeze_and_bad_dt_skip_updates() -> None:
    net = ChebyshevNetwork((0.5, 1.0), dead_zone=0.0)
    net.output(0.3, 0.0)
    assert net.update(1.0, 0.01, freeze=True) is False
    assert net.update(1.0, 0.0) is False
    assert net.update(1.0, math.nan) is False
    assert net.update(math.inf, 0.01) is False
    assert net.w_norm == 0.0


def test_per_term_learning_rates_are_accepted_and_checked() -> None:
    net = ChebyshevNetwork((0.5, 1.0), learning_rate=[3, 3, 1, 0.5, 3, 1, 0.5])
    assert net.n_terms == 7
    with pytest.raises(ValueError, match="7 values"):
        ChebyshevNetwork((0.5, 1.0), learning_rate=[1.0, 2.0])


@pytest.mark.parametrize("modification", ["e-mod", "sigma", "none"])
def test_the_unrolled_7_term_law_equals_the_generic_one_bit_for_bit(modification: str) -> None:
    # same expressions, same order: the weights and f̂ must be equal, not merely close
    rng = np.random.default_rng(3)
    fast = ChebyshevNetwork((0.5, 1.0), modification=modification, w_max=1.0, dead_zone=0.01)
    slow = ChebyshevNetwork((0.5, 1.0), modification=modification, w_max=1.0, dead_zone=0.01)
    slow._fast = False  # the generic expansion and comprehension
    assert fast._fast
    projected = 0
    for k in range(3000):
        e, e_dot = rng.normal(0.0, 0.5, 2)
        big_e = float(rng.normal(0.0, 0.5 if k < 2000 else 5.0))  # later: projections
        assert fast.output(e, e_dot) == slow.output(e, e_dot)
        assert fast.update(big_e, 0.01) == slow.update(big_e, 0.01)
        assert fast.last_projected == slow.last_projected
        assert fast.weights_list == slow.weights_list
        projected += fast.last_projected
    assert projected > 0


def test_the_kept_norm_equals_the_norm_of_the_weights() -> None:
    rng = np.random.default_rng(4)
    net = ChebyshevNetwork((0.5, 1.0), w_max=0.8, dead_zone=0.0, learning_rate=20.0)
    projected = 0
    for _ in range(2000):
        net.output(*rng.normal(0.0, 0.5, 2))
        net.update(float(rng.normal(0.0, 2.0)), 0.01)
        projected += net.last_projected
        expected = math.sqrt(sum(w * w for w in net.weights_list))
        assert net.w_norm == expected
        assert net.norm_and_weights() == (expected, net.weights_list)
    assert projected > 0  # the path where the norm is recomputed was taken
    net.set_weights([0.3] * 7)
    assert net.w_norm == math.sqrt(sum([0.09] * 7))
    net.reset()
    assert net.w_norm == 0.0
