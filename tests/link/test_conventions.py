"""The boundary conversions, checked against the fake Crazyflie's own ground truth."""

from __future__ import annotations

import pytest
from cflib.crazyflie.log import LogConfig

from groundstation.link.conventions import rpy_from_firmware_deg
from tests.conftest import fly_up_rpyt


def test_logged_attitude_converts_to_the_right_handed_truth(lockstep):
    scf, v = lockstep
    latest: dict = {}
    lc = LogConfig("att", 10)
    for name in ("stateEstimate.roll", "stateEstimate.pitch", "stateEstimate.yaw"):
        lc.add_variable(name)
    lc.data_received_cb.add_callback(lambda ts, d, c: latest.update(d))
    scf.cf.log.add_config(lc)
    lc.start()
    fly_up_rpyt(scf, v, 1.0)
    for _ in range(40):  # nose down and right side down: cflib pitch +8, roll +5
        scf.cf.commander.send_setpoint(5, 8, 0, v.profile.hover_thrust_cmd + 2000)
        v.advance(0.01)
    roll, pitch, _ = rpy_from_firmware_deg(
        latest["stateEstimate.roll"], latest["stateEstimate.pitch"], latest["stateEstimate.yaw"]
    )
    truth = v.truth()
    assert pitch == pytest.approx(truth.pitch_rad, abs=0.03) and pitch > 0.1
    assert roll == pytest.approx(truth.roll_rad, abs=0.03) and roll > 0.05
