"""Perch phase: pitch-up ramp, friction thrust window, contact freezes, x target at stand-off."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from controllers import Reference, VehicleModel, VehicleState, make_controller
from controllers.perch import PerchController, PitchRamp, friction_window

MG_32G = 0.032 * 9.81
CAP_N = 60000 * 0.48 / 65535


def _perched(pitch: float = 1.0, z: float = 1.5, contact: bool = True, t_s: float = 0.0,
             x: float = 1.0, front_range_m: float | None = None) -> VehicleState:
    return VehicleState(t_s, np.array([x, 0.5, z]), np.zeros(3), np.array([0.0, pitch, 0.0]),
                        contact=contact, front_range_m=front_range_m)


PERCH_REF = Reference(np.array([1.0, 0.5, 1.5]), phase="perch", theta_d_rad=1.0)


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


@pytest.mark.parametrize("shape", ["minjerk", "cosine"])
def test_ramp_goes_from_start_to_target_in_the_set_time_and_rests_at_both_ends(shape: str) -> None:
    ramp = PitchRamp(0.4, shape)
    ramp.start(10.0, 0.0, 1.0)
    assert ramp.sample(10.0) == (0.0, 0.0, 0.0)
    assert ramp.sample(10.4) == (1.0, 0.0, 0.0)
    mid, mid_rate, _ = ramp.sample(10.2)
    assert mid == pytest.approx(0.5)
    peak = 1.875 if shape == "minjerk" else math.pi / 2  # peak rate × T/Δθ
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
    ref = Reference(np.array([1.0, 0.5, 1.5]), phase="perch", theta_d_rad=1.3)  # 74.5°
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


def test_x_adaptation_is_frozen_in_contact_even_when_unactuated_adaptation_is_on() -> None:
    ctrl = PerchController({"perch": {"adapt_unactuated": True}}, VehicleModel())
    ref = Reference(np.array([1.3, 0.5, 1.5]), phase="perch", theta_d_rad=1.0)  # inside wall
    for k in range(50):
        ctrl.update(_perched(t_s=0.01 * k), ref, 0.01)
    x = ctrl.internals()["channels"]["x"]
    assert x["frozen"] and x["w_norm"] == 0.0 and x["e"] == pytest.approx(0.3)
    for k in range(50, 100):
        ctrl.update(_perched(contact=False, t_s=0.01 * k), ref, 0.01)
    assert ctrl.internals()["channels"]["x"]["w_norm"] > 0.0


def test_x_target_sits_at_the_contact_standoff_from_the_front_ranger() -> None:
    ctrl = PerchController({}, VehicleModel())
    ref = Reference(np.array([1.2, 0.5, 1.5]), phase="perch", theta_d_rad=1.0)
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


def test_the_rate_mode_stages_target_the_firmware_torque_then_hold():
    import math as _m

    import numpy as _np

    from controllers import Reference, VehicleState, make_controller

    ctl = make_controller("fl", {"perch": {"contact_law": "stages"}})
    w = ctl.perch.model.hover_thrust_n

    def state(pitch, q_radps=0.0):
        return VehicleState(t_s=0.0, pos_m=_np.array([1.0, 0.5, 1.5]), vel_mps=_np.zeros(3),
                            rpy_rad=_np.array([0.0, pitch, 0.0]),
                            rates_radps=_np.array([0.0, q_radps, 0.0]), contact=True)

    ref = Reference(pos_m=_np.array([1.0, 0.5, 1.5]), phase="perch", theta_d_rad=1.0,
                    stage="contact-pitch")
    cmd = ctl.update(state(0.0, _m.radians(10.0)), ref, 0.01)
    assert cmd.rate_mode and cmd.roll_deg == 0.0 and cmd.yawrate_dps == 0.0
    pc = ctl.perch.perch
    assert cmd.thrust == ctl.perch.model.thrust_cmd(pc.rate_k_early * w)
    u = min(pc.rate_torque_max, 2.0 * (65535 - cmd.thrust) - pc.rate_torque_margin)
    assert cmd.pitch_deg == pytest.approx(10.0 + u / pc.fw_pitch_rate_kp)  # gyro + e, I = 0
    assert ctl.perch.i_hat == pytest.approx(u / pc.fw_pitch_rate_kp * 0.01)
    cmd = ctl.update(state(0.3), ref, 0.01)
    assert cmd.thrust == min(60000, ctl.perch.model.thrust_cmd(pc.rate_k * w / _m.cos(0.3)))
    hold = Reference(pos_m=ref.pos_m, phase="perch", theta_d_rad=1.0, stage="contact-hold")
    cmd = ctl.update(state(0.95), hold, 0.01)
    assert cmd.rate_mode and cmd.thrust == pc.hold_thrust < 60000
    assert cmd.pitch_deg == pytest.approx(pc.hold_k * _m.degrees(0.05))
    assert ctl.update(state(0.5), hold, 0.01).pitch_deg == pytest.approx(pc.hold_rate_max_dps)
    leave = Reference(pos_m=ref.pos_m, phase="perch", theta_d_rad=0.9, stage="wall-leave")
    cmd = ctl.update(state(1.0), leave, 0.01)
    assert not cmd.rate_mode and cmd.pitch_deg < _m.degrees(1.0)


def _wall_state(pitch, q_radps=0.0, roll=0.0, acc_z_g=None):
    import numpy as _np

    from controllers import VehicleState
    return VehicleState(t_s=0.0, pos_m=_np.array([1.0, 0.5, 1.5]), vel_mps=_np.zeros(3),
                        rpy_rad=_np.array([roll, pitch, 0.0]),
                        rates_radps=_np.array([0.0, q_radps, 0.0]), contact=True,
                        acc_z_g=acc_z_g)


def _wall_ref(stage, theta_d=1.0):
    import numpy as _np

    from controllers import Reference
    return Reference(pos_m=_np.array([1.0, 0.5, 1.5]), phase="perch", theta_d_rad=theta_d,
                     stage=stage)


def test_the_pivot_moment_law_balances_the_weight_about_the_tip_at_rest():
    """At θ_d and at rest the thrust alone holds the pitch: a·T = W·(a cos θ + h sin θ), the
    statics of a vehicle pivoting on its bumper tip (a = 0.0559 m ahead, h = 0.035 m above the
    CoM); the rate loop's couple is left at zero."""
    import math as _m

    from controllers import make_controller
    ctl = make_controller("fl")
    pc = ctl.perch.perch
    w = ctl.perch.model.hover_thrust_n
    cmd = ctl.update(_wall_state(1.0), _wall_ref("contact-hold"), 0.01)
    t_star = w * (_m.cos(1.0) + pc.tip_z_m / pc.tip_x_m * _m.sin(1.0))
    assert cmd.rate_mode
    assert cmd.thrust == ctl.perch.model.thrust_cmd(t_star)
    assert abs(ctl.perch.rate_torque) < 30.0  # firmware units: ≈ 4e-6 N m
    assert cmd.pitch_deg == pytest.approx(0.0, abs=0.2)  # gyro + e with e ≈ 0


