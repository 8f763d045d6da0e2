"""The firmware-style PID baseline: same signs, same limits, and it holds a hover."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import Reference, VehicleModel, VehicleState, make_controller
from controllers.pid import PidController
from tests.controllers.plant import PointMass


def _state(pos: tuple[float, float, float] = (0.0, 0.0, 1.0), t_s: float = 0.0) -> VehicleState:
    return VehicleState(t_s, np.array(pos), np.zeros(3), np.zeros(3))


def test_hover_base_comes_from_the_nominal_mass_not_36000() -> None:
    ctrl = PidController({}, VehicleModel())
    cmd = ctrl.update(_state(), Reference(np.array([0.0, 0.0, 1.0])), 0.01)
    assert cmd.thrust == 42860  # 32 g through the compensated map
    assert PidController({}, VehicleModel(mass_kg=0.027)).thrust_base_cmd == pytest.approx(
        36163, abs=1)  # the firmware's 36000 is the 27 g vehicle


def test_first_tick_of_an_x_error_is_kp_product_in_degrees() -> None:
    # 0.1 m ahead: v_sp = 2·0.1 = 0.2 m/s; pitch = 25·0.2 + 1·0.2·0.01 = 5.002° (nose down)
    ctrl = PidController({"limits": {"max_tilt_rate_dps": 0}}, VehicleModel())
    cmd = ctrl.update(_state(), Reference(np.array([0.1, 0.0, 1.0])), 0.01)
    assert cmd.pitch_deg == pytest.approx(5.002, abs=1e-9)
    assert cmd.roll_deg == pytest.approx(0.0, abs=1e-12)


def test_a_target_toward_minus_y_gives_positive_roll_as_in_fl() -> None:
    cfg = {"limits": {"max_tilt_rate_dps": 0}}
    ref = Reference(np.array([0.0, -0.1, 1.0]))
    pid = make_controller("pid", cfg).update(_state(), ref, 0.01)
    fl = make_controller("fl", cfg).update(_state(), ref, 0.01)
    assert pid.roll_deg > 0.0 and fl.roll_deg > 0.0


def test_pid_uses_the_same_tilt_limit_and_thrust_cap_as_fl() -> None:
    cfg = {"limits": {"max_tilt_rate_dps": 0}}
    ref = Reference(np.array([5.0, 5.0, 6.0]))
    for kind in ("pid", "fl", "chnn"):
        cmd = make_controller(kind, cfg).update(_state(), ref, 0.01)
        tilt = math.degrees(math.acos(math.cos(math.radians(cmd.roll_deg))
                                      * math.cos(math.radians(cmd.pitch_deg))))
        assert tilt == pytest.approx(25.0, abs=1e-9), kind
        assert cmd.thrust == 60000, kind
        assert {"tilt_limited", "thrust_max"} <= cmd.flags, kind


def test_integrators_hold_while_the_output_saturates() -> None:
    ctrl = PidController({}, VehicleModel())
    ref = Reference(np.array([3.0, 0.0, 1.0]))
    for k in range(200):
        ctrl.update(_state(t_s=0.01 * k), ref, 0.01)
    assert ctrl.vel_x.integ == 0.0  # tilt-limited throughout
    assert ctrl.internals()["channels"]["x"]["frozen"]


def test_pid_holds_a_double_integrator_hover_with_25_percent_more_mass() -> None:
    ctrl = make_controller("pid", {})
    plant = PointMass(mass_kg=0.040, pos_m=np.array([0.0, 0.0, 0.8]))
    ref = Reference(np.array([0.2, -0.1, 1.0]))
    for _ in range(3000):
        plant.step(ctrl.update(plant.state(), ref, 0.01), 0.01)
    assert np.linalg.norm(ref.pos_m - plant.pos_m) < 0.01
    assert np.linalg.norm(plant.vel_mps) < 0.01


def test_pid_perch_ramps_pitch_and_keeps_the_thrust_in_the_friction_window() -> None:
    ctrl = make_controller("pid", {"perch": {"mu": 0.5}})
    ref = Reference(np.array([1.0, 0.5, 1.5]), phase="perch", theta_d_rad=1.0)
    pitches = []
    for k in range(60):
        state = VehicleState(0.01 * k, np.array([1.0, 0.5, 1.8]), np.zeros(3),
                             np.array([0.0, 1.0, 0.0]), contact=True)
        cmd = ctrl.update(state, ref, 0.01)
        pitches.append(cmd.pitch_deg)
    assert pitches[-1] == pytest.approx(math.degrees(1.0))
    assert "perch_window" in cmd.flags
    t_min = 0.032 * 9.81 / (math.cos(1.0) + 0.5 * math.sin(1.0))
    assert VehicleModel().u1_from_cmd(cmd.thrust) >= 1.05 * t_min - 1e-5
