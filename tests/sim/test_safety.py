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


def _perch_at(pitch_rad: float, check_on: bool, seconds: float):
    """The paper drone placed 5 mm off a rubber wall at ``pitch_rad`` and pressed on it with
    full RPYT thrust for ``seconds`` (the perch of tests/sim/test_wall.py), with the tumble
    switch ``supervisor.tmblChckEn`` written first; returns the connection and the vehicle,
    still pressed on the wall."""
    import math

    from groundstation.sim import registry
    from tests.conftest import connected, unique_uri

    wall_x = 1.05
    uri = unique_uri(f"speed=lockstep&seed=3&profile=paper&wall_x={wall_x}&friction=rubber")
    scf_cm = connected(uri)
    scf = scf_cm.__enter__()
    v = registry.vehicle_for_uri(uri)
    set_param_sync(scf, "supervisor.tmblChckEn", 1 if check_on else 0)
    scf.cf.commander.send_setpoint(0, 0, 0, 0)
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    reach = max(c * p.x_m + s * p.z_m for p in v.profile.contact_points)
    v.place(wall_x - reach - 0.005, 0.5, 1.5, pitch_rad=pitch_rad, motor_thrust_n=0.1)

    def press(duration_s: float) -> None:
        for _ in range(int(duration_s * 100)):
            scf.cf.commander.send_setpoint(0, math.degrees(pitch_rad), 0, 60000)
            v.advance(0.01)

    press(seconds)

    def close() -> None:
        scf_cm.__exit__(None, None, None)
        registry.remove(uri)

    return scf, v, press, close


def test_a_perch_beyond_60_degrees_trips_with_the_check_on_and_not_with_it_off():
    """acc.z = cos(1.15 rad) = 0.41 g < 0.5 g on the wall: the check on, the supervisor calls
    it tumbled after 1 s and stops the motors; the switch at 0 masks it (the rule's verdict is
    there, the supervisor neither acts on it nor reports it) and the vehicle stays perched."""
    _scf, v, _press, close = _perch_at(1.15, check_on=True, seconds=2.5)
    assert v.supervisor.state == sv.SupervisorState.CRASHED and v.motor_cmd == [0, 0, 0, 0]
    close()
    _scf, v, _press, close = _perch_at(1.15, check_on=False, seconds=2.5)
    try:
        assert v.acc_g[2] < 0.5 and v.supervisor.tumble_condition
        assert v.supervisor.state == sv.SupervisorState.FLYING and any(v.motor_cmd)
        assert not v.supervisor.tumbled
        assert not v.supervisor_bits() & (sv.BIT_TUMBLED | sv.BIT_CRASHED)
        assert v.truth().wall_contact
    finally:
        close()


def test_the_tilt_timer_runs_while_masked_so_a_restore_on_the_wall_cuts_at_once():
    """Why the flight restores the check only once the accelerometer reads over 0.5 g: the
    firmware's timer counts while the check is masked, and the first supervisor sample after
    the switch goes back to 1 finds it long past 1 s."""
    scf, v, press, close = _perch_at(1.15, check_on=False, seconds=2.0)
    try:
        assert v.supervisor.state == sv.SupervisorState.FLYING
        set_param_sync(scf, "supervisor.tmblChckEn", 1)
        press(0.05)  # a supervisor period or so, far less than the rule's 1 s
        assert v.supervisor.state == sv.SupervisorState.CRASHED
    finally:
        close()


def test_the_switch_masks_upside_down_too_and_crash_recovery_then_succeeds():
    sup = sv.Supervisor()
    sup.tumble_check_enabled = False
    sup.update(0, 0, 40000, 1.0, 1.0)
    for t in range(10, 500, 10):
        sup.update(t, 0, 40000, -0.9, 1.0)
    assert sup.state == sv.SupervisorState.FLYING and sup.tumble_condition and not sup.tumbled
    sup.state = sv.SupervisorState.CRASHED  # crashed before the switch went to 0
    assert sup.crash_recovery()  # "with tmblChckEn = 0 it is never tumbled"


def test_upside_down_shares_the_tilt_timer():
    """The firmware has one timer from the first sample under 0.5 g: 60 ms tilted, then
    60 ms upside down is 120 ms > 100 ms, a tumble."""
    sup = sv.Supervisor()
    sup.update(0, 0, 40000, 1.0, 1.0)
    for t in range(10, 70, 10):
        sup.update(t, 0, 40000, 0.3, 1.0)
    for t in range(70, 140, 10):
        sup.update(t, 0, 40000, -0.5, 1.0)
    assert sup.state == sv.SupervisorState.CRASHED
