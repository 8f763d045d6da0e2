"""The paper's attitude laws flying the fake as its onboard controller (stabilizer.controller=7)."""

from __future__ import annotations

import pytest

from groundstation.sim import inner_loop as il
from tests.conftest import fly_up_rpyt, set_param_sync


def test_selecting_controller_7_hands_the_motors_to_the_paper_laws(lockstep):
    scf, v = lockstep
    set_param_sync(scf, "stabilizer.controller", 7)
    assert v.onboard is not None and v._mot[il.MOT_DIRECT] == 1.0
    set_param_sync(scf, "stabilizer.controller", 1)
    assert v.onboard is None and v._mot[il.MOT_DIRECT] == 0.0


def test_the_paper_laws_hover_and_track_a_pitch_command(lockstep):
    scf, v = lockstep
    set_param_sync(scf, "stabilizer.controller", 7)
    fly_up_rpyt(scf, v, 1.0)
    assert v.truth().z_m == pytest.approx(1.0, abs=0.05)
    assert abs(v.truth().roll_rad) < 0.05 and abs(v.truth().pitch_rad) < 0.05
    for _ in range(60):
        scf.cf.commander.send_setpoint(0, 10, 0, v.profile.hover_thrust_cmd + 1500)
        v.advance(0.01)
    truth = v.truth()
    assert truth.pitch_rad == pytest.approx(0.1745, abs=0.05)
    assert truth.vx_mps > 0.5


def test_emergency_stop_still_cuts_the_motors_under_the_paper_laws(lockstep):
    scf, v = lockstep
    set_param_sync(scf, "stabilizer.controller", 7)
    fly_up_rpyt(scf, v, 0.5)
    scf.cf.supervisor.send_emergency_stop()
    v.advance(0.01)
    assert v.motor_cmd == [0, 0, 0, 0] and v._force_req == (0.0, 0.0, 0.0, 0.0)
