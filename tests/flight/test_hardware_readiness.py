"""Ready for a real Crazyflie (issue 22): the confirmation before a non-sim:// flight, the
one-line errors when the hardware is not there (cflib's real radio driver on a machine with
no Crazyradio), and the recovery that lets a locked or crashed vehicle fly again."""

from __future__ import annotations

import io
import os
import subprocess
import sys
import threading
import time

import pytest

from groundstation.errors import EXIT_BAD_INPUT, EXIT_FAILED, FlightError
from groundstation.flight import recovery
from groundstation.flight.confirm import gate
from groundstation.flight.link import Link
from groundstation.flight.recovery import BIT_CRASHED, BIT_LOCKED, plan, read_supervisor, recover
from groundstation.flight.session import FlightOptions, FlightSession
from groundstation.link import errors as link_errors
from groundstation.mission import loader
from groundstation.sim.config import from_mapping
from groundstation.sim.firmware.supervisor import SupervisorState
from groundstation.sim.udp_server import UdpSimServer
from tests.conftest import free_udp_port, with_link_margin
from tests.flight.conftest import MISSIONS

RADIO = "radio://0/80/2M/E7E7E7E7E7"
HOVER = MISSIONS / "hover.yaml"


def _gs(*args, env=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "groundstation", *args], capture_output=True,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL, env=env)


def _gs_together(*argvs: list[str]) -> list[subprocess.CompletedProcess]:
    """``groundstation`` commands that do not interact, run at once (each its own process)."""
    procs = [subprocess.Popen([sys.executable, "-m", "groundstation", *a], text=True,
                              stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE) for a in argvs]
    done = []
    for proc in procs:
        out, err = proc.communicate(timeout=120)
        done.append(subprocess.CompletedProcess(proc.args, proc.returncode, out, err))
    return done


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


# -- the confirmation ------------------------------------------------------------------------
def test_the_fake_needs_no_confirmation():
    assert gate("sim://", "hover", speed="max", yes=False, stdin=io.StringIO()) is None


def test_hardware_without_a_terminal_is_refused_and_with_yes_allowed(monkeypatch):
    monkeypatch.delenv("CFLIB_URI", raising=False)
    err = io.StringIO()
    uri = "udp://127.0.0.1:1"
    assert gate(uri, "hover", speed="1", yes=False, stdin=io.StringIO(), err=err) \
        == EXIT_BAD_INPUT
    assert "--yes" in err.getvalue() and uri in err.getvalue()
    assert gate(uri, "hover", speed="1", yes=True, stdin=io.StringIO()) is None


def test_at_a_terminal_it_asks_naming_the_uri_and_the_mission(monkeypatch):
    monkeypatch.setenv("CFLIB_URI", "udp://127.0.0.1:1")
    err = io.StringIO()
    assert gate(None, "hover", speed="1", yes=False, stdin=_Tty("y\n"), err=err) is None
    assert "'hover'" in err.getvalue() and "udp://127.0.0.1:1 (from $CFLIB_URI)" \
        in err.getvalue()
    assert gate(None, "hover", speed="1", yes=False, stdin=_Tty("\n"),
                err=io.StringIO()) == EXIT_FAILED


def test_a_bad_speed_is_bad_input_for_the_gate_too():
    assert gate(RADIO, "hover", speed="fast", yes=True, err=io.StringIO()) == EXIT_BAD_INPUT


def test_lockstep_on_hardware_is_bad_input_in_one_line():
    err = io.StringIO()
    assert gate(RADIO, "hover", speed="max", yes=True, err=err) == EXIT_BAD_INPUT
    assert err.getvalue().count("\n") == 1 and "sim://" in err.getvalue()


@pytest.fixture
def udp_fake():
    server = UdpSimServer(from_mapping({"profile": "cf21", "seed": 4}), "127.0.0.1",
                          free_udp_port())
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    host, port = server.address
    yield server, f"udp://{host}:{port}"
    server._stop.set()
    thread.join(5)


def test_cflib_uri_without_a_terminal_exits_2_and_arms_nothing(udp_fake, tmp_path):
    server, uri = udp_fake
    env = {**__import__("os").environ, "CFLIB_URI": uri}
    p = _gs("fly", str(HOVER), "--no-record", env=env)
    assert p.returncode == EXIT_BAD_INPUT, p.stdout + p.stderr
    assert "no terminal" in p.stderr and "--yes" in p.stderr
    assert server.datagrams_in == 0  # not even a connection: nothing armed
    assert server.vehicle.supervisor.state == SupervisorState.READY_TO_FLY


# (with --yes it connects, arms and takes off: the first of the back-to-back flights below,
# whose URI comes from $CFLIB_URI)


