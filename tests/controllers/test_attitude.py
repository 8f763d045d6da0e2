"""Attitude laws (27)–(29) as torques: signs, magnitudes, limits, and bias learning."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import VehicleModel, VehicleState
from controllers.attitude import AttitudeController, AttitudeReference, euler_rates

JX, JY, JZ = VehicleModel().inertia_kgm2
Vec3 = tuple[float, float, float]


def _state(rpy: Vec3 = (0.0, 0.0, 0.0), pqr: Vec3 = (0.0, 0.0, 0.0)) -> VehicleState:
    return VehicleState(0.0, np.zeros(3), np.zeros(3), np.array(rpy), np.array(pqr))


def test_a_roll_error_gives_the_pd_torque_j_rho_p_e() -> None:
    ctrl = AttitudeController({}, VehicleModel(), adaptive=False)
    out = ctrl.update(_state(), AttitudeReference(roll_rad=0.1), 0.002)
    # v = P·ρ·e = 20·12·0.1 = 24 rad/s² → τ = J_x·24 = 2.67e-4 N·m
    assert out.u2_nm == pytest.approx(JX * 24.0)
    assert out.u3_nm == 0.0 and out.u4_nm == 0.0


def test_yaw_error_is_wrapped_the_short_way_round() -> None:
    ctrl = AttitudeController({}, VehicleModel(), adaptive=False)
    out = ctrl.update(_state(rpy=(0.0, 0.0, 3.0)), AttitudeReference(yaw_rad=-3.0), 0.002)
    assert out.u4_nm > 0.0  # −3 is 0.28 rad counter-clockwise of +3


def test_torques_are_clipped_to_the_rotor_authority_and_freeze_adaptation() -> None:
    ctrl = AttitudeController({}, VehicleModel(), adaptive=True)
    # v = P(ρe + ė) + ρė = 20·(12 + 20) + 12·20 = 880 rad/s² → 9.8e-3 N·m demanded
    out = ctrl.update(_state(), AttitudeReference(pitch_rad=1.0, pitch_rate_radps=20.0), 0.002)
    limit = 2 * 0.12 * 0.046 / math.sqrt(2)  # 7.8e-3 N·m
    assert out.u3_nm == pytest.approx(limit)
    assert "pitch_torque_limited" in out.flags
    assert ctrl.internals()["channels"]["pitch"]["frozen"]
    assert ctrl.internals()["channels"]["pitch"]["w_norm"] == 0.0


def test_euler_rates_at_level_are_the_body_rates() -> None:
    assert euler_rates((0.0, 0.0, 0.0), (0.1, -0.2, 0.3)) == pytest.approx((0.1, -0.2, 0.3))


def test_non_finite_state_gives_zero_torque_with_a_flag() -> None:
    ctrl = AttitudeController({}, VehicleModel())
    out = ctrl.update(_state(rpy=(math.nan, 0.0, 0.0)), AttitudeReference(), 0.002)
    assert (out.u2_nm, out.u3_nm, out.u4_nm) == (0.0, 0.0, 0.0)
    assert "nonfinite_input" in out.flags


def _hold_pitch_against_a_disturbance(adaptive: bool) -> tuple[float, float]:
    """J_y·θ̈ = τ + 2e-4 N·m (a contact moment of ~18 rad/s²), 500 Hz, 10 s."""
    ctrl = AttitudeController({}, VehicleModel(), adaptive=adaptive)
    theta, q = 0.0, 0.0
    dt = 0.002
    ref = AttitudeReference(pitch_rad=0.5)
    for _ in range(5000):
        out = ctrl.update(_state(rpy=(0.0, theta, 0.0), pqr=(0.0, q, 0.0)), ref, dt)
        acc = (out.u3_nm + 2e-4) / JY
        theta += q * dt + 0.5 * acc * dt * dt
        q += acc * dt
    return 0.5 - theta, ctrl.internals()["channels"]["pitch"]["f_hat"]


def test_the_pitch_network_learns_a_constant_disturbance_torque() -> None:
    e_fl, _ = _hold_pitch_against_a_disturbance(adaptive=False)
    e_chnn, f_hat = _hold_pitch_against_a_disturbance(adaptive=True)
    # FL: ρ·P·e = −d/J = −17.95 rad/s² → e = −0.0748 rad
    assert e_fl == pytest.approx(-2e-4 / JY / 240.0, rel=1e-3)
    assert abs(e_chnn) < 0.05 / 12.0  # dead zone E0/ρ
    assert f_hat == pytest.approx(2e-4 / JY, rel=0.05)
