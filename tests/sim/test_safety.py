"""Setpoint watchdog, emergency stop and its watchdog, tumble check, locking."""

from __future__ import annotations

from groundstation.sim.firmware import supervisor as sv
from tests.conftest import fly_up_rpyt, set_param_sync


def test_silence_levels_out_after_half_a_second_then_locks_after_two(lockstep):
    scf, v = lockstep
    fly_up_rpyt(scf, v, 1.0)
    for _ in range(30):  # tilted when the setpoints stop
        scf.cf.commander.send_setpoint(8, 0, 0, v.profile.hover_thrust_cmd)
        v.advance(0.01)
    assert abs(v.truth().roll_rad) > 0.1
    v.advance(0.45)
    assert v.supervisor.state == sv.SupervisorState.FLYING
    v.advance(0.1)
    assert v.supervisor.state == sv.SupervisorState.WARNING_LEVEL_OUT
    v.advance(0.4)
    assert abs(v.truth().roll_rad) < 0.03  # levelled
    assert any(v.motor_cmd)
    v.advance(1.1)  # 2.05 s after the last setpoint
    assert v.supervisor.state == sv.SupervisorState.LOCKED
    assert v.motor_cmd == [0, 0, 0, 0]
    assert v.supervisor_bits() & sv.BIT_LOCKED
    assert scf.cf.supervisor.is_locked


def test_locked_vehicle_ignores_setpoints_until_reboot(lockstep):
    scf, v = lockstep
    scf.cf.supervisor.send_emergency_stop()
    for _ in range(50):
        scf.cf.commander.send_setpoint(0, 0, 0, 0)
        scf.cf.commander.send_setpoint(0, 0, 0, 50000)
        v.advance(0.01)
    assert v.motor_cmd == [0, 0, 0, 0] and v.truth().on_floor
    set_param_sync(scf, "sim.reboot", 1)
    v.advance(0.05)
    assert v.supervisor.state == sv.SupervisorState.READY_TO_FLY
    scf.cf.commander.send_setpoint(0, 0, 0, 0)
    for _ in range(100):
        scf.cf.commander.send_setpoint(0, 0, 0, 50000)
        v.advance(0.01)
    assert v.truth().z_m > 0.2


def test_the_controller_log_variables_read_the_controller_after_a_reboot(lockstep):
    scf, v = lockstep
    toc = v.log.toc
    read = {n: toc.vars[toc.by_name[n]].read for n in ("controller.roll", "pid_rate.roll_outI")}
    old = v.controller
    set_param_sync(scf, "sim.reboot", 1)
    v.advance(0.05)
    assert v.controller is not old  # a reboot builds the firmware's controller afresh
    old.roll_des = 12.5  # only the discarded controller says so
    assert read["controller.roll"]() == v.controller.roll_des != 12.5
    assert read["pid_rate.roll_outI"]() == v.controller.rate_integral_out(3)  # PID_ROLL_RATE


def test_emergency_stop_cuts_the_motors_at_the_next_physics_step(lockstep):
    scf, v = lockstep
    fly_up_rpyt(scf, v, 1.0)
    assert any(v.physics.f)
    scf.cf.supervisor.send_emergency_stop()
    requested_before_step = v._force_req
    v.advance(0.001)
    assert requested_before_step == (0.0, 0.0, 0.0, 0.0)
    assert v.motor_cmd == [0, 0, 0, 0]
    assert v.supervisor.state == sv.SupervisorState.LOCKED
    assert v.supervisor_bits() & 0x00FF == sv.BIT_LOCKED | sv.BIT_AUTO_ARM
    v.advance(2.0)
    assert v.truth().on_floor


def test_stabilizer_stop_param_is_an_emergency_stop(lockstep):
    scf, v = lockstep
    fly_up_rpyt(scf, v, 0.5)
    set_param_sync(scf, "stabilizer.stop", 1)
    v.advance(0.05)
    assert v.supervisor.state == sv.SupervisorState.LOCKED and v.motor_cmd == [0, 0, 0, 0]


def test_emergency_stop_watchdog_locks_when_not_fed(lockstep):
    scf, v = lockstep
    fly_up_rpyt(scf, v, 0.5)
    for _ in range(150):  # fed every 10 ms for 1.5 s: fine
        scf.cf.supervisor.send_emergency_stop_watchdog()
        scf.cf.commander.send_setpoint(0, 0, 0, v.profile.hover_thrust_cmd)
        v.advance(0.01)
    assert v.supervisor.state == sv.SupervisorState.FLYING
    for _ in range(90):
        scf.cf.commander.send_setpoint(0, 0, 0, v.profile.hover_thrust_cmd)
        v.advance(0.01)
    assert v.supervisor.state == sv.SupervisorState.FLYING
    for _ in range(30):
        scf.cf.commander.send_setpoint(0, 0, 0, v.profile.hover_thrust_cmd)
        v.advance(0.01)
    assert v.supervisor.state == sv.SupervisorState.LOCKED
    assert "watchdog" in v.supervisor.lock_reason


def test_legacy_localization_emergency_stop_also_locks(lockstep):
    _scf, v = lockstep
    v.host_packet(0x61, b"\x03")
    assert v.supervisor.state == sv.SupervisorState.LOCKED


def test_tumble_rule_trips_after_one_second_below_half_g():
    """acc.z < 0.5 g for 1 s (not in free fall) means tumbled: crashed, motors stop."""
    sup = sv.Supervisor()
    sup.update(0, 0, 40000, 1.0, 1.0)
    assert sup.state == sv.SupervisorState.FLYING
    for t in range(10, 1000, 10):
        sup.update(t, 0, 40000, 0.45, 1.0)
    assert sup.state == sv.SupervisorState.FLYING and not sup.tumbled
    sup.update(1020, 0, 40000, 0.45, 1.0)
    assert sup.state == sv.SupervisorState.CRASHED and sup.tumbled and not sup.motors_allowed
    assert sup.bitfield(False, True, False) & (sv.BIT_CRASHED | sv.BIT_TUMBLED)


def test_free_fall_and_free_flight_tilt_do_not_trip_the_tumble_rule():
    sup = sv.Supervisor()
    for t in range(0, 3000, 10):
        sup.update(t, 0, 40000, 0.02, 0.05)  # free fall: everything near 0 g
    assert sup.state == sv.SupervisorState.FLYING


def test_upside_down_trips_after_100ms():
    sup = sv.Supervisor()
    for t in range(0, 130, 10):
        sup.update(t, 0, 40000, -0.5, 1.0)
    assert sup.state == sv.SupervisorState.CRASHED


def test_crash_recovery_needs_an_upright_vehicle(lockstep):
    scf, v = lockstep
    v.supervisor.state = sv.SupervisorState.CRASHED
    v.supervisor.tumbled = True
    assert not v.supervisor.crash_recovery()
    v.supervisor.tumbled = False
    scf.cf.supervisor.send_crash_recovery_request()
    v.advance(0.02)
    assert v.supervisor.state == sv.SupervisorState.READY_TO_FLY


def test_flying_bitfield_and_landed_after_motors_stop(lockstep):
    scf, v = lockstep
    fly_up_rpyt(scf, v, 0.3)
    assert v.supervisor_bits() & 0x001E == 0x001E  # armed, auto-arm, can fly, flying
    for _ in range(50):
        scf.cf.commander.send_stop_setpoint()
        v.advance(0.01)
    scf.cf.commander.send_notify_setpoint_stop()
    v.advance(2.5)
    assert v.supervisor.state == sv.SupervisorState.LANDED
    v.advance(3.5)
    assert v.supervisor.state == sv.SupervisorState.READY_TO_FLY