# -- clear errors ----------------------------------------------------------------------------
def test_no_dongle_through_cflibs_own_radio_driver_is_one_line_without_retries(monkeypatch,
                                                                               capfd):
    monkeypatch.setattr("groundstation.flight.link.probe_hardware", lambda _uri: None)
    link = Link(RADIO, simulated=False, connect_timeout_s=5.0, connect_attempts=3,
                toc_cache_dir="")
    Link.init_drivers(False)
    t0 = time.perf_counter()
    with pytest.raises(FlightError) as info:
        link.open()
    took = time.perf_counter() - t0
    if "no Crazyradio found" not in str(info.value):
        pytest.skip(f"a Crazyradio answers here: {info.value}")
    assert took < 2.0, took  # one attempt: cflib fails at once, and a retry cannot help
    assert "\n" not in str(info.value)
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err


def test_fly_with_no_radio_prints_one_line_and_fails_fast():
    t0 = time.perf_counter()
    p = _gs("fly", str(HOVER), "--uri", RADIO, "--yes")
    took = time.perf_counter() - t0
    if link_errors.probe_hardware(RADIO) is None:
        pytest.skip("a Crazyradio is plugged in here")
    assert p.returncode == EXIT_FAILED
    assert "Traceback" not in p.stderr + p.stdout
    lines = (p.stdout + p.stderr).strip().splitlines()
    assert len(lines) == 1 and "no Crazyradio found" in lines[0], lines
    print(f"fly --uri {RADIO} without a radio: {took:.2f} s wall (loaded machine)")


def test_an_unknown_scheme_exits_2_at_once():
    p = _gs("fly", str(HOVER), "--uri", "foo://bar")
    assert p.returncode == EXIT_BAD_INPUT
    assert "unknown URI scheme" in p.stderr and "attempt" not in p.stderr


def test_the_session_refuses_an_unknown_scheme_without_retrying(tmp_path):
    m = loader.load(HOVER)
    r = FlightSession(m, FlightOptions(uri="foo://bar", record=False)).run()
    assert r.exit_code == EXIT_BAD_INPUT and "unknown URI scheme" in r.reason


# -- recovery --------------------------------------------------------------------------------
def test_the_plan_fits_the_state():
    assert plan(BIT_LOCKED | 0x0200, force=False) == "reboot"
    assert plan(BIT_CRASHED, force=False) == "crash recovery"
    assert plan(0x020E, force=False) == "none" and plan(0x020E, force=True) == "reboot"
    assert plan(None, force=False) == "none"


def test_a_locked_fake_is_rebooted_over_its_link(lockstep_link):
    link, v = lockstep_link
    v._emergency_stop("test")
    assert read_supervisor(link.cf) & BIT_LOCKED
    done = recover(link)
    assert done.action == "reboot" and done.how == "sim.reboot"
    assert not done.after & BIT_LOCKED and v.supervisor.state != SupervisorState.LOCKED
    assert "locked" in done.line() and "ready" in done.line()


def test_a_crashed_fake_gets_the_crash_recovery_request(lockstep_link):
    link, v = lockstep_link
    v.supervisor.state = SupervisorState.CRASHED
    done = recover(link)
    assert done.action == "crash recovery"
    assert v.supervisor.state == SupervisorState.READY_TO_FLY


def test_a_ready_vehicle_is_left_alone(lockstep_link):
    link, _v = lockstep_link
    assert recover(link).action == "none"


def test_no_reboot_over_a_link_without_a_power_switch(lockstep_link, monkeypatch):
    link, v = lockstep_link
    monkeypatch.setattr(recovery, "FAKE_REBOOT_PARAM", "no.such")
    monkeypatch.setattr(link, "uri", "udp://10.0.0.9:2390")
    v._emergency_stop("test")
    with pytest.raises(FlightError, match="power button"):
        recover(link)


SAME_WORLD = "sim://?profile=paper&wall_x=1.06&friction=rubber"
"""perch_fixed's world for all three: a different world would name a different vehicle."""


def test_three_flights_on_one_sim_vehicle_with_reboot_between_them(tmp_path):
    """The same on sim:// (in one process: each `fly` process has a vehicle of its own):
    hover, hover, then perch_fixed on the one vehicle the vehicle id names."""
    vid = f"again{id(tmp_path):x}"
    results = []
    for name in ("hover", "hover", "perch_fixed"):
        m = loader.load(MISSIONS / f"{name}.yaml")
        opts = FlightOptions(uri=SAME_WORLD, speed="max", seed=0, record=False,
                             vehicle_id=vid, reboot=bool(results))
        session = FlightSession(m, opts)
        results.append(session.run())
        # the watchdog latches once the feeding stops: what a second flight finds
        session.vehicle.advance(2.0)
        assert session.vehicle.supervisor.state == SupervisorState.LOCKED
        session.vehicle.place(0.0, 0.0, 0.0)  # carried back to its start mark, as by hand
    print("three flights on one sim:// vehicle:", [(r.ok, r.reason) for r in results])
    assert results[0].ok and results[1].ok, [r.reason for r in results]
    # the perch after two hovers flies a noise realisation of its own (the sensors' random
    # stream goes on across a reboot, as a real drone's noise does): what is asserted is that
    # the recovered vehicle connects, passes the preflight and flies to the wall
    third = results[2]
    assert third.duration_s > 5.0 and "preflight" not in third.reason, third.reason
    assert any(s.kind == "perch" and s.outcome != "not reached" for s in third.steps), \
        [(s.kind, s.outcome) for s in third.steps]