def test_the_pivot_moment_law_pitches_up_with_all_it_has_and_brakes_an_overshoot():
    """Far below θ_d: the thrust cap plus the mixer's whole headroom as couple (the largest
    moment about the tip). Past θ_d and still turning: the thrust falls to the stick floor
    W/(cos θ + μ sin θ) and the couple turns nose-back; neither ever leaves its range."""
    import math as _m

    from controllers import VehicleModel, make_controller
    ctl = make_controller("fl", None, VehicleModel(mass_kg=0.040))  # the paper's 40 g
    pc = ctl.perch.perch
    w = ctl.perch.model.hover_thrust_n
    up = ctl.update(_wall_state(0.3, 0.5), _wall_ref("contact-pitch"), 0.01)
    assert up.thrust == 60000
    assert ctl.perch.rate_torque == pytest.approx(
        min(pc.rate_torque_max, 2.0 * (65535 - 60000) - pc.rate_torque_margin))
    assert up.pitch_deg > _m.degrees(0.5)  # the rate asked leads the gyro
    # recorded: the couple asked of the rate loop, 4 motors × ±u/2 × 0.12 N/65535 × arm/√2
    couple = ctl.internals()["pivot_couple_nm"]
    assert couple == pytest.approx(ctl.perch.rate_torque * 2 * 0.12 * 0.046 / _m.sqrt(2) / 65535)
    ctl.perch.reset()
    over = ctl.update(_wall_state(1.15, 1.0), _wall_ref("contact-hold"), 0.01)
    floor = w / (_m.cos(1.15) + pc.contact_mu * _m.sin(1.15))
    assert over.thrust == ctl.perch.model.thrust_cmd(floor)
    assert ctl.perch.rate_torque < 0.0
    assert abs(ctl.perch.rate_torque) <= pc.rate_torque_max
    assert over.pitch_deg < _m.degrees(1.0)  # less than the gyro: braking


