"""Whole missions flown by the FlightSession through real cflib on the fake, in lockstep."""

from __future__ import annotations

import math
import time

import pytest

from groundstation.recording.reader import FlightLog
from tests.conftest import CASE2_SEED
from tests.flight.conftest import fly_lockstep


def test_case_1_perches_at_1_rad_within_3_cm_and_lands(perch_flight):
    result, _ = perch_flight
    assert result.ok, result.reason
    assert result.exit_code == 0
    assert result.perched and result.perch_hold_s >= 5.0 - 0.05
    assert result.perch_theta_error_rad < 0.1
    assert result.perch_position_error_m <= 0.03
    truth = result.truth
    # the perch check of docs/perch-physics.md on the simulator's ground truth, all but y:
    # along the wall only the flow estimate knows y, and its drift over the flight (10 cm
    # here) is the estimator's
    assert truth["perched_but_y"] and truth["hold_but_y_s"] >= 2.0, truth
    assert abs(truth["theta_rad"] - 1.0) < 0.1
    assert abs(truth["z_error_m"]) < 0.05
    assert truth["landed_on_floor"]


def test_a_perch_that_is_not_achieved_ends_safely_on_the_floor(perch_flight):
    """Whatever the perch does, the flight applies the step's policy, lands and says so."""
    result, session = perch_flight
    truth = session.vehicle.truth() if session.vehicle is not None else None
    perch = next(s for s in result.steps if s.kind == "perch")
    if not result.ok:
        assert result.exit_code == 1 and result.reason
        assert perch.outcome in ("complete", "timeout", "interrupted") or result.failsafes \
            or result.estop
    assert result.truth  # the simulator's perch verdict is always reported on sim://
    assert truth is None or truth.on_floor


def test_every_tick_is_recorded_with_its_timing_and_the_flight_ends_cleanly(perch_flight):
    result, _ = perch_flight
    log = FlightLog(result.log_path)
    counts = log.message_counts()
    ticks = result.loop["ticks"]
    assert counts["/loop/timing"] == ticks
    assert counts["/reference"] >= ticks - 1 and counts["/controller/state"] >= ticks - 1
    assert counts["/sim/truth"] >= ticks - 1
    assert counts["/cf/setpoint"] >= result.loop["setpoints_sent"]
    assert counts["/mission/event"] >= len(result.steps) * 2
    assert counts["/cf/estimate"] >= ticks - 1
    assert result.loop["overruns"] == 0


def test_the_mission_never_sent_a_nan_or_out_of_range_setpoint(perch_flight):
    result, _ = perch_flight
    log = FlightLog(result.log_path)
    for msg in log.messages("/cf/setpoint"):
        d = msg.data
        if d["kind"] != "rpyt":
            continue
        assert all(math.isfinite(d[k]) for k in ("roll_deg", "pitch_deg", "yawrate_dps"))
        assert 0 <= d["thrust"] <= 60000
        bound = 300.0 if d.get("rate_mode") else 58.0  # deg/s in rate mode, else deg
        assert abs(d["pitch_deg"]) <= bound and abs(d["roll_deg"]) <= bound


@pytest.mark.parametrize("mission, seed", [("hover.yaml", 0),
                                           ("perch_pose_change.yaml", CASE2_SEED)])
def test_the_other_shipped_missions_succeed(shared_flight, mission, seed):
    result, _ = shared_flight(mission, seed=seed)
    assert result.ok, (result.reason, [(s.name, s.outcome, s.criteria) for s in result.steps])


def _no_stamp(d: dict) -> dict:
    """Foxglove's ``timestamp`` is the (wall-anchored) log time, compared relatively above."""
    return {k: v for k, v in d.items() if k != "timestamp"}


def _by_topic(log: FlightLog, topics: set[str] | None = None) -> dict[str, list]:
    """Every message of ``log`` (of ``topics``) grouped by topic, in log-time order: one pass
    over the file (a pass a topic decompresses every chunk again for each)."""
    out: dict[str, list] = {}
    for m in log.messages(sorted(topics) if topics is not None else None):
        out.setdefault(m.topic, []).append(m)
    return out


