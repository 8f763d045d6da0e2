"""Flight through the real cflib stack: RPYT, MotionCommander, the high-level commander."""

from __future__ import annotations

import time

import pytest
from cflib.positioning.motion_commander import MotionCommander

import groundstation.sim as gsim
from groundstation.sim import registry
from groundstation.sim.firmware import supervisor as sv
from tests.conftest import connected, fly_up_rpyt, unique_uri


def test_hover_thrust_holds_altitude_within_5cm_for_5s(lockstep):
    """The profile's hover thrust through RPYT, after the unlock, holds the height it has."""
    scf, v = lockstep
    fly_up_rpyt(scf, v, 1.0)
    hover = v.profile.hover_thrust_cmd
    z0 = v.truth().z_m
    heights = []
    for _ in range(500):
        scf.cf.commander.send_setpoint(0, 0, 0, hover)
        v.advance(0.01)
        heights.append(v.truth().z_m)
    assert max(abs(z - z0) for z in heights) < 0.05, (min(heights), max(heights), z0)


def test_thrust_is_locked_until_a_zero_thrust_setpoint():
    uri = unique_uri("speed=lockstep")
    with connected(uri) as scf:
        v = gsim.get_vehicle(uri)
        for _ in range(100):
            scf.cf.commander.send_setpoint(0, 0, 0, 50000)
            v.advance(0.01)
        assert v.motor_cmd == [0, 0, 0, 0]
        assert v.truth().on_floor
        scf.cf.commander.send_setpoint(0, 0, 0, 0)
        for _ in range(100):
            scf.cf.commander.send_setpoint(0, 0, 0, 50000)
            v.advance(0.01)
        assert v.truth().z_m > 0.2
    registry.remove(uri)


def test_positive_pitch_command_accelerates_toward_plus_x(lockstep):
    """cflib pitch > 0 = nose down = thrust toward +x (docs/frames.md); logs show legacy pitch."""
    scf, v = lockstep
    fly_up_rpyt(scf, v, 1.0)
    x0 = v.truth().x_m
    for _ in range(50):
        scf.cf.commander.send_setpoint(0, 10, 0, v.profile.hover_thrust_cmd + 1500)
        v.advance(0.01)
    truth = v.truth()
    assert truth.vx_mps > 0.5 and truth.x_m > x0 + 0.1
    assert truth.pitch_rad > 0.1  # right-handed: nose down
    assert v.est.pitch > 0.1
    log_pitch = v.log.toc.vars[v.log.toc.by_name["stateEstimate.pitch"]].read()
    assert log_pitch < -5.0  # firmware legacy sign: nose down is negative


def test_positive_roll_command_moves_toward_minus_y(lockstep):
    scf, v = lockstep
    fly_up_rpyt(scf, v, 1.0)
    for _ in range(50):
        scf.cf.commander.send_setpoint(10, 0, 0, v.profile.hover_thrust_cmd + 1500)
        v.advance(0.01)
    assert v.truth().vy_mps < -0.5


def test_positive_yawrate_turns_clockwise(lockstep):
    scf, v = lockstep
    fly_up_rpyt(scf, v, 1.0)
    for _ in range(100):
        scf.cf.commander.send_setpoint(0, 0, 45, v.profile.hover_thrust_cmd)
        v.advance(0.01)
    assert v.truth().wz_radps < -0.3


def test_motion_commander_takes_off_moves_and_lands():
    """Up and down at 0.5 m/s: MotionCommander's default 0.2 m/s costs 3 s more of the wall
    clock, and either way the drone's velocity loop needs the 1.5 s after the climb."""
    uri = unique_uri("seed=4")  # real time: MotionCommander times moves by the wall clock
    with connected(uri) as scf:
        v = gsim.get_vehicle(uri)
        mc = MotionCommander(scf, default_height=0.5)
        mc.take_off(velocity=0.5)  # what `with MotionCommander(...)` does, at 0.5 m/s
        try:
            time.sleep(1.5)  # the velocity loop's integrator lifts a 33 g drone off a 27 g base
            assert v.truth().z_m == pytest.approx(0.5, abs=0.1)
            x0 = v.truth().x_m
            mc.forward(0.5, velocity=0.5)
            assert v.truth().x_m - x0 == pytest.approx(0.5, abs=0.15)
            assert v.truth().z_m == pytest.approx(0.5, abs=0.1)
        finally:
            mc.land(velocity=0.5)  # as on leaving the `with`: descend, STOP, notify-stop
        # the drone drops the last centimetres
        time.sleep(0.5)
        truth = v.truth()
        assert truth.on_floor and truth.z_m < 0.05
        assert v.supervisor.state != sv.SupervisorState.LOCKED
    registry.remove(uri)