def test_the_pivot_moment_law_pumps_a_stalled_pitch_up():
    """Falling back below the weight's peak lever, the thrust drops to the weight (the stick
    floor at least), so that the next swing up at the cap carries more energy over the peak."""
    from controllers import VehicleModel, make_controller
    ctl = make_controller("fl", None, VehicleModel(mass_kg=0.040))
    rising = ctl.update(_wall_state(0.4, 0.3), _wall_ref("contact-pitch"), 0.01)
    ctl.perch.reset()
    falling = ctl.update(_wall_state(0.4, -0.5), _wall_ref("contact-pitch"), 0.01)
    assert rising.thrust == 60000
    assert falling.thrust < 0.95 * rising.thrust


def test_the_pivot_moment_law_integrates_a_steady_pitch_error_in_the_hold_only():
    """Held 0.05 rad above θ_d (a model error the PD alone would leave, which on the fake
    sat past the 60° tumble rule), the hold's integral asks for ever more nose-back moment,
    up to its bound; the swing up (contact-pitch) never winds it up, and a new entry into
    rate mode starts it from zero."""
    from controllers import VehicleModel, make_controller
    ctl = make_controller("fl", None, VehicleModel(mass_kg=0.040))
    pc = ctl.perch.perch
    for _ in range(50):
        ctl.update(_wall_state(1.05), _wall_ref("contact-pitch"), 0.01)
    assert ctl.perch.theta_int == 0.0
    moments = []  # about the tip: a·T + the rate loop's couple
    model = ctl.perch.model
    assert pc.contact_ki * 0.05 * 6.0 > pc.contact_ki_max  # 6 s of it reach the bound
    for _ in range(600):
        cmd = ctl.update(_wall_state(1.05), _wall_ref("contact-hold"), 0.01)
        moments.append(pc.tip_x_m * model.u1_from_cmd(cmd.thrust)
                       + ctl.internals()["pivot_couple_nm"])
    assert ctl.perch.theta_int == pytest.approx(-pc.contact_ki_max)  # bounded
    assert moments[-1] < moments[0] - 1e-4  # more nose-back moment than at first
    assert all(b <= a + 2e-6 for a, b in itertools.pairwise(moments))  # (one thrust step)
    ctl.update(_wall_state(0.0), _wall_ref("wall-leave", 0.0), 0.01)
    ctl.update(_wall_state(1.05), _wall_ref("contact-hold"), 0.01)
    assert abs(ctl.perch.theta_int) <= pc.contact_ki * 0.05 * 0.01 + 1e-12
    # outside the band (the swing itself) the hold does not integrate either
    ctl.perch.reset()
    ctl.update(_wall_state(0.5), _wall_ref("contact-hold"), 0.01)
    assert ctl.perch.theta_int == 0.0


