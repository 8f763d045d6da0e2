"""Commands from a UI, the published state, shadow mode and event-triggered sending."""

from __future__ import annotations

import time

from groundstation.flight.process import FlightProcess
from groundstation.recording.reader import FlightLog
from tests.flight.conftest import MISSIONS, fly_lockstep


def test_shadow_controller_is_recorded_every_tick_and_never_changes_what_is_sent(tmp_path):
    plain, _ = fly_lockstep(tmp_path / "plain", "hover.yaml", seed=5)
    shadowed, _ = fly_lockstep(tmp_path / "shadow", "hover.yaml", seed=5, shadow="pid")
    a, b = FlightLog(plain.log_path), FlightLog(shadowed.log_path)
    sent_a = [m.data for m in a.messages("/cf/setpoint")]
    sent_b = [m.data for m in b.messages("/cf/setpoint")]
    assert sent_a == sent_b
    counts = b.message_counts()
    assert counts["/shadow/setpoint"] >= shadowed.loop["ticks"] - 1
    states = [m.data for m in b.messages("/shadow/state")]
    assert states[-1]["controller"] == "pid"
    assert "/shadow/setpoint" not in a.message_counts() or a.message_counts()[
        "/shadow/setpoint"] == 0


def test_hold_stops_the_mission_clock_and_resume_finishes_it(tmp_path):
    held_refs = []

    def hook(session, t_s):
        if abs(t_s - 3.0) < 0.005:
            session.hold()
        if 3.5 < t_s < 6.5:
            held_refs.append(session.last_out.reference.pos_m.copy())
        if abs(t_s - 6.5) < 0.005:
            session.resume()

    result, _ = fly_lockstep(tmp_path, "hover.yaml", on_tick=hook, record=False)
    assert result.ok, result.reason
    assert max(abs(r[2] - held_refs[0][2]) for r in held_refs) < 1e-6  # the reference stood
    assert result.duration_s > 10.0 + 3.0  # the held time came on top of the mission's


def test_abort_lands_and_fails_the_mission(tmp_path):
    def hook(session, t_s):
        if abs(t_s - 3.0) < 0.005:
            session.abort()

    result, session = fly_lockstep(tmp_path, "hover.yaml", on_tick=hook, record=False)
    assert not result.ok and result.exit_code == 1
    assert result.reason == "aborted by the operator"
    assert session.vehicle.truth().on_floor


def test_a_silent_ui_triggers_the_ui_loss_failsafe(tmp_path):
    result, _ = fly_lockstep(tmp_path, "hover.yaml", ui_heartbeat=True, record=False)
    causes = [(f["cause"], f["policy"]) for f in result.failsafes]
    assert ("ui_loss", "land") in causes


def test_event_triggered_sending_skips_unchanged_setpoints(perch_flight):
    result, _ = perch_flight
    lp = result.loop
    assert 0 < lp["setpoints_sent"] < lp["ticks"] * 0.9
    assert lp["setpoints_skipped"] > 0


def test_a_ui_starts_a_flight_process_and_follows_its_published_state(tmp_path):
    options = {"speed": "max", "auto_start": False, "log_dir": str(tmp_path), "record": False}
    with FlightProcess(MISSIONS / "hover.yaml", options) as proc:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            _, st = proc.status()
            if st is not None and st.state == "ready":
                break
            time.sleep(0.01)
        assert st is not None and st.state == "ready"
        seq0, _ = proc.status()
        proc.command("start")
        result = proc.wait(60)
        seq1, st = proc.status()
    assert result.ok, result.reason
    assert seq1 > seq0 + 50 and st.state == "done"  # refreshed at 10 Hz of mission time


def test_no_crazyflie_at_the_uri_fails_cleanly_without_a_useless_retry(tmp_path):
    from groundstation.flight.session import FlightOptions, FlightSession
    from groundstation.mission import loader
    from tests.conftest import free_udp_port

    opts = FlightOptions(uri=f"udp://127.0.0.1:{free_udp_port()}", connect_timeout_s=0.5,
                         connect_attempts=2, log_dir=str(tmp_path))
    t0 = time.monotonic()
    result = FlightSession(loader.load(MISSIONS / "hover.yaml"), opts).run()
    assert time.monotonic() - t0 < 10
    assert result.exit_code == 1
    # loopback refuses at once (no server on the port): a retry cannot help (issue 22)
    assert result.reason.startswith("nothing listens at udp://127.0.0.1:"), result.reason
    assert "groundstation sim" in result.reason and "attempts" not in result.reason
    assert not list(tmp_path.iterdir())  # no flight, no recording


def test_a_failed_preflight_does_not_take_off_and_says_why_in_one_line(tmp_path):
    result, session = fly_lockstep(tmp_path, "hover.yaml", uri="sim://?battery_sag_v=1.2")
    assert result.exit_code == 1 and result.reason.startswith("preflight failed: ")
    fails = [line for line in result.preflight if line.startswith("FAIL")]
    assert len(fails) == 1 and "battery" in fails[0]
    assert session.vehicle is None or session.vehicle.truth().on_floor


