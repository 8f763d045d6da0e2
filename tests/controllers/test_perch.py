"""Perch phase: pitch-up ramp, friction thrust window, contact freezes, x target at stand-off."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from controllers import RateLoopState, Reference, VehicleModel, VehicleState, make_controller
from controllers.perch import PerchController, PitchRamp, friction_window
from controllers.perch.pivot import TILT_TAU_S
from controllers.perch.rate_loop import FW_PITCH_RATE_KP, FW_ROLL_RATE_KI, FW_ROLL_RATE_KP
from controllers.perch.wall_attitude import (
    ROLL_BAND_RAD,
    ROLL_HOLD_PER_S,
    ROLL_RATE_MAX_DPS,
    YAW_FOLLOW_PER_S,
)
from controllers.stages import Phase, Stage

MG_32G = 0.032 * 9.81
CAP_N = 60000 * 0.48 / 65535


def _perched(pitch: float = 1.0, z: float = 1.5, contact: bool = True, t_s: float = 0.0,
             x: float = 1.0, front_range_m: float | None = None) -> VehicleState:
    return VehicleState(t_s, np.array([x, 0.5, z]), np.zeros(3), np.array([0.0, pitch, 0.0]),
                        contact=contact, front_range_m=front_range_m)


PERCH_REF = Reference(np.array([1.0, 0.5, 1.5]), phase=Phase.PERCH, theta_d_rad=1.0)


@pytest.mark.parametrize(
    ("mu", "t_min_over_mg", "t_max_over_mg"),
    [(0.2, 1.41, 2.69), (0.3, 1.26, 3.47), (0.5, 1.04, 8.36), (0.8, 0.82, math.inf)],
)
def test_friction_window_at_1_rad_matches_the_statics_table(
    mu: float, t_min_over_mg: float, t_max_over_mg: float
) -> None:
    t_min, t_max = friction_window(0.032, 9.81, 1.0, mu)
    assert t_min / MG_32G == pytest.approx(t_min_over_mg, abs=0.005)
    if math.isinf(t_max_over_mg):
        assert math.isinf(t_max)
    else:
        assert t_max / MG_32G == pytest.approx(t_max_over_mg, rel=0.005)


def test_at_40_g_the_capped_thrust_needs_mu_0_42() -> None:
    t_min_041, _ = friction_window(0.040, 9.81, 1.0, 0.41)
    t_min_043, _ = friction_window(0.040, 9.81, 1.0, 0.43)
    assert t_min_041 > CAP_N > t_min_043


def test_ramp_goes_from_start_to_target_in_the_set_time_and_rests_at_both_ends() -> None:
    ramp = PitchRamp(0.4)
    ramp.start(10.0, 0.0, 1.0)
    assert ramp.sample(10.0) == (0.0, 0.0, 0.0)
    assert ramp.sample(10.4) == (1.0, 0.0, 0.0)
    mid, mid_rate, _ = ramp.sample(10.2)
    assert mid == pytest.approx(0.5)
    peak = 1.875  # the minimum-jerk profile's peak rate × T/Δθ
    assert mid_rate == pytest.approx(peak / 0.4)
    ts = np.linspace(10.0, 10.4, 81)
    values = [ramp.sample(t)[0] for t in ts]
    assert all(b >= a for a, b in itertools.pairwise(values))
    # the derivatives are the derivatives
    h = 1e-6
    for t in (10.05, 10.13, 10.31):
        _, th_dot, th_ddot = ramp.sample(t)
        assert th_dot == pytest.approx((ramp.sample(t + h)[0] - ramp.sample(t - h)[0]) / (2 * h),
                                       rel=1e-5)
        assert th_ddot == pytest.approx(
            (ramp.sample(t + h)[1] - ramp.sample(t - h)[1]) / (2 * h), rel=1e-4, abs=1e-6)


def test_pitch_command_follows_the_ramp_from_level_to_1_rad_in_0_4_s() -> None:
    ctrl = PerchController({}, VehicleModel(), adaptive=True)
    pitches = []
    for k in range(51):
        cmd = ctrl.update(_perched(pitch=0.0, contact=False, t_s=0.01 * k), PERCH_REF, 0.01)
        pitches.append(cmd.pitch_deg)
    assert pitches[0] == 0.0
    assert pitches[20] == pytest.approx(math.degrees(0.5), abs=1e-9)  # half-way at T/2
    assert pitches[40] == pytest.approx(math.degrees(1.0), abs=1e-9)
    assert pitches[50] == pytest.approx(math.degrees(1.0), abs=1e-9)
    assert max(np.diff(pitches)) <= 4.0 + 1e-9  # never beyond the 400°/s rate limit


def test_perch_pitch_target_is_clipped_below_the_tumble_angle() -> None:
    ctrl = PerchController({}, VehicleModel())
    ref = Reference(np.array([1.0, 0.5, 1.5]), phase=Phase.PERCH, theta_d_rad=1.3)  # 74.5°
    pitches = [ctrl.update(_perched(pitch=0.0, t_s=0.01 * k), ref, 0.01).pitch_deg
               for k in range(100)]
    assert max(pitches) == pytest.approx(58.0)
    assert pitches[-1] == pytest.approx(58.0)


def test_in_contact_the_thrust_stays_inside_the_friction_window() -> None:
    model = VehicleModel()
    ctrl = PerchController({"perch": {"mu": 0.5}}, model)
    # z holds exactly: friction shares the weight, so the law asks m·g/(cos 1 + μ sin 1) =
    # T_min, below the RPYT cap (m·g/cos 1 = 0.581 N would be above it), floored at 1.05·T_min
    cmd = ctrl.update(_perched(), PERCH_REF, 0.01)
    t_min, _ = friction_window(0.032, 9.81, 1.0, 0.5)
    assert cmd.thrust < 60000
    assert model.u1_from_cmd(cmd.thrust) == pytest.approx(1.05 * t_min, abs=1e-5)
    assert {"perch_window", "contact_freeze"} <= cmd.flags
    assert ctrl.internals()["channels"]["z"]["frozen"]
    # 0.8 m above the target the law asks for 0.11 N: floored at 1.05·T_min = 0.343 N
    ctrl.reset()
    cmd = ctrl.update(_perched(z=2.3), PERCH_REF, 0.01)
    assert model.u1_from_cmd(cmd.thrust) == pytest.approx(1.05 * t_min, abs=1e-5)
    assert "thrust_min" in cmd.flags


def test_without_enough_friction_it_presses_at_the_cap_and_says_so() -> None:
    model = VehicleModel(mass_kg=0.040)
    ctrl = PerchController({"perch": {"mu": 0.1}}, model)
    cmd = ctrl.update(_perched(z=2.3), PERCH_REF, 0.01)
    assert "perch_infeasible" in cmd.flags
    assert cmd.thrust == 60000


def test_the_unactuated_channels_never_adapt_in_or_out_of_contact() -> None:
    """θ_p and x_p are evaluated and recorded, but RPYT cannot apply their outputs: a weight
    law fed by an error nothing acts on would only wind up."""
    ctrl = PerchController({}, VehicleModel())
    ref = Reference(np.array([1.3, 0.5, 1.5]), phase=Phase.PERCH, theta_d_rad=1.0)  # in wall
    for k in range(100):
        ctrl.update(_perched(contact=k < 50, t_s=0.01 * k), ref, 0.01)
        for name in ("theta", "x"):
            ch = ctrl.internals()["channels"][name]
            assert ch["frozen"] and ch["w_norm"] == 0.0
    assert ctrl.internals()["channels"]["x"]["e"] == pytest.approx(0.3)


def test_x_target_sits_at_the_contact_standoff_from_the_front_ranger() -> None:
    ctrl = PerchController({}, VehicleModel())
    ref = Reference(np.array([1.2, 0.5, 1.5]), phase=Phase.PERCH, theta_d_rad=1.0)
    ctrl.update(_perched(x=0.9, contact=False, front_range_m=0.2), ref, 0.01)
    x_wall = 0.9 + 0.2 * math.cos(1.0)  # the front ray points (cos θ, 0, −sin θ)
    assert ctrl.internals()["channels"]["x"]["e"] == pytest.approx(x_wall - 0.06 - 0.9)


def test_switching_to_perch_continues_from_the_commanded_pitch_without_a_jump() -> None:
    ctrl = make_controller("chnn", {})
    free_ref = Reference(np.array([0.9, 0.5, 1.5]), acc_mps2=np.array([1.0, 0.0, 0.0]))
    state = _perched(pitch=0.0, x=0.9, contact=False)
    for _ in range(20):
        last = ctrl.update(state, free_ref, 0.01)
    assert last.pitch_deg == pytest.approx(math.degrees(math.atan2(1.0, 9.81)), abs=0.01)
    first = ctrl.update(state, PERCH_REF, 0.01)
    assert abs(first.pitch_deg - last.pitch_deg) < 0.01
    assert set(ctrl.internals()["channels"]) == {"theta", "z", "x"}


def test_leaving_the_wall_pitches_back_in_rate_mode_then_settles_level_in_angle_mode():
    """wall-leave is the pivot law toward the leave's θ_d, in rate mode (a pitch back in angle
    mode at the cap turned the nose over the top); the level settle after it is angle mode."""
    ctl = make_controller("fl")
    ctl.update(_wall_state(1.0), _wall_ref(Stage.CONTACT_HOLD), 0.01)
    leave = [ctl.update(_wall_state(1.0, t_s=0.01 * k), _wall_ref(Stage.WALL_LEAVE, 0.06), 0.01)
             for k in range(1, 11)]
    assert all(c.rate_mode for c in leave)
    assert ctl.perch.contact.pitch_rate_ref_radps < 0.0  # back down, toward the wall's press
    settle = ctl.update(_wall_state(0.06), _wall_ref(Stage.WALL_SETTLE, 0.0), 0.01)
    assert not settle.rate_mode


def _wall_state(pitch, q_radps=0.0, roll=0.0, acc_z_g=None, t_s=0.0):
    return VehicleState(t_s=t_s, pos_m=np.array([1.0, 0.5, 1.5]), vel_mps=np.zeros(3),
                        rpy_rad=np.array([roll, pitch, 0.0]),
                        rates_radps=np.array([0.0, q_radps, 0.0]), contact=True,
                        acc_z_g=acc_z_g)


def _wall_ref(stage, theta_d=1.0):
    return Reference(pos_m=np.array([1.0, 0.5, 1.5]), phase=Phase.PERCH, theta_d_rad=theta_d,
                     stage=stage)


def test_on_the_wall_the_firmware_yaw_setpoint_follows_the_measured_yaw():
    """The wall's friction holds the yaw, so the rate-mode stages move the firmware's yaw
    setpoint (which integrates the commanded rate) onto the measured yaw instead of fighting
    it: from the yaw at entry, the host's copy converges on a 0.1 rad yaw offset within a
    second, and the command (clockwise-positive deg/s on the wire) turns the way it does."""

    def state(yaw):
        return VehicleState(t_s=0.0, pos_m=np.array([1.0, 0.5, 1.5]), vel_mps=np.zeros(3),
                            rpy_rad=np.array([0.0, 1.0, yaw]), rates_radps=np.zeros(3),
                            contact=True)

    ctl = make_controller("fl")
    cmd = ctl.update(state(0.0), _wall_ref(Stage.CONTACT_HOLD), 0.01)
    assert cmd.rate_mode and cmd.yawrate_dps == 0.0
    k = YAW_FOLLOW_PER_S
    cmd = ctl.update(state(0.1), _wall_ref(Stage.CONTACT_HOLD), 0.01)  # friction turned it CCW
    assert cmd.yawrate_dps == pytest.approx(-math.degrees(k * 0.1))  # a CCW rate, on the wire
    for _ in range(100):
        ctl.update(state(0.1), _wall_ref(Stage.CONTACT_HOLD), 0.01)
    assert ctl.perch.wall_yaw.setpoint_rad == pytest.approx(
        0.1, abs=0.1 * math.exp(-k * 1.0) * 1.1)


def test_the_rate_mode_stages_start_from_the_firmware_loop_state_and_unwind_its_roll_integral():
    """The rate-mode commands make the firmware's rate loop output a chosen couple and track
    a chosen rate, so the host's copies of its integrators start where the logged ones are
    (a pitch integral wound in free flight, assumed 0, is a couple nobody asked for), the
    roll-rate command cancels
    what free flight left in the roll integral (it decays with kp/ki = 0.5 s; the loop's
    own integral action stays), and the yaw follow starts from the firmware's yaw setpoint."""

    def state(loop, roll_rate_radps=0.0):
        return VehicleState(t_s=0.0, pos_m=np.array([1.0, 0.5, 1.5]), vel_mps=np.zeros(3),
                            rpy_rad=np.array([0.0, 1.0, 0.0]),
                            rates_radps=np.array([roll_rate_radps, 0.0, 0.0]), contact=True,
                            rate_loop=loop)

    loop = RateLoopState(roll_i_out=1000.0, pitch_i_out=2000.0, yaw_setpoint_rad=0.05)
    synced, blind = make_controller("fl"), make_controller("fl")
    a = synced.update(state(loop), _wall_ref(Stage.CONTACT_HOLD), 0.01)
    b = blind.update(state(None), _wall_ref(Stage.CONTACT_HOLD), 0.01)
    # the same output asked; the firmware already holds ki·I = 2000 of it
    assert a.pitch_deg - b.pitch_deg == pytest.approx(-2000.0 / FW_PITCH_RATE_KP)
    # roll: p_cmd = −(ki/kp)·I, which makes kp·p_cmd + ki·I = 0
    assert a.roll_deg == pytest.approx(-FW_ROLL_RATE_KI / FW_ROLL_RATE_KP * 2.0)
    assert b.roll_deg == 0.0
    assert FW_ROLL_RATE_KP * a.roll_deg + 1000.0 == pytest.approx(0.0)
    # yaw: the setpoint 0.05 rad CCW of the vehicle moves back clockwise (> 0 on the wire)
    assert a.yawrate_dps == pytest.approx(math.degrees(YAW_FOLLOW_PER_S * 0.05))
    assert b.yawrate_dps == 0.0
    for _ in range(99):
        a = synced.update(state(loop), _wall_ref(Stage.CONTACT_HOLD), 0.01)
    assert abs(a.roll_deg) < 0.15 * 4.0  # 1 s later: e^(-2) of it is left
    # only the integral from before the stage is taken out: a rolling vehicle gets no
    # command against its rate (the firmware's own P and I act on it as before)
    c = make_controller("fl")
    cmd = c.update(state(None, math.radians(20.0)), _wall_ref(Stage.CONTACT_HOLD), 0.01)
    assert cmd.roll_deg == 0.0 and c.perch.contact.rate_loop.i_roll_hat == 0.0