def test_on_the_wall_the_firmware_yaw_setpoint_follows_the_measured_yaw():
    """The wall's friction holds the yaw, so the rate-mode stages move the firmware's yaw
    setpoint (which integrates the commanded rate) onto the measured yaw instead of fighting
    it: from the yaw at entry, the host's copy converges on a 0.1 rad yaw offset within a
    second, and the command (clockwise-positive deg/s on the wire) turns the way it does."""
    import math as _m

    import numpy as _np

    from controllers import VehicleState, make_controller

    def state(yaw):
        return VehicleState(t_s=0.0, pos_m=_np.array([1.0, 0.5, 1.5]), vel_mps=_np.zeros(3),
                            rpy_rad=_np.array([0.0, 1.0, yaw]), rates_radps=_np.zeros(3),
                            contact=True)

    ctl = make_controller("fl")
    cmd = ctl.update(state(0.0), _wall_ref("contact-hold"), 0.01)
    assert cmd.rate_mode and cmd.yawrate_dps == 0.0
    k = ctl.perch.perch.contact_yaw_follow_per_s
    cmd = ctl.update(state(0.1), _wall_ref("contact-hold"), 0.01)  # friction turned it CCW
    assert cmd.yawrate_dps == pytest.approx(-_m.degrees(k * 0.1))  # a CCW rate, on the wire
    for _ in range(100):
        ctl.update(state(0.1), _wall_ref("contact-hold"), 0.01)
    assert ctl.perch.yaw_fw_rad == pytest.approx(0.1, abs=0.1 * _m.exp(-k * 1.0) * 1.1)
    off = make_controller("fl", {"perch": {"contact_yaw_follow_per_s": 0.0}})
    off.update(state(0.0), _wall_ref("contact-hold"), 0.01)
    assert off.update(state(0.1), _wall_ref("contact-hold"), 0.01).yawrate_dps == 0.0


def test_the_rate_mode_stages_start_from_the_firmware_loop_state_and_unwind_its_roll_integral():
    """The rate-mode commands make the firmware's rate loop output a chosen couple, so the
    host's copies of its integrators start where the logged ones are (a pitch integral wound
    in free flight, assumed 0, is a couple nobody asked for), the roll-rate command cancels
    what free flight left in the roll integral (it decays with kp/ki = 0.5 s; the loop's
    own integral action stays), and the yaw follow starts from the firmware's yaw setpoint."""
    from controllers import RateLoopState

    def state(loop, roll_rate_radps=0.0):
        return VehicleState(t_s=0.0, pos_m=np.array([1.0, 0.5, 1.5]), vel_mps=np.zeros(3),
                            rpy_rad=np.array([0.0, 1.0, 0.0]),
                            rates_radps=np.array([roll_rate_radps, 0.0, 0.0]), contact=True,
                            rate_loop=loop)

    loop = RateLoopState(roll_i_out=1000.0, pitch_i_out=2000.0, yaw_setpoint_rad=0.05)
    synced, blind = make_controller("fl"), make_controller("fl")
    a = synced.update(state(loop), _wall_ref("contact-hold"), 0.01)
    b = blind.update(state(None), _wall_ref("contact-hold"), 0.01)
    pc = synced.perch.perch
    # the same torque target; the firmware already holds ki·I = 2000 of it
    assert a.pitch_deg - b.pitch_deg == pytest.approx(-2000.0 / pc.fw_pitch_rate_kp)
    # roll: p_cmd = −(ki/kp)·I, which makes kp·p_cmd + ki·I = 0
    assert a.roll_deg == pytest.approx(-pc.fw_roll_rate_ki / pc.fw_roll_rate_kp * 2.0)
    assert b.roll_deg == 0.0
    assert pc.fw_roll_rate_kp * a.roll_deg + 1000.0 == pytest.approx(0.0)
    # yaw: the setpoint 0.05 rad CCW of the vehicle moves back clockwise (> 0 on the wire)
    k = pc.contact_yaw_follow_per_s
    assert a.yawrate_dps == pytest.approx(math.degrees(k * 0.05))
    assert b.yawrate_dps == 0.0
    for _ in range(99):
        a = synced.update(state(loop), _wall_ref("contact-hold"), 0.01)
    assert abs(a.roll_deg) < 0.15 * 4.0  # 1 s later: e^(-2) of it is left
    # only the integral from before the stage is taken out: a rolling vehicle gets no
    # command against its rate (the firmware's own P and I act on it as before)
    c = make_controller("fl")
    cmd = c.update(state(None, math.radians(20.0)), _wall_ref("contact-hold"), 0.01)
    assert cmd.roll_deg == 0.0 and c.perch.i_roll_hat == 0.0
    off = make_controller("fl", {"perch": {"contact_roll_unwind": False}})
    assert off.update(state(loop), _wall_ref("contact-hold"), 0.01).roll_deg == 0.0


