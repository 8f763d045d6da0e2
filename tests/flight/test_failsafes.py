"""Faults injected through the fake (lockstep, deterministic) and what the flight does."""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controllers.stages import Phase
from groundstation.flight.state import STATE_VARIABLES
from groundstation.recording.reader import FlightLog
from tests.flight.conftest import fly_lockstep


class At:
    """An on_tick hook that runs ``action(session, t)`` once, when ``when(session, t)``."""

    def __init__(self, when, action):
        self.when, self.action, self.t_s = when, action, None

    def __call__(self, session, t_s):
        if self.t_s is None and self.when(session, t_s):
            self.t_s = t_s
            self.action(session, t_s)


def _in_step(kind):
    return lambda s, t: s.executor.step is not None and s.executor.step.kind == kind


def test_a_1s_blackout_during_the_approach_triggers_the_link_loss_policy_within_150ms(tmp_path):
    hook = At(lambda s, t: _in_step("approach")(s, t) and t > 4.0,
              lambda s, t: s.vehicle.blackout(1.0))
    result, _ = fly_lockstep(tmp_path, "perch_fixed.yaml", on_tick=hook)
    fs = result.failsafes[0]
    assert fs["cause"] == "link_loss" and fs["phase"] == "free"
    assert fs["policy"] == "land"  # the mission's link_loss: {free: land}
    assert 0.0 < fs["t_s"] - hook.t_s <= 0.15
    assert not result.ok and result.exit_code == 1
    events = [m.data for m in FlightLog(result.log_path).messages("/mission/event")]
    assert any(e["event"] == "failsafe" and "link_loss" in e["detail"] for e in events)


def test_a_blackout_in_the_perch_phase_applies_the_perch_policy(tmp_path):
    hook = At(lambda s, t: s.last_out is not None and s.last_out.reference.phase == Phase.PERCH
              and s.executor.detector.contact, lambda s, t: s.vehicle.blackout(0.5))
    result, _ = fly_lockstep(tmp_path, "perch_fixed.yaml", seed=1, on_tick=hook, record=False)
    assert hook.t_s is not None  # seed 1 reaches the wall (the perch is not robust yet)
    fs = result.failsafes[0]
    assert (fs["cause"], fs["phase"], fs["policy"]) == ("link_loss", "perch", "hold")


def test_a_short_blackout_recovers_and_the_landing_completes(tmp_path):
    hook = At(lambda s, t: _in_step("hover")(s, t), lambda s, t: s.vehicle.blackout(0.4))
    result, session = fly_lockstep(tmp_path, "hover.yaml", on_tick=hook, record=False)
    assert [f["cause"] for f in result.failsafes] == ["link_loss"]
    assert session.vehicle.truth().on_floor
    assert result.exit_code == 1  # a failsafe landing is not a completed mission


def test_ten_percent_packet_loss_still_completes_the_mission(tmp_path):
    result, _ = fly_lockstep(tmp_path, "hover.yaml", uri="sim://?loss=0.1", record=False)
    assert result.ok, result.reason
    assert not result.failsafes


def test_a_low_battery_lands(tmp_path):
    hook = At(lambda s, t: t > 3.5, lambda s, t: setattr(s.vehicle.faults, "battery_sag_v", 0.9))
    result, session = fly_lockstep(tmp_path, "hover.yaml", on_tick=hook, record=False)
    fs = result.failsafes[0]
    assert (fs["cause"], fs["policy"]) == ("low_battery", "land")
    assert session.vehicle.truth().on_floor
    assert not result.ok


@settings(max_examples=6, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from((*STATE_VARIABLES, "gyro.x", "acc.z", "range.front", "pm.vbat")),
       value=st.sampled_from([math.nan, math.inf, -math.inf]),
       at_s=st.floats(0.5, 4.0), length_s=st.floats(0.01, 1.0))
def test_a_nan_in_the_telemetry_never_produces_a_bad_setpoint(tmp_path, name, value, at_s,
                                                              length_s):
    sent = []

    def hook(session, t_s):
        if at_s <= t_s < at_s + length_s:
            session.store.inject(name, value)
        else:
            session.store.inject(name, None)
        sent.append(session.envelope.last.as_tuple())

    fly_lockstep(tmp_path, "hover.yaml", on_tick=hook, record=False)
    assert sent
    for roll, pitch, yawrate, thrust in sent:
        assert all(math.isfinite(v) for v in (roll, pitch, yawrate, thrust))
        assert isinstance(thrust, int) and 0 <= thrust <= 60000
        assert abs(roll) <= 58 and abs(pitch) <= 58