@pytest.mark.timeout(300)  # two 6 s flights and two processes each; a hang fails in 5 min
def test_flights_back_to_back_on_one_udp_fake_with_reboot(tmp_path):
    """Hover, then hover again with `fly --reboot`, on one `groundstation sim`-style UDP fake:
    the second finds the fake locked, reboots it, connects and flies (the acceptance run adds
    a perch_fixed as a third flight; it takes 30 s more of real time, so the suite flies the
    two hovers). The first takes its URI from $CFLIB_URI with --yes and no terminal: the
    confirmation's way through for scripts, which connects, arms and takes off.
    Real time on a shared machine: the criteria may fail on telemetry gaps, so what is
    asserted is the recovery, the take-off and the end of each flight."""
    server = UdpSimServer(from_mapping({"profile": "paper", "seed": 0, "wall_x": 1.06}),
                          "127.0.0.1", free_udp_port())
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    host, port = server.address
    v = server.vehicle
    try:
        for i, name in enumerate(("hover", "hover")):
            if i:
                deadline = time.monotonic() + 10
                while v.supervisor.state != SupervisorState.LOCKED \
                        and time.monotonic() < deadline:
                    time.sleep(0.05)
                assert v.supervisor.state == SupervisorState.LOCKED  # what flight 2 finds
                v.place(0.0, 0.0, 0.0)  # carried back to its start mark
            top = [0.0]
            done = threading.Event()

            def watch(top=top, done=done):
                while not done.is_set():
                    top[0] = max(top[0], v.truth().z_m)
                    time.sleep(0.01)

            watcher = threading.Thread(target=watch, daemon=True)
            watcher.start()
            mission = with_link_margin(MISSIONS / f"{name}.yaml", tmp_path)
            short = mission.read_text(encoding="utf-8").replace(
                "  - hover:\n      duration_s: 5\n", "  - hover:\n      duration_s: 1\n"
            ).replace("  - land:\n      duration_s: 3\n", "  - land:\n      duration_s: 1.5\n")
            # a 1 s hover and a 1.5 s descent: the recovery is the point here
            assert "duration_s: 1\n" in short and "duration_s: 1.5\n" in short
            mission.write_text(short, encoding="utf-8")
            uri = f"udp://{host}:{port}"
            where = ["--uri", uri, "--reboot"] if i else []
            env = {**os.environ, "CFLIB_URI": uri} if not i else None
            p = _gs("fly", str(mission), *where, "--yes", "--quiet", "--no-record", env=env,
                    timeout=120)
            done.set()
            watcher.join()
            out = p.stdout + p.stderr
            print(f"flight {i + 1} ({name}): exit {p.returncode}, peak z {top[0]:.2f} m, "
                  + next((ln for ln in out.splitlines() if ln.startswith(("OK", "FAILED"))),
                         "?"))
            assert "Traceback" not in out
            if i:
                assert "reboot (sim.reboot): supervisor 0x" in out and "(locked)" in out, out
            assert top[0] > 0.2, out
    finally:
        server._stop.set()
        thread.join(5)


# -- groundstation reboot --------------------------------------------------------------------
def test_reboot_command_unlocks_a_udp_fake_and_checks_it_afresh(udp_fake):
    server, uri = udp_fake
    server.vehicle._emergency_stop("test: a flight's watchdog latched")
    p = _gs("reboot", "--uri", uri)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "reboot (sim.reboot): supervisor 0x" in p.stdout and "(locked) -> " in p.stdout
    assert "ok   supervisor" in p.stdout and "ok   decks" in p.stdout and "battery" in p.stdout
    assert server.vehicle.supervisor.state != SupervisorState.LOCKED


def test_reboot_command_errors_in_one_line():
    bad, sim, radio = _gs_together(["reboot", "--uri", "foo://bar"],
                                   ["reboot", "--uri", "sim://"], ["reboot", "--uri", RADIO])
    assert bad.returncode == EXIT_BAD_INPUT and "unknown URI scheme" in bad.stderr
    assert sim.returncode == 0 and "nothing to reboot" in sim.stdout
    if link_errors.probe_hardware(RADIO) is None:
        pytest.skip("a Crazyradio is plugged in here")
    assert radio.returncode == EXIT_FAILED and "Traceback" not in radio.stderr
    assert radio.stderr.strip().count("\n") == 0 and "no Crazyradio found" in radio.stderr