def test_on_the_wall_the_roll_hold_turns_a_drift_back_and_leaves_a_held_roll_alone():
    """At 1 rad a slipping tip lets the airframe turn about the other one (roll and yaw
    together): beyond a band about the roll it entered the rate-mode stages with, the roll
    rate asked turns it back (deg/s per deg, bounded); inside the band nothing is asked, so
    the firmware's roll-rate integral is not wound up against a roll the wall holds still."""
    ctl = make_controller("fl")
    pc = ctl.perch.perch
    ctl.update(_wall_state(1.0, roll=0.02), _wall_ref("contact-hold"), 0.01)  # entry
    assert ctl.perch.roll_entry_rad == pytest.approx(0.02)
    inside = ctl.update(_wall_state(1.0, roll=0.02 + 0.9 * pc.contact_roll_band_rad),
                        _wall_ref("contact-hold"), 0.01)
    assert inside.roll_deg == 0.0
    drift = ctl.update(_wall_state(1.0, roll=0.02 + pc.contact_roll_band_rad + 0.05),
                       _wall_ref("contact-hold"), 0.01)
    assert drift.roll_deg == pytest.approx(-pc.contact_roll_hold_per_s * math.degrees(0.05))
    # right side down (> 0) is turned back left (< 0), and the other way; never past the bound
    far = ctl.update(_wall_state(1.0, roll=-0.6), _wall_ref("contact-hold"), 0.01)
    assert far.roll_deg == pytest.approx(pc.contact_roll_rate_max_dps)
    off = make_controller("fl", {"perch": {"contact_roll_hold_per_s": 0.0}})
    off.update(_wall_state(1.0, roll=0.0), _wall_ref("contact-hold"), 0.01)
    assert off.update(_wall_state(1.0, roll=0.3), _wall_ref("contact-hold"),
                      0.01).roll_deg == 0.0


