"""The firmware's tumble check during the wall phase (groundstation.flight.tumble_check):
flown with real cflib against the fake, in lockstep. What is asserted is the switching (the
fake's ``supervisor.tmblChckEn`` tick by tick, the events), not the perch's quality."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

from controllers.stages import Stage
from groundstation.errors import FlightError
from groundstation.flight.safety import SafetyEnvelope
from groundstation.flight.session import FlightOptions, FlightSession
from groundstation.flight.stabilisation import StabilisationMode
from groundstation.flight.state import Measured
from groundstation.flight.telemetry_out import FlightRecording
from groundstation.flight.tumble_check import EVENT, RESTORE_CLEAR_S, TumbleCheck, TumbleSwitch
from groundstation.link import preflight as preflight_module
from groundstation.link.firmware import TUMBLE_SWITCH_PARAM, read_firmware
from groundstation.mission import loader
from groundstation.mission.detection import Telemetry
from groundstation.recording.reader import FlightLog
from groundstation.sim import registry
from tests.flight.conftest import MISSIONS, fly_lockstep

_WALL = frozenset(s for s in Stage if s.on_wall)


class _Watch:
    """An on_tick hook: (mission time, reference stage, the fake's switch) after each tick,
    and ``act(session, t_s, ticks_on_the_wall)`` if given (the ticks so far whose stage was on
    the wall)."""

    def __init__(self, act=None):
        self.rows: list[tuple[float, Stage, int]] = []
        self.act = act
        self._wall_ticks = 0

    def __call__(self, session, t_s):
        out = session.last_out
        stage = out.reference.stage if out is not None else Stage.NONE
        self.rows.append((t_s, stage, int(session.vehicle.get_param(TUMBLE_SWITCH_PARAM))))
        if stage in _WALL:
            self._wall_ticks += 1
        if self.act is not None:
            self.act(session, t_s, self._wall_ticks)

    def after_the_wall(self):
        """The rows from the first tick off the wall after the last on it."""
        last = max(i for i, r in enumerate(self.rows) if r[1] in _WALL)
        return self.rows[last + 1:]


def _events(result):
    return [m.data["detail"] for m in FlightLog(result.log_path).messages("/mission/event")
            if m.data["event"] == EVENT]


def test_the_wall_phase_flies_with_the_check_off_and_the_release_restores_it(tmp_path):
    watch = _Watch()
    result, session = fly_lockstep(tmp_path, "perch_fixed.yaml", on_tick=watch)
    on_wall = [r for r in watch.rows if r[1] in _WALL]
    assert on_wall, "the flight never reached the wall phase"
    assert {r[2] for r in on_wall} == {0}  # from the first on-wall command, every tick
    before = [r for r in watch.rows if r[0] < on_wall[0][0]]
    assert before and {r[2] for r in before} == {1}
    after = watch.after_the_wall()
    assert after and not after[0][1].on_wall and {r[2] for r in after} == {1}
    assert [h[1] for h in session.tumble_check.history] == [TumbleSwitch.OFF,
                                                           TumbleSwitch.RESTORED]
    assert _events(result) == ["off for the wall phase (the host's tumble rule governs)",
                               "restored (left the wall)"]
    logs = [m.data["message"] for m in FlightLog(result.log_path).messages("/log")]
    assert "tumble check: off for the wall phase (the host's tumble rule governs)" in logs
    param = session.vehicle.params.toc.params[session.vehicle._param_index[TUMBLE_SWITCH_PARAM]]
    assert param.stored is None  # never a persistent store


def _estop_after(ticks):
    def act(session, _t_s, wall_ticks):
        if wall_ticks == ticks and not session.estopped:
            session.estop("test: on the wall", "test")
    return act


def test_an_estop_on_the_wall_sends_the_stop_first_then_restores_the_check(tmp_path):
    watch = _Watch(_estop_after(50))
    result, session = fly_lockstep(tmp_path, "perch_fixed.yaml", on_tick=watch)
    assert result.estop and watch.rows[-1][2] == 0  # the last tick flew with the check off
    assert int(session.vehicle.get_param(TUMBLE_SWITCH_PARAM)) == 1
    assert _events(result)[-1] == "restored (after the emergency stop)"
    log = FlightLog(result.log_path)
    [stop] = list(log.messages("/safety/estop"))
    restored = [m for m in log.messages("/mission/event")
                if m.data["event"] == EVENT and m.data["detail"].startswith("restored")]
    assert stop.log_time_ns < restored[-1].log_time_ns  # the stop went out first


def test_a_link_dead_on_the_wall_leaves_the_restore_to_the_next_preflight(tmp_path):
    """A blackout on the wall, then the operator's e-stop: nothing reaches the Crazyflie any
    more, so the check stays 0 there; the next connection's preflight finds it and sets 1."""
    vid = f"tumble{os.getpid()}x{id(tmp_path):x}"

    def act(session, _t_s, wall_ticks):
        if wall_ticks == 30:
            session.vehicle.blackout(1000.0)
        elif wall_ticks == 50 and not session.estopped:  # blind by now: the hold goes on
            session.estop("test: the link is dead", "test")

    watch = _Watch(act)
    result, first = fly_lockstep(tmp_path / "1", "perch_fixed.yaml", on_tick=watch,
                                 vehicle_id=vid)
    vehicle = first.vehicle
    try:
        assert result.estop
        assert int(vehicle.get_param(TUMBLE_SWITCH_PARAM)) == 0
        assert _events(result)[-1] == ("restore failed: after the emergency stop: no link; "
                                       "the next connection's preflight restores it")
        vehicle.faults.blackout_until_s = -1.0  # the link is back; the drone is as it was
        second = FlightSession(loader.load(MISSIONS / "perch_fixed.yaml"), FlightOptions(
            speed="max", seed=0, vehicle_id=vid, log_dir=str(tmp_path / "2")))
        second.run()  # the restore comes first, in its preflight, whatever the flight does
        assert int(vehicle.get_param(TUMBLE_SWITCH_PARAM)) == 1
        assert second.tumble_check.history[0][1] is TumbleSwitch.RESTORED_AT_PREFLIGHT
    finally:
        registry.remove(first.uri)


def test_a_firmware_without_the_switch_switches_nothing(tmp_path, monkeypatch):
    """The fake has the param; the preflight is told it has not (an older firmware, as in
    tests/link/test_firmware.py): nothing is written, and one event says why."""
    real = preflight_module.read_firmware
    monkeypatch.setattr(preflight_module, "read_firmware",
                        lambda cf: dataclasses.replace(real(cf), tumble_switch=False))
    watch = _Watch()
    result, session = fly_lockstep(tmp_path, "perch_fixed.yaml", on_tick=watch)
    assert any(r[1] == Stage.CONTACT_PITCH for r in watch.rows), "never reached the wall"
    assert {r[2] for r in watch.rows} == {1}
    assert any("warning: no supervisor.tmblChckEn" in line for line in session.preflight_lines)
    assert [h[1] for h in session.tumble_check.history] == [TumbleSwitch.NOT_SWITCHED]
    assert _events(result) == ["not switched (the firmware has no supervisor.tmblChckEn: the "
                               "perch relies on staying under its 60°)"]


# -- the switch's rules on a real link, tick by tick --------------------------------------




@pytest.fixture
def switch(lockstep_link):
    """A TumbleCheck on a real cflib link to a lockstep fake, its preflight done; the log
    lines it said; the fake."""
    link, vehicle = lockstep_link
    lines: list[tuple[str, str]] = []
    recording = FlightRecording("chnn")
    stab = StabilisationMode(link, SafetyEnvelope(), recording, lambda *a: None,
                             lambda: "perch", lambda: True)
    check = TumbleCheck(link, recording, lambda level, text: lines.append((level, text)), stab,
                        lambda: 0.0, lambda: None)
    check.preflight(read_firmware(link.cf))
    return check, lines, vehicle


def _at(acc_z_g, pitch_rad=0.0):
    tel = Telemetry(0.0, np.zeros(3), np.zeros(3), np.array([0.0, pitch_rad, 0.0]), None,
                    (0.0, 0.0, acc_z_g), 4.0)
    return Measured(tel, np.zeros(3), np.zeros(3), tel.rpy_rad, np.zeros(3), True, True)


def _value(vehicle):
    return int(vehicle.get_param(TUMBLE_SWITCH_PARAM))


def test_the_restore_waits_until_the_accelerometer_clears_the_firmware_rule(switch):
    """Off the wall while acc.z still reads under 0.6 g (pressed, pitched): no restore, which
    would trip the firmware's running timer; once it reads over for RESTORE_CLEAR_S, at once."""
    check, _lines, vehicle = switch
    check.update(True, _at(0.54, 1.0), True, 0.0)
    assert _value(vehicle) == 0 and check.owed
    t = 0.0
    for _ in range(50):
        t += 0.01
        check.update(False, _at(0.45, 1.1), True, t)
    assert _value(vehicle) == 0 and check.owed
    t0 = t
    while check.owed and t < t0 + 1.0:
        t += 0.01
        check.update(False, _at(1.0), True, t)
    assert _value(vehicle) == 1 and not check.owed
    assert RESTORE_CLEAR_S - 1e-9 <= t - t0 - 0.01 < RESTORE_CLEAR_S + 0.02


def test_no_write_without_a_fresh_state(switch):
    """Blind (link loss) on the first wall tick: the firmware's check stays on and one warning
    says so; blind off the wall: the restore waits for the state to come back."""
    check, lines, vehicle = switch
    check.update(True, _at(0.54, 1.0), False, 0.0)
    assert _value(vehicle) == 1 and not check.owed
    assert lines[-1][0] == "warning" and "stays on" in lines[-1][1]
    check.update(False, _at(1.0), True, 0.1)
    check.update(True, _at(0.54, 1.0), True, 0.2)
    assert _value(vehicle) == 0
    for k in range(20):
        check.update(False, _at(1.0), False, 0.3 + 0.01 * k)
    assert _value(vehicle) == 0 and check.owed
    check.update(False, _at(1.0), True, 0.6)
    assert _value(vehicle) == 1 and not check.owed


def test_an_unconfirmed_restore_is_retried_then_left_to_the_end(switch, monkeypatch):
    check, lines, vehicle = switch
    check.update(True, _at(0.54, 1.0), True, 0.0)
    monkeypatch.setattr(check._link, "set_params_sync", lambda values, timeout_s: False)
    for k in range(500):  # 5 s off the wall, level: one attempt a second, three in all
        check.update(False, _at(1.0), True, 0.01 * (k + 1))
    failed = [text for level, text in lines if "restore failed" in text]
    assert len(failed) == 3 and failed[-1].endswith("tried again at the end")
    assert check.owed and _value(vehicle) == 0
    monkeypatch.undo()
    monkeypatch.setattr(check, "_link_ok", lambda: True)  # no telemetry store here: say fresh
    check.restore_now("the flight's end")
    assert _value(vehicle) == 1 and not check.owed


def test_a_preflight_that_cannot_restore_the_check_refuses_the_flight(switch, monkeypatch):
    check, lines, vehicle = switch
    vehicle.set_param(TUMBLE_SWITCH_PARAM, 0)
    info = read_firmware(check._link.cf)
    monkeypatch.setattr(check._link, "set_params_sync", lambda values, timeout_s: False)
    check._link.cf.param.values["supervisor"]["tmblChckEn"] = "0"  # cflib's copy, as at connect
    with pytest.raises(FlightError, match="tumble check is off"):
        check.preflight(info)
    monkeypatch.undo()
    check.preflight(info)
    assert _value(vehicle) == 1 and "restored at preflight" in lines[-1][1]


def test_an_abort_on_the_wall_restores_the_check_on_the_way_down(tmp_path):
    """The operator's abort lands from the wall through wall-leave and wall-settle: the
    restore goes out on the descent's first tick, in flight, not at the end."""
    def act(session, _t_s, wall_ticks):
        if wall_ticks == 30 and not session.commands.abort_requested:
            session.abort()

    watch = _Watch(act)
    result, session = fly_lockstep(tmp_path, "perch_fixed.yaml", on_tick=watch)
    assert session.commands.abort_requested and not result.estop
    after = watch.after_the_wall()
    assert after and {r[2] for r in after} == {1}
    assert _events(result) == ["off for the wall phase (the host's tumble rule governs)",
                               "restored (left the wall)"]
