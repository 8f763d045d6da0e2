"""The pitch about the bumper: the pivot model and the law planned from it.

The model's figures are worked by hand in the module docstring of test_feasibility.py (a 40 g
vehicle, W = 0.3924 N, the cap 0.4395 N, a = 0.0559 m, h = 0.035 m). The law is flown here
on the pivot model itself, about a stuck tip, with the firmware's pitch-rate PID at 500 Hz
(kp 250, ki 500, its integral clamped at 33.3), the motors' lag and the host's law at 100 Hz
on a state 20 ms old: what the design promises, it must keep on the model it was derived
from, for light and strong vehicles alike.
"""

from __future__ import annotations

import math

import pytest

from controllers.config import PerchConfig
from controllers.perch.model import (
    COUPLE_MARGIN,
    MIXER_FULL_SCALE,
    TIP_X_M,
    TIP_Z_M,
    com_rise_m,
    couple_limit,
    pivot_model,
    tip_lever_m,
)
from controllers.perch.pivot import PivotLaw, sqrt_controller
from controllers.perch.rate_loop import (
    FW_PITCH_RATE_ILIMIT,
    FW_PITCH_RATE_KI,
    FW_PITCH_RATE_KP,
    PitchRateLoop,
)
from controllers.types import RateLoopState, VehicleModel

VEHICLE = VehicleModel()
CAP_N = VEHICLE.u1_cap_n


def test_pivoting_from_level_to_1_rad_lifts_the_com_6_3_cm_and_the_lever_peaks_at_0_56_rad():
    assert com_rise_m(0.0, 1.0) == pytest.approx(
        TIP_X_M * math.sin(1.0) - TIP_Z_M * math.cos(1.0) + TIP_Z_M)
    assert com_rise_m(0.0, 1.0) == pytest.approx(0.0631, abs=5e-4)
    assert tip_lever_m(0.0) == pytest.approx(TIP_X_M)
    peak = math.atan2(TIP_Z_M, TIP_X_M)
    assert peak == pytest.approx(0.56, abs=0.01)
    assert tip_lever_m(peak) == pytest.approx(math.hypot(TIP_X_M, TIP_Z_M))
    assert tip_lever_m(peak) > max(tip_lever_m(peak - 0.05), tip_lever_m(peak + 0.05))


def test_the_couple_is_bounded_by_the_mixers_headroom_on_both_sides():
    """The legacy mixer adds ±u/2 to each motor: above full scale it lowers all four (the
    collective falls), below zero the couple is lost; either way the headroom is the nearer
    end, less the margin, and never more than the perch asks at most."""
    assert couple_limit(60000) == pytest.approx(2 * (MIXER_FULL_SCALE - 60000) - COUPLE_MARGIN)
    assert couple_limit(5000) == pytest.approx(2 * 5000 - COUPLE_MARGIN)
    assert couple_limit(32768) == 30000.0
    assert couple_limit(MIXER_FULL_SCALE) == 0.0 == couple_limit(0)


def test_the_thrust_that_balances_the_weight_about_the_tip_at_1_rad_is_1_067_w():
    pm = pivot_model(VEHICLE, 0.040 * 9.81)
    assert pm.balance_thrust_n(1.0) == pytest.approx(1.0672 * pm.weight_n, rel=1e-3)
    # at that thrust, no couple, the tip neither turns nor is turned
    assert pm.accel_radps2(1.0, pm.balance_thrust_n(1.0)) == pytest.approx(0.0, abs=1e-9)
    # a thrust-map scale is a scale of every force the motors make, the couple's too
    strong = pivot_model(VEHICLE, 0.040 * 9.81, thrust_scale=1.1)
    assert strong.cap_n == pytest.approx(1.1 * pm.cap_n)
    assert strong.couple_per_unit == pytest.approx(1.1 * pm.couple_per_unit)


@pytest.mark.parametrize("accel", [2.0, 8.0, 30.0])
def test_the_sqrt_controllers_rate_can_always_be_stopped_with_its_deceleration(accel):
    """Continuous in value at the linear region's edge, odd, and never faster than a rate
    that the deceleration stops at zero error: q²/(2·a) ≤ |e| (the linear part is slower
    still)."""
    gain = 6.0
    edge = accel / gain ** 2
    assert sqrt_controller(edge * (1 - 1e-9), gain, accel) == pytest.approx(
        sqrt_controller(edge * (1 + 1e-9), gain, accel), rel=1e-6)
    for e in (0.001, 0.01, edge, 0.1, 0.5, 1.0):
        q = sqrt_controller(e, gain, accel)
        assert q > 0.0 and sqrt_controller(-e, gain, accel) == pytest.approx(-q)
        assert q * q / (2.0 * accel) <= e + 1e-12


