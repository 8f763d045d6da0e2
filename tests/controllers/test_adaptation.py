"""The weight law learns what the FL law must cancel, with the sign of docs/perch-physics.md
(the Chebyshev network), and stays bounded.

All on pure-numpy double integrators ẍ = f + g_true·u, so a failure points at the law.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from controllers.chnn import chebyshev_basis
from controllers.config import ChannelConfig, NetworkConfig, load_config
from controllers.feedback_linearization import ChannelLaw

DT_S = 0.01
RefFn = Callable[[float], tuple[float, float, float]]


def _law(network: NetworkConfig | None = None, **gains: float) -> ChannelLaw:
    cfg = ChannelConfig(
        rho=gains.get("rho", 2.0),
        p=gains.get("p", 3.5),
        d=gains.get("d", 3.0),
        e_scale=0.5,
        e_dot_scale=1.0,
        network=network or NetworkConfig(),
    )
    return ChannelLaw("x", cfg, adaptive=True)


def _double_integrator(law: ChannelLaw, bias: float, gain_true: float, x_d: RefFn, T_s: float,
                       x0: float = 0.0) -> tuple[float, float, float]:
    """ẍ = bias + gain_true·u with u = g_nom⁻¹·v, g_nom = 1. Returns (f̂, e, ė) at the end."""
    x, v, t = x0, 0.0, 0.0
    for _ in range(round(T_s / DT_S)):
        r, rd, rdd = x_d(t)
        u = law.control(r - x, rd - v, rdd, 0.0, 1.0)
        law.adapt(DT_S)
        a = bias + gain_true * u
        x += v * DT_S + 0.5 * a * DT_S * DT_S
        v += a * DT_S
        t += DT_S
    r, rd, _ = x_d(t)
    return law.f_hat, r - x, rd - v


def test_f_hat_converges_to_the_bias_over_the_gain_error_for_a_fixed_target() -> None:
    # ẍ = 2 + 1.2·u and ẍ_d = 0: holding still needs 1.2·(−f̂) + 2 = 0, i.e. f̂ = 2/1.2 = 1.667
    law = _law()  # default robust set: e-mod, projection, dead zone
    f_hat, e, e_dot = _double_integrator(law, 2.0, 1.2, lambda t: (1.0, 0.0, 0.0), 30.0)
    assert f_hat == pytest.approx(2.0 / 1.2, rel=0.05)
    assert abs(e) < 1e-3 and abs(e_dot) < 1e-3


def test_the_16_term_cross_basis_and_sigma_modification_converge_as_well() -> None:
    law = _law(NetworkConfig(cross_terms=True))
    f_hat, e, _ = _double_integrator(law, 2.0, 1.2, lambda t: (1.0, 0.0, 0.0), 30.0)
    assert len(law.network.weights) == 16
    assert f_hat == pytest.approx(2.0 / 1.2, rel=0.05) and abs(e) < 0.01
    # σ-mod trades a small steady bias (Ŵ = −βE/σ at rest) for tighter weights
    law = _law(NetworkConfig(modification="sigma", sigma=0.01, dead_zone=0.0))
    f_hat, e, _ = _double_integrator(law, 2.0, 1.2, lambda t: (1.0, 0.0, 0.0), 30.0)
    assert f_hat == pytest.approx(2.0 / 1.2, rel=0.05) and abs(e) < 0.005


def test_f_hat_converges_under_a_constant_acceleration_reference() -> None:
    # x_d = ½·a·t², a = 0.5 m/s²: 2 + 1.2·(−f̂ + a) = a  ⇒  f̂ = (2 + 0.2·a)/1.2 = 1.75
    a = 0.5
    law = _law(NetworkConfig(dead_zone=0.0))
    f_hat, e, e_dot = _double_integrator(
        law, 2.0, 1.2, lambda t: (0.5 * a * t * t, a * t, a), 30.0
    )
    assert f_hat == pytest.approx((2.0 + 0.2 * a) / 1.2, rel=0.05)
    assert abs(e) < 1e-3 and abs(e_dot) < 1e-3


def test_plain_fl_leaves_the_steady_error_the_network_removes() -> None:
    # without the network: ρ·P·e = bias/gain_true → e = 1.667/7 = 0.238 m
    cfg = ChannelConfig(rho=2.0, p=3.5, d=3.0, e_scale=0.5, e_dot_scale=1.0)
    fl = ChannelLaw("x", cfg, adaptive=False)
    _, e_fl, _ = _double_integrator(fl, 2.0, 1.2, lambda t: (1.0, 0.0, 0.0), 30.0)
    assert e_fl == pytest.approx(-(2.0 / 1.2) / 7.0, rel=1e-3)


def test_lyapunov_function_does_not_grow_beyond_discretisation_error_when_f_is_representable(
) -> None:
    """ε = 0: f = W*ᵀβ(e, ė); no robust term, no projection, no dead zone.

    V = ½E² + ½W̃ᵀD⁻¹W̃ must not increase (eq. 21: V̇ = −P·E²) except for the zero-order hold
    of the discrete loop, which shrinks like dt²: the summed increases drop ≥ 20× for a 10×
    shorter period.
    """
    w_star = np.array([0.8, -0.5, 0.3, 0.2, 0.6, -0.4, 0.1])
    d = 3.0
    net = NetworkConfig(modification="none", w_max=0.0, dead_zone=0.0)

    def run(dt_s: float, T_s: float = 20.0, substeps: int = 5) -> tuple[float, float, float]:
        law = _law(net, d=d)

        def ref(t: float) -> tuple[float, float, float]:
            return 0.5 * math.sin(t), 0.5 * math.cos(t), -0.5 * math.sin(t)

        def acc(t: float, x: float, v: float, u: float) -> float:
            r, rd, _ = ref(t)
            return float(w_star @ chebyshev_basis((r - x, rd - v), (0.5, 1.0))) + u

        def lyapunov(t: float, x: float, v: float) -> float:
            r, rd, _ = ref(t)
            big_e = 2.0 * (r - x) + (rd - v)
            w_tilde = law.network.weights - w_star
            return 0.5 * big_e**2 + 0.5 * float(w_tilde @ w_tilde) / d

        x, v, t = 0.3, 0.0, 0.0
        values = [lyapunov(t, x, v)]
        for _ in range(round(T_s / dt_s)):
            r, rd, rdd = ref(t)
            u = law.control(r - x, rd - v, rdd, 0.0, 1.0)
            law.adapt(dt_s)
            h = dt_s / substeps
            for _ in range(substeps):  # RK4 on the true plant, u held (the real ZOH)
                k1x, k1v = v, acc(t, x, v, u)
                k2x, k2v = v + 0.5 * h * k1v, acc(t + 0.5 * h, x + 0.5 * h * k1x,
                                                  v + 0.5 * h * k1v, u)
                k3x, k3v = v + 0.5 * h * k2v, acc(t + 0.5 * h, x + 0.5 * h * k2x,
                                                  v + 0.5 * h * k2v, u)
                k4x, k4v = v + h * k3v, acc(t + h, x + h * k3x, v + h * k3v, u)
                x += h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
                v += h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
                t += h
            values.append(lyapunov(t, x, v))
        dv = np.diff(values)
        return values[0], values[-1], float(np.maximum(dv, 0.0).sum())

    v0, v_end, rise_10ms = run(0.01)
    _, _, rise_1ms = run(0.001)
    assert v_end < 0.7 * v0  # 0.263 → 0.166
    assert rise_10ms < 1e-4 * 1.0  # summed increases, 20 s at 100 Hz: ~2.5e-5
    assert rise_1ms < rise_10ms / 20.0  # ~6.7e-7: second order in dt


def test_weights_stay_within_w_max_through_10_minutes_of_noisy_hover() -> None:
    """z double integrator at 100 Hz, 1 cm / 5 cm/s measurement noise, a −1.5 m/s² residual
    (e.g. mass under-estimated) and default gains and robust terms, for 600 s."""
    cfg = load_config({}).channels["z"]
    law = ChannelLaw("z", cfg, adaptive=True)
    w_max = cfg.network.w_max
    rng = np.random.default_rng(42)
    noise_p = rng.normal(0.0, 0.01, 60000)
    noise_v = rng.normal(0.0, 0.05, 60000)
    z, vz = 1.0, 0.0
    worst = 0.0
    for k in range(60000):
        u = law.control(1.0 - (z + noise_p[k]), 0.0 - (vz + noise_v[k]), 0.0, 0.0, 1.0)
        law.adapt(DT_S)
        a = -1.5 + u
        z += vz * DT_S + 0.5 * a * DT_S * DT_S
        vz += a * DT_S
        worst = max(worst, law.network.w_norm)
    assert worst <= w_max + 1e-12
    assert abs(1.0 - z) < 0.05
    # what it learned, read at zero error (the instantaneous f̂ carries the noise)
    f_at_rest = float(law.network.weights @ chebyshev_basis((0.0, 0.0), (0.3, 0.8)))
    assert f_at_rest == pytest.approx(-1.5, abs=0.1)
