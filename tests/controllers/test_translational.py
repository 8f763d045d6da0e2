"""Free-flight mapping virtual accelerations → RPYT, its limits, and the closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import Reference, VehicleModel, VehicleState, make_controller
from controllers.translational import TranslationalController
from tests.controllers.plant import PointMass

NO_RATE_LIMIT = {"limits": {"max_tilt_rate_dps": 0}}
HOVER_CMD_32G = 42860  # round(65535 · 0.032 · 9.81 / 0.48)


Vec3 = tuple[float, float, float]


def _state(pos: Vec3 = (0.0, 0.0, 1.0), vel: Vec3 = (0.0, 0.0, 0.0),
           rpy: Vec3 = (0.0, 0.0, 0.0), t_s: float = 0.0) -> VehicleState:
    return VehicleState(t_s, np.array(pos), np.array(vel), np.array(rpy))


def _fl(config: dict | None = None) -> TranslationalController:
    return TranslationalController(config or NO_RATE_LIMIT, VehicleModel(), adaptive=False)


def test_zero_demand_at_nominal_mass_commands_hover_thrust_and_level_attitude() -> None:
    cmd = _fl().update(_state(), Reference(np.array([0.0, 0.0, 1.0])), 0.01)
    assert cmd.thrust == HOVER_CMD_32G
    assert isinstance(cmd.thrust, int)
    assert cmd.roll_deg == 0.0 and cmd.pitch_deg == 0.0 and cmd.yawrate_dps == 0.0
    assert cmd.flags == frozenset()


def test_plus_x_acceleration_demand_gives_positive_pitch_atan_a_over_g() -> None:
    ref = Reference(np.array([0.0, 0.0, 1.0]), acc_mps2=np.array([2.0, 0.0, 0.0]))
    cmd = _fl().update(_state(), ref, 0.01)
    assert cmd.pitch_deg == pytest.approx(math.degrees(math.atan2(2.0, 9.81)), abs=1e-9)  # 11.52°
    assert cmd.roll_deg == pytest.approx(0.0, abs=1e-12)


def test_minus_y_acceleration_demand_gives_positive_roll() -> None:
    ref = Reference(np.array([0.0, 0.0, 1.0]), acc_mps2=np.array([0.0, -2.0, 0.0]))
    cmd = _fl().update(_state(), ref, 0.01)
    expected = math.degrees(math.asin(2.0 / math.hypot(2.0, 9.81)))  # 11.29°
    assert cmd.roll_deg == pytest.approx(expected, abs=1e-9)
    assert cmd.pitch_deg == pytest.approx(0.0, abs=1e-12)


def test_at_yaw_90_deg_a_plus_x_demand_becomes_positive_roll() -> None:
    # nose toward +y: +x world is to the vehicle's right, reached by right side down
    ref = Reference(np.array([0.0, 0.0, 1.0]), acc_mps2=np.array([2.0, 0.0, 0.0]),
                    yaw_rad=math.pi / 2)
    cmd = _fl().update(_state(rpy=(0.0, 0.0, math.pi / 2)), ref, 0.01)
    assert cmd.roll_deg == pytest.approx(math.degrees(math.asin(2.0 / math.hypot(2.0, 9.81))),
                                         abs=1e-9)
    assert cmd.pitch_deg == pytest.approx(0.0, abs=1e-9)


def test_the_commanded_thrust_vector_reproduces_the_demanded_acceleration() -> None:
    model = VehicleModel()
    acc = np.array([1.2, -0.7, 0.9])
    ref = Reference(np.array([0.0, 0.0, 1.0]), acc_mps2=acc, yaw_rad=0.4)
    ctrl = TranslationalController({**NO_RATE_LIMIT, "yaw": {"kp": 0.0}}, model, adaptive=False)
    cmd = ctrl.update(_state(rpy=(0.0, 0.0, 0.4)), ref, 0.01)
    plant = PointMass(drag_nspm=(0.0, 0.0, 0.0), yaw_rad=0.4)
    plant.step(cmd, 1e-9)
    # drag-free plant, nominal drag at v = 0 is zero too; thrust rounding is 7e-6 N
    a = (plant.vel_mps - 0.0) / 1e-9
    np.testing.assert_allclose(a, acc, atol=2e-3)


def test_positive_yaw_error_commands_negative_cflib_yawrate() -> None:
    ref = Reference(np.array([0.0, 0.0, 1.0]), yaw_rad=0.5)  # CCW
    cmd = _fl().update(_state(), ref, 0.01)
    assert cmd.yawrate_dps == pytest.approx(-math.degrees(2.0 * 0.5))  # kp 2/s → −57.3°/s


def test_tilt_is_limited_to_25_deg_keeping_the_vertical_acceleration() -> None:
    ref = Reference(np.array([0.0, 0.0, 1.0]), acc_mps2=np.array([20.0, 0.0, 0.0]))
    cmd = _fl().update(_state(), ref, 0.01)
    assert cmd.pitch_deg == pytest.approx(25.0, abs=1e-9)
    assert "tilt_limited" in cmd.flags
    assert cmd.thrust == round(HOVER_CMD_32G / math.cos(math.radians(25.0)))


def test_angle_rate_limit_allows_400_deg_per_s() -> None:
    ctrl = TranslationalController({}, VehicleModel(), adaptive=False)
    ref = Reference(np.array([0.0, 0.0, 1.0]), acc_mps2=np.array([3.0, 0.0, 0.0]))
    first = ctrl.update(_state(), ref, 0.01)
    second = ctrl.update(_state(t_s=0.01), ref, 0.01)
    assert first.pitch_deg == pytest.approx(4.0)
    assert second.pitch_deg == pytest.approx(8.0)
    assert "rate_limited" in first.flags


def test_tilt_saturation_flags_and_freezes_x_and_y_adaptation() -> None:
    ctrl = TranslationalController(NO_RATE_LIMIT, VehicleModel(), adaptive=True)
    ref = Reference(np.array([5.0, 0.0, 1.2]))  # 5 m away: tilt-limited; 0.2 m low
    for k in range(10):
        cmd = ctrl.update(_state(t_s=0.01 * k), ref, 0.01)
    assert "tilt_limited" in cmd.flags
    chans = ctrl.internals()["channels"]
    assert chans["x"]["frozen"] and chans["x"]["saturated"]
    assert chans["x"]["w_norm"] == 0.0 and chans["y"]["w_norm"] == 0.0
    assert not chans["z"]["frozen"] and chans["z"]["w_norm"] > 0.0


def test_thrust_saturation_flags_and_freezes_all_three_channels() -> None:
    ctrl = TranslationalController(NO_RATE_LIMIT, VehicleModel(), adaptive=True)
    ref = Reference(np.array([0.3, 0.0, 6.0]))  # 5 m below the target: full thrust
    for k in range(10):
        cmd = ctrl.update(_state(t_s=0.01 * k), ref, 0.01)
    assert "thrust_max" in cmd.flags
    assert cmd.thrust == 60000
    chans = ctrl.internals()["channels"]
    assert all(chans[c]["frozen"] for c in "xyz")
    assert all(chans[c]["w_norm"] == 0.0 for c in "xyz")


def test_a_demand_to_fall_faster_than_min_thrust_allows_is_floored_and_flagged() -> None:
    ref = Reference(np.array([0.0, 0.0, 1.0]), acc_mps2=np.array([0.0, 0.0, -9.0]))
    cmd = _fl().update(_state(), ref, 0.01)
    assert "thrust_min" in cmd.flags
    assert cmd.thrust == VehicleModel().thrust_cmd(0.1)


def _hover_error(kind: str, mass_kg: float, seconds: float = 20.0) -> tuple[float, dict]:
    ctrl = make_controller(kind, {})
    plant = PointMass(mass_kg=mass_kg, pos_m=np.array([0.0, 0.0, 0.8]))
    ref = Reference(np.array([0.3, -0.2, 1.0]))
    for _ in range(int(seconds / 0.01)):
        cmd = ctrl.update(plant.state(), ref, 0.01)
        plant.step(cmd, 0.01)
    return float(np.linalg.norm(ref.pos_m - plant.pos_m)), ctrl.internals()


def test_chnn_removes_the_steady_height_error_fl_leaves_at_plus_25_percent_mass() -> None:
    # FL: ρ·P·e_z = g·(m_true/m_nom − 1) = 2.45 m/s² → e_z = 0.245 m
    err_fl, _ = _hover_error("fl", 0.040)
    err_chnn, internals = _hover_error("chnn", 0.040)
    assert err_fl == pytest.approx(0.245, abs=0.01)
    # the dead zone (|E| < 0.02 → no update) leaves at most E0/ρ_z = 0.02/2.5 = 8 mm
    assert err_chnn < 0.008
    # the z network has learned the missing 2.45 m/s² (as −f̂: the plant is weaker than modelled)
    assert internals["channels"]["z"]["f_hat"] == pytest.approx(-2.45, abs=0.1)


def test_chnn_tracks_a_target_under_a_constant_wind_bias() -> None:
    ctrl = make_controller("chnn", {})
    plant = PointMass(bias_mps2=np.array([-0.8, 0.5, 0.0]))
    ref = Reference(np.array([0.5, 0.5, 1.5]))
    for _ in range(3000):
        plant.step(ctrl.update(plant.state(), ref, 0.01), 0.01)
    err = ref.pos_m - plant.pos_m
    assert abs(err[0]) < 0.01 and abs(err[1]) < 0.01  # dead zone: E0/ρ = 0.02/2 = 1 cm
    # and with the dead zone off, the error goes to zero
    ctrl = make_controller("chnn", {"network": {"dead_zone": 0.0}})
    plant = PointMass(bias_mps2=np.array([-0.8, 0.5, 0.0]))
    for _ in range(3000):
        plant.step(ctrl.update(plant.state(), ref, 0.01), 0.01)
    assert np.linalg.norm(ref.pos_m - plant.pos_m) < 1e-3


@pytest.mark.parametrize("stage, limited", [("close-in", True), ("", True),
                                            ("back-off", False)])
def test_only_the_back_off_may_turn_the_down_ray_onto_the_wall(stage: str,
                                                                limited: bool) -> None:
    """6 cm from the wall at 1.4 m, a hard brake (−x): closing in or in free flight the
    nose-up stops at 0.6·atan(0.06/1.4) (the ranger's ray stays on the floor); backing off
    after the release the brake is the law's."""
    from controllers.stages import Stage
    ref = Reference(np.array([0.0, 0.0, 1.4]), acc_mps2=np.array([-3.0, 0.0, 0.0]),
                    stage=Stage(stage))
    s = VehicleState(0.0, np.array([0.0, 0.0, 1.4]), np.zeros(3), np.zeros(3),
                     front_range_m=0.06)
    cmd = _fl().update(s, ref, 0.01)
    bound = math.degrees(0.6 * math.atan2(0.06, 1.4))
    if limited:
        assert cmd.pitch_deg == pytest.approx(-bound, abs=1e-9)
        assert "no_nose_up" in cmd.flags
    else:
        assert cmd.pitch_deg == pytest.approx(-math.degrees(math.atan2(3.0, 9.81)), abs=1e-9)
        assert "no_nose_up" not in cmd.flags