def test_the_hold_takes_its_pitch_from_the_accelerometer_while_still():
    """On the wall at rest the accelerometer reads acc.z = cos φ·cos θ (the firmware's tumble
    rule cuts the motors when it stays below 0.5 g for 1 s). The onboard estimate read 1.0 rad
    at 1.05 true after a swing up on the fake; the hold follows the difference (its time
    constant), not while the airframe pivots, not in the swing (contact-pitch), and from zero
    at each entry into rate mode."""
    ctl = make_controller("fl", None, VehicleModel(mass_kg=0.040))
    pc = ctl.perch.perch
    roll = 0.03
    acc_z = math.cos(roll) * math.cos(1.05)
    for _ in range(20):
        ctl.update(_wall_state(1.0, roll=roll, acc_z_g=acc_z), _wall_ref("contact-pitch"),
                   0.01)
    assert ctl.perch.tilt_offset_rad == 0.0
    for _ in range(round(6 * pc.contact_tilt_tau_s / 0.01)):  # 6 time constants
        ctl.update(_wall_state(1.0, roll=roll, acc_z_g=acc_z), _wall_ref("contact-hold"),
                   0.01)
    assert ctl.perch.tilt_offset_rad == pytest.approx(0.05, abs=0.05 * math.exp(-6) + 1e-6)
    # the law now sees 1.05: held there, it asks for more nose-back moment than at 1.0
    model = ctl.perch.model
    fresh = make_controller("fl", None, VehicleModel(mass_kg=0.040))
    at_1 = fresh.update(_wall_state(1.0, roll=roll), _wall_ref("contact-hold"), 0.01)
    corrected = ctl.update(_wall_state(1.0, roll=roll, acc_z_g=acc_z),
                           _wall_ref("contact-hold"), 0.01)

    def moment(c, cmd):
        return pc.tip_x_m * model.u1_from_cmd(cmd.thrust) + c.internals()["pivot_couple_nm"]

    assert moment(ctl, corrected) < moment(fresh, at_1) - 1e-4
    before = ctl.perch.tilt_offset_rad
    ctl.update(_wall_state(1.0, roll=roll, q_radps=0.5, acc_z_g=0.2), _wall_ref("contact-hold"),
               0.01)
    assert ctl.perch.tilt_offset_rad == before  # pivoting: the accelerometer sees more
    ctl.update(_wall_state(0.0, roll=0.0), _wall_ref("wall-leave", 0.0), 0.01)
    ctl.update(_wall_state(1.0, roll=roll), _wall_ref("contact-hold"), 0.01)
    assert ctl.perch.tilt_offset_rad == 0.0  # a new entry, no accelerometer: none


def test_the_pivot_law_brakes_on_a_curve_ahead_of_theta_d_and_continuously():
    """Past the weight's peak lever the pitch rate is kept under √(2·a·(θ_d − θ)) (taken
    ``contact_brake_lead_s`` ahead): a swing above the curve asks for more nose-back moment
    than the PD alone, a swing inside the dead band for the PD's own, and the extra grows
    from zero, so the hold's small swings about θ_d see no step."""
    model = VehicleModel(mass_kg=0.040)
    on = make_controller("fl", None, model)
    pd = make_controller("fl", {"perch": {"contact_brake_radps2": 0.0}}, model)
    pc = on.perch.perch

    def moment(c, theta, q):
        c.perch.reset()
        cmd = c.update(_wall_state(theta, q), _wall_ref("contact-hold"), 0.01)
        return pc.tip_x_m * model.u1_from_cmd(cmd.thrust) + c.internals()["pivot_couple_nm"]

    theta = 0.85

    def excess(q):  # the rate above the curve, taken lead_s ahead, less the dead band
        ahead = theta - 1.0 + q * pc.contact_brake_lead_s
        return q - math.sqrt(max(0.0, -2.0 * pc.contact_brake_radps2 * ahead)) \
            - pc.contact_brake_dead_radps

    lo, hi = 0.0, 3.0  # the rate where the braking starts, by bisection
    for _ in range(60):
        q_start = 0.5 * (lo + hi)
        lo, hi = (q_start, hi) if excess(q_start) < 0.0 else (lo, q_start)
    inside = q_start - 0.05
    assert moment(on, theta, inside) == pytest.approx(moment(pd, theta, inside), abs=1e-9)
    just = q_start + 1e-4
    assert moment(on, theta, just) == pytest.approx(moment(pd, theta, just), abs=1e-5)
    fast = q_start + 0.5
    assert moment(on, theta, fast) < moment(pd, theta, fast) - 1e-4
    # below the curve's start (the swing over the peak lever) it never acts
    assert moment(on, 0.5, 2.5) == pytest.approx(moment(pd, 0.5, 2.5), abs=1e-9)