def test_high_level_commander_takeoff_go_to_and_land(lockstep):
    scf, v = lockstep
    hl = scf.cf.high_level_commander
    hl.takeoff(1.0, 2.0)
    v.advance(3.0)
    # the firmware's 36000 thrust base fits a 27 g drone: a 33 g one lags, then overshoots
    assert v.truth().z_m == pytest.approx(1.0, abs=0.1)
    assert v.supervisor_bits() & 0x0110 == 0x0110  # flying, HL active
    hl.go_to(0.6, -0.3, 1.2, 0.0, 2.5)
    v.advance(4.0)
    est, truth = v.est, v.truth()
    # the onboard controller reaches the goal in its own estimate; the truth differs by the
    # flow deck's drift (about 2 counts of noise per frame, several cm over a few seconds)
    assert (est.x, est.y) == pytest.approx((0.6, -0.3), abs=0.06)
    assert est.z == pytest.approx(1.2, abs=0.1)  # the z integrator's overshoot
    assert (truth.x_m, truth.y_m, truth.z_m) == pytest.approx((0.6, -0.3, 1.2), abs=0.2)
    hl.land(0.0, 2.5)
    v.advance(5.0)
    assert v.truth().on_floor
    assert v.motor_cmd == [0, 0, 0, 0]
    assert v.supervisor.state in (sv.SupervisorState.LANDED, sv.SupervisorState.READY_TO_FLY)


def test_takeoff_is_refused_while_the_planner_is_flying(lockstep):
    scf, v = lockstep
    scf.cf.high_level_commander.takeoff(0.5, 1.0)
    v.advance(1.5)
    assert v.planner.takeoff((0, 0, 0), 0, 2.0, 0, 1.0, v.now_s) == 1


def test_position_setpoints_fly_the_onboard_position_controller(lockstep):
    scf, v = lockstep
    for _ in range(600):
        scf.cf.commander.send_position_setpoint(0.3, 0.2, 0.8, 0)
        v.advance(0.01)
    est, truth = v.est, v.truth()
    assert (est.x, est.y) == pytest.approx((0.3, 0.2), abs=0.06)
    assert est.z == pytest.approx(0.8, abs=0.1)
    assert (truth.x_m, truth.y_m, truth.z_m) == pytest.approx((0.3, 0.2, 0.8), abs=0.2)


def test_rate_mode_turns_the_roll_command_into_a_roll_rate(lockstep):
    from tests.conftest import set_param_sync

    scf, v = lockstep
    fly_up_rpyt(scf, v, 1.0)
    set_param_sync(scf, "flightmode.stabModeRoll", 0)
    for _ in range(20):  # 20 deg/s for 0.2 s
        scf.cf.commander.send_setpoint(20, 0, 0, v.profile.hover_thrust_cmd)
        v.advance(0.01)
    assert v.truth().wx_radps == pytest.approx(0.349, abs=0.08)


def test_hover_setpoints_hold_height_and_move_in_the_body_frame(lockstep):
    scf, v = lockstep
    for _ in range(300):
        scf.cf.commander.send_hover_setpoint(0.0, 0.0, 0.0, 0.6)
        v.advance(0.01)
    x0 = v.est.x
    for _ in range(150):
        scf.cf.commander.send_hover_setpoint(0.3, 0.0, 0.0, 0.6)
        v.advance(0.01)
    assert v.est.vx == pytest.approx(0.3, abs=0.1)
    assert v.est.x > x0 + 0.25
    assert v.est.z == pytest.approx(0.6, abs=0.1)