def test_same_seed_same_recording_apart_from_wall_clock_fields(tmp_path, perch_flight):
    """The session's perch_fixed flight (seed 0) and the same flown again in this test."""
    a, _ = perch_flight
    b, _ = fly_lockstep(tmp_path, "perch_fixed.yaml", seed=0)
    la, lb = FlightLog(a.log_path), FlightLog(b.log_path)
    wall_clock = {"/gs/recorder", "/log", "/link/quality"}
    """Recorder self-reports, log lines and cflib's link statistics are wall-clock driven."""
    topics = set(la.topics()) - wall_clock
    assert topics == set(lb.topics()) - wall_clock
    ga, gb = _by_topic(la, topics), _by_topic(lb, topics)
    t0a = min(m.log_time_ns for m in ga["/loop/timing"])
    t0b = min(m.log_time_ns for m in gb["/loop/timing"])
    for topic in sorted(topics):
        if topic == "/loop/timing":  # its compute times are wall-clock; its ticks are not
            ma = [(m.log_time_ns - t0a, m.data["tick"]) for m in ga.get(topic, [])]
            mb = [(m.log_time_ns - t0b, m.data["tick"]) for m in gb.get(topic, [])]
        else:
            ma = [(m.log_time_ns - t0a, _no_stamp(m.data)) for m in ga.get(topic, [])]
            mb = [(m.log_time_ns - t0b, _no_stamp(m.data)) for m in gb.get(topic, [])]
        assert ma == mb, topic


def test_the_crazyflies_console_text_is_recorded_line_by_line(tmp_path):
    """Console text arrives in 30-byte CRTP pieces; the recording has one /cf/console line
    per newline, whatever the split."""
    said = []

    def hook(session, t_s):
        if not said and t_s > 1.0:
            session.vehicle.console_print("SYS: a line longer than one 30-byte console packet\n"
                                          "SYS: and a second one\n")
            said.append(t_s)

    result, _ = fly_lockstep(tmp_path, "hover.yaml", on_tick=hook)
    lines = [m.data["message"] for m in FlightLog(result.log_path).messages("/cf/console")]
    assert "SYS: a line longer than one 30-byte console packet" in lines
    assert "SYS: and a second one" in lines


def test_a_lossy_lockstep_flight_is_the_same_flight_twice(tmp_path):
    """5 % loss both ways: the fake's drop decisions depend on the packets and the sim time,
    not on how the host's threads interleave them, so one seed flies one flight."""
    runs = [fly_lockstep(tmp_path / str(k), "hover.yaml", seed=1, record=False,
                         uri="sim://?loss=0.05")[0] for k in range(3)]
    assert all(r.ok for r in runs), [r.reason for r in runs]
    assert len({r.tracking_rmse_m for r in runs}) == 1, [r.tracking_rmse_m for r in runs]
    assert len({r.loop.get("sent") for r in runs}) == 1


def test_a_slow_param_echo_under_load_does_not_change_a_lockstep_flight(tmp_path, perch_flight,
                                                                        monkeypatch):
    """The perch switches to rate mode and back with a param write that the flight waits for.
    On a loaded machine cflib's incoming thread can deliver the echo late in wall time; in
    lockstep no simulated time passes meanwhile, so the flight must wait for it and fly the
    same flight, not give up after a wall-clock timeout and fly on without the switch."""
    from cflib.crazyflie import param

    original = param.Param._param_updated

    def late_echo(self, pk):
        if pk.channel == param.WRITE_CHANNEL:
            time.sleep(0.3)  # a descheduled incoming thread: longer than MODE_SWITCH_TIMEOUT_S
        return original(self, pk)

    monkeypatch.setattr(param.Param, "_param_updated", late_echo)
    slow, _ = fly_lockstep(tmp_path, "perch_fixed.yaml", seed=0)
    base, _ = perch_flight
    la, lb = FlightLog(base.log_path), FlightLog(slow.log_path)
    topics = {"/cf/setpoint", "/mission/event"}
    ga, gb = _by_topic(la, topics), _by_topic(lb, topics)
    for topic in sorted(topics):
        ma, mb = ga[topic], gb[topic]
        ra = [(m.log_time_ns - ma[0].log_time_ns, _no_stamp(m.data)) for m in ma]
        rb = [(m.log_time_ns - mb[0].log_time_ns, _no_stamp(m.data)) for m in mb]
        assert ra == rb, topic
    assert any(m.data.get("event") == "stabilisation" for m in gb["/mission/event"])