def test_on_the_wall_the_roll_hold_turns_a_drift_back_and_leaves_a_held_roll_alone():
    """At 1 rad a slipping tip lets the airframe turn about the other one (roll and yaw
    together): beyond a band about level, the roll rate asked turns it back (deg/s per deg,
    bounded); inside the band nothing is asked, so the firmware's roll-rate integral is not
    wound up against a roll the wall holds still."""
    ctl = make_controller("fl")
    hold = _wall_ref(Stage.CONTACT_HOLD)
    ctl.update(_wall_state(1.0, roll=0.02), hold, 0.01)  # entry
    inside = ctl.update(_wall_state(1.0, roll=0.9 * ROLL_BAND_RAD), hold, 0.01)
    assert inside.roll_deg == 0.0
    drift = ctl.update(_wall_state(1.0, roll=ROLL_BAND_RAD + 0.05), hold, 0.01)
    assert drift.roll_deg == pytest.approx(-ROLL_HOLD_PER_S * math.degrees(0.05))
    # right side down (> 0) is turned back left (< 0), and the other way; never past the bound
    far = ctl.update(_wall_state(1.0, roll=-0.6), hold, 0.01)
    assert far.roll_deg == pytest.approx(ROLL_RATE_MAX_DPS)


def test_the_hold_takes_its_pitch_from_the_accelerometer_while_still():
    """On the wall at rest the accelerometer reads acc.z = cos φ·cos θ (the firmware's tumble
    rule cuts the motors when it stays below 0.5 g for 1 s). With the onboard estimate at
    1.0 rad and the truth at 1.05, the hold follows the difference (its time constant), not
    while the airframe pivots, not in the swing (contact-pitch), and from zero at each entry
    into rate mode."""
    ctl = make_controller("fl", None, VehicleModel(mass_kg=0.040))
    pivot = ctl.perch.contact.pivot
    roll = 0.03
    acc_z = math.cos(roll) * math.cos(1.05)
    for _ in range(20):
        ctl.update(_wall_state(1.0, roll=roll, acc_z_g=acc_z), _wall_ref(Stage.CONTACT_PITCH),
                   0.01)
    assert pivot.tilt_offset_rad == 0.0
    for _ in range(round(6 * TILT_TAU_S / 0.01)):  # 6 time constants
        ctl.update(_wall_state(1.0, roll=roll, acc_z_g=acc_z), _wall_ref(Stage.CONTACT_HOLD),
                   0.01)
    assert pivot.tilt_offset_rad == pytest.approx(0.05, abs=0.05 * math.exp(-6) + 1e-6)
    # the law now sees 1.05: held there, it asks to pitch back, where at 1.0 it asks nothing
    fresh = make_controller("fl", None, VehicleModel(mass_kg=0.040))
    fresh.update(_wall_state(1.0, roll=roll), _wall_ref(Stage.CONTACT_HOLD), 0.01)
    ctl.update(_wall_state(1.0, roll=roll, acc_z_g=acc_z), _wall_ref(Stage.CONTACT_HOLD), 0.01)
    assert ctl.perch.contact.pitch_rate_ref_radps < -0.1
    assert abs(fresh.perch.contact.pitch_rate_ref_radps) < 1e-9
    before = pivot.tilt_offset_rad
    ctl.update(_wall_state(1.0, roll=roll, q_radps=0.5, acc_z_g=0.2),
               _wall_ref(Stage.CONTACT_HOLD), 0.01)
    assert pivot.tilt_offset_rad == before  # pivoting: the accelerometer sees more
    ctl.update(_wall_state(0.0, roll=0.0), _wall_ref(Stage.WALL_SETTLE, 0.0), 0.01)
    ctl.update(_wall_state(1.0, roll=roll), _wall_ref(Stage.CONTACT_HOLD), 0.01)
    assert pivot.tilt_offset_rad == 0.0  # a new entry, no accelerometer: none