class _RateModeFor:
    """A real controller whose commands become zero-rate rate-mode commands for a while."""

    def __init__(self, inner, t0_s: float, t1_s: float):
        self.inner, self.t0_s, self.t1_s, self.name = inner, t0_s, t1_s, inner.name

    def reset(self):
        self.inner.reset()

    def internals(self):
        return self.inner.internals()

    def update(self, state, reference, dt_s):
        from controllers import Command

        cmd = self.inner.update(state, reference, dt_s)
        if self.t0_s <= state.t_s < self.t1_s:
            return Command(0.0, 0.0, 0.0, cmd.thrust, rate_mode=True)
        return cmd


def test_rate_mode_commands_switch_the_firmware_mode_and_back(tmp_path):
    from controllers import make_controller

    modes = []

    def factory(kind, cfg, model):
        return _RateModeFor(make_controller(kind, cfg, model), 3.0, 4.0)

    def hook(session, t_s):
        modes.append((round(t_s, 2), session.vehicle.modes.stab_mode_pitch,
                      session.vehicle.modes.stab_mode_roll))

    result, _ = fly_lockstep(tmp_path, "hover.yaml", controller_factory=factory,
                                   on_tick=hook)
    assert result.ok, result.reason
    during = {m[1:] for m in modes if 3.05 <= m[0] < 3.95}
    after = {m[1:] for m in modes if m[0] >= 4.05}
    assert during == {(0, 0)} and after == {(1, 1)}
    log = FlightLog(result.log_path)
    switches = [m.data["detail"] for m in log.messages("/mission/event")
                if m.data["event"] == "stabilisation"]
    assert switches == ["rate mode", "angle mode"]
    rates = [m.data for m in log.messages("/cf/setpoint") if m.data.get("rate_mode")]
    assert rates and all(d["pitch_deg"] == 0.0 for d in rates)


class _Watching:
    """A real controller that keeps, each tick, the firmware loop state it was given next to
    what the fake's firmware holds at that moment."""

    def __init__(self, inner, fake):
        self.inner, self.fake, self.name, self.pairs = inner, fake, inner.name, []

    def reset(self):
        self.inner.reset()

    def internals(self):
        return self.inner.internals()

    def update(self, state, reference, dt_s):
        import math

        from groundstation.sim import inner_loop as il

        fw = self.fake.get("vehicle")
        if fw is not None and state.rate_loop is not None:
            c = fw.controller
            self.pairs.append((
                (state.rate_loop.roll_i_out, state.rate_loop.pitch_i_out,
                 state.rate_loop.yaw_setpoint_rad),
                (c.rate_integral_out(il.PID_ROLL_RATE), c.rate_integral_out(il.PID_PITCH_RATE),
                 math.radians(c.yaw_des))))
        return self.inner.update(state, reference, dt_s)


def test_the_firmware_rate_integrals_and_yaw_setpoint_reach_the_controller_in_project_signs(
        tmp_path):
    """pid_rate.roll_outI / pitch_outI and controller.yaw are logged at 100 Hz and arrive as
    VehicleState.rate_loop: right-handed (the pitch PID runs on the legacy sign, so its
    integral is negated once, in link.conventions), mixer units, rad. Lockstep: the sample is
    at most a tick old, and in a hover the integrals move little in a tick."""
    from controllers import make_controller

    fake, made = {}, []

    def factory(kind, cfg, model):
        made.append(_Watching(make_controller(kind, cfg, model), fake))
        return made[-1]

    def hook(session, t_s):
        fake["vehicle"] = session.vehicle

    result, _ = fly_lockstep(tmp_path, "hover.yaml", controller_factory=factory, on_tick=hook,
                             record=False)
    assert result.ok, result.reason
    pairs = made[0].pairs
    assert len(pairs) > 0.9 * result.loop["ticks"]
    for axis in range(2):
        logged = [p[0][axis] for p in pairs]
        truth = [p[1][axis] * (1 if axis == 0 else -1) for p in pairs]
        size = sum(abs(v) for v in truth) / len(truth)
        err = sum(abs(a - b) for a, b in zip(logged, truth, strict=True)) / len(truth)
        assert size > 10.0 and err < 0.1 * size, (axis, size, err)
    yaw_err = max(abs(p[0][2] - p[1][2]) for p in pairs)
    assert yaw_err < 0.01


def test_a_dead_runner_lands_the_flight_even_without_heartbeats(tmp_path):
    """The pipe to the runner closing (it was killed) is UI loss, heartbeats or not."""
    def hook(session, t_s):
        if abs(t_s - 3.0) < 0.005:
            session.ui_lost()

    result, session = fly_lockstep(tmp_path, "hover.yaml", on_tick=hook, record=False)
    assert [(f["cause"], f["policy"]) for f in result.failsafes] == [("ui_loss", "land")]
    assert session.vehicle.truth().on_floor and result.exit_code == 1