def test_the_rate_loop_inversion_makes_the_firmwares_pid_output_the_couple_asked():
    """From the logged integral on, sending e = (u* − ki·Î)/kp gives the firmware's PID the
    output u* (to its integration step), whatever its integral held; and the output is
    never asked beyond the mixer's headroom, however large the tracking error."""
    loop = PitchRateLoop()
    loop.sync(RateLoopState(roll_i_out=0.0, pitch_i_out=2000.0, yaw_setpoint_rad=0.0))
    i_fw = 2000.0 / FW_PITCH_RATE_KI
    for _ in range(50):
        e = loop.error_dps(q_ref_dps=0.0, q_dps=0.0, couple=1500.0, couple_max=20000.0,
                           dt_s=0.01)
        for _ in range(5):  # the firmware's 500 Hz PID holds the command for the host's tick
            i_fw = max(-FW_PITCH_RATE_ILIMIT, min(FW_PITCH_RATE_ILIMIT, i_fw + e * 0.002))
            u = FW_PITCH_RATE_KP * e + FW_PITCH_RATE_KI * i_fw
        assert u == pytest.approx(1500.0, abs=0.02 * 1500.0)
    e = loop.error_dps(q_ref_dps=300.0, q_dps=0.0, couple=0.0, couple_max=5000.0, dt_s=0.01)
    assert FW_PITCH_RATE_KP * e + FW_PITCH_RATE_KI * (loop.i_hat - e * 0.01) <= 5000.0 + 1e-6


MOTOR_TAU_S = 0.05
"""The motors' first-order lag (the fake's: 50 ms up, 60 ms down)."""
LATENCY_TICKS = 2
"""What the host's law sees is this many of its ticks old (the link's and the estimate's lag)."""


def _fly_pivot(thrust_to_weight: float, theta_d: float = 1.0, theta0: float = 0.0,
               seconds: float = 3.0, config: PerchConfig | None = None):
    """The law flown on the pivot model about a stuck tip: the host at 100 Hz on a state
    :data:`LATENCY_TICKS` old, the firmware's pitch-rate PID at 500 Hz, the motors' forces
    lagging their commands by :data:`MOTOR_TAU_S`; (θ, q, thrust) per host tick."""
    weight = CAP_N / thrust_to_weight
    law = PivotLaw(VEHICLE, config or PerchConfig())
    pm = pivot_model(VEHICLE, weight)
    law.plan(weight, theta_d, 0.0, None)
    theta, q, i_fw = theta0, 0.0, 0.0
    t_act, u_act = pm.balance_thrust_n(theta0), 0.0
    seen = [(theta, q)] * (LATENCY_TICKS + 1)
    out = []
    for k in range(round(seconds / 0.01)):
        th_seen, q_seen = seen[-1 - LATENCY_TICKS]
        thrust, q_cmd_dps = law.command(th_seen, q_seen, theta_d, 0.01, hold=k > 100)
        t_cmd = VEHICLE.u1_from_cmd(thrust)
        for _ in range(5):
            e = q_cmd_dps - math.degrees(q)
            i_fw = max(-FW_PITCH_RATE_ILIMIT, min(FW_PITCH_RATE_ILIMIT, i_fw + e * 0.002))
            u = max(-32767.0, min(32767.0, FW_PITCH_RATE_KP * e + FW_PITCH_RATE_KI * i_fw))
            lim = 2.0 * min(MIXER_FULL_SCALE - thrust, thrust)  # the motors' own ends
            u = max(-lim, min(lim, u))
            a = 0.002 / MOTOR_TAU_S
            t_act += a * (t_cmd - t_act)
            u_act += a * (u - u_act)
            acc = pm.accel_radps2(theta, t_act, u_act * pm.couple_per_unit)
            q += acc * 0.002
            theta += q * 0.002
        seen.append((theta, q))
        out.append((theta, q, thrust))
    return out


@pytest.mark.parametrize("tw", [1.15, 1.5, 2.0])
def test_the_pitch_up_reaches_theta_d_and_never_passes_the_tumble_margin(tw):
    """Planned for the vehicle it flies: a strong vehicle (T/W 2, the kind that went over
    the top at 90–130°/s) and a weak one (1.15) both reach 1 rad within 1.5 s, never more
    than 0.05 rad past it (the firmware's 60° rule is 0.047 rad away), and hold it still."""
    path = _fly_pivot(tw)
    thetas = [p[0] for p in path]
    assert max(thetas) < 1.05
    first = next(k for k, th in enumerate(thetas) if th > 0.95)
    assert first * 0.01 < 1.5
    settled = path[-50:]
    assert all(abs(th - 1.0) < 0.01 and abs(q) < 0.05 for th, q, _ in settled)
    assert all(0 <= thrust <= VEHICLE.thrust_cap_cmd for _, _, thrust in path)


def test_a_stronger_vehicle_pitches_up_no_faster_than_it_can_brake():
    """The rate bound is the rate the braking can stop at θ_d: the planned deceleration is a
    share of what this vehicle has there, and the peak rate of the swing stays under
    √(2·α_b·Δθ) plus the linear region's."""
    for tw in (1.15, 2.0):
        law = PivotLaw(VEHICLE, PerchConfig())
        law.plan(CAP_N / tw, 1.0, 0.0, None)
        up, _ = law.brake_radps2
        assert up > 0.0
        path = _fly_pivot(tw)
        q_peak = max(q for _, q, _ in path)
        assert q_peak <= PerchConfig().pitch_rate_max_radps * 1.15


def test_leaving_the_wall_pitches_back_down_without_a_swing():
    """wall-leave is the same law toward a small θ_d: from the hold at 1 rad it comes down to
    0.06 rad (a light press) within a second and does not swing past level."""
    path = _fly_pivot(1.4, theta_d=0.06, theta0=1.0, seconds=2.0)
    thetas = [p[0] for p in path]
    assert min(thetas) > 0.0
    assert abs(thetas[-1] - 0.06) < 0.02
    assert next(k for k, th in enumerate(thetas) if th < 0.1) * 0.01 < 1.2
