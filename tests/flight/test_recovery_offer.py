"""The offer to recover after a flight (groundstation.flight.recovery_offer): when the result
says the Crazyflie is left locked or crashed, ``fly`` asks on a terminal (a real pty here) and
reboots only on a yes, and prints a one-line hint naming ``groundstation reboot`` elsewhere.
Against a fake over udp://, which outlives the flight as a real drone does."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import pytest

from groundstation.flight.recovery_offer import PROMPT, needs_recovery, offer_recovery
from groundstation.flight.status import FlightResult
from groundstation.sim.config import from_mapping
from groundstation.sim.firmware.supervisor import SupervisorState
from groundstation.sim.udp_server import UdpSimServer
from tests.conftest import free_udp_port
from tests.flight.conftest import MISSIONS

LOCKED_PREFLIGHT = ["ok   link: connected",
                    "FAIL supervisor: the Crazyflie is locked (supervisor.info 0x0244); reboot it"]


def _result(**kw) -> FlightResult:
    return FlightResult(ok=False, exit_code=1, reason=kw.pop("reason", "failed"), **kw)


def test_what_leaves_the_vehicle_needing_a_recovery():
    assert needs_recovery(_result(preflight=LOCKED_PREFLIGHT)) == \
        "the preflight found the Crazyflie locked"
    assert needs_recovery(_result(estop={"source": "ui"}, loop={"ticks": 40})) == \
        "the emergency stop locked the Crazyflie"
    fed = FlightResult(ok=True, exit_code=0, reason="completed", loop={"ticks": 1050})
    assert needs_recovery(fed) == "the e-stop watchdog latched when the flight stopped feeding it"
    # never connected, or refused before the loop ran: nothing was fed, nothing is locked
    assert needs_recovery(_result(reason="no Crazyradio found")) is None
    assert needs_recovery(_result(preflight=["FAIL battery: 3.10 V is not above 3.2 V"])) is None
    assert needs_recovery(None) is None


@pytest.fixture
def locked_udp_fake():
    server = UdpSimServer(from_mapping({"profile": "paper", "seed": 0}), "127.0.0.1",
                          free_udp_port())
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    server.vehicle._emergency_stop("test: the last flight's watchdog latched")
    host, port = server.address
    try:
        yield server, f"udp://{host}:{port}"
    finally:
        server._stop.set()
        thread.join(5)


def test_sim_vehicles_end_with_their_process_so_nothing_is_offered(tmp_path):
    out = (tmp_path / "out.txt").open("w+")
    assert offer_recovery(_result(preflight=LOCKED_PREFLIGHT), "sim://", out=out) is None
    out.seek(0)
    assert out.read() == ""


def test_without_a_terminal_one_line_names_the_reboot_command(tmp_path):
    out = (tmp_path / "out.txt").open("w+")
    stdin = (tmp_path / "in.txt").open("w+")
    uri = "radio://0/80/2M/E7E7E7E7E7"
    assert offer_recovery(_result(estop={"source": "ui"}), uri, stdin=stdin, out=out) is None
    out.seek(0)
    lines = out.read().splitlines()
    assert lines == ["recovery: the emergency stop locked the Crazyflie; before the next flight "
                     f"run `groundstation reboot --uri {uri}` (or `fly --reboot`)"]


def _on_a_pty(answer: str, run) -> tuple[object, str]:
    """Run ``run(stdin, out)`` with both on the slave side of a pty whose operator typed
    ``answer``; returns what it returned and what it printed."""
    master, slave = os.openpty()
    os.write(master, answer.encode())
    stdin = os.fdopen(os.dup(slave), "r")
    out = os.fdopen(os.dup(slave), "w")
    try:
        got = run(stdin, out)
        out.flush()
        time.sleep(0.05)
        os.set_blocking(master, False)
        text = b""
        while True:
            try:
                chunk = os.read(master, 65536)
            except BlockingIOError:
                break
            if not chunk:
                break
            text += chunk
    finally:
        stdin.close()
        out.close()
        os.close(slave)
        os.close(master)
    return got, text.decode(errors="replace").replace("\r\n", "\n")


def test_on_a_terminal_no_is_the_default_and_reboots_nothing(locked_udp_fake):
    server, uri = locked_udp_fake
    got, text = _on_a_pty("\n", lambda i, o: offer_recovery(
        _result(preflight=LOCKED_PREFLIGHT), uri, stdin=i, out=o))
    assert got is None and PROMPT.strip() in text
    assert f"not rebooted; later: `groundstation reboot --uri {uri}`" in text
    assert server.vehicle.supervisor.state == SupervisorState.LOCKED


def test_on_a_terminal_yes_reboots_the_vehicle_and_checks_it(locked_udp_fake):
    server, uri = locked_udp_fake
    got, text = _on_a_pty("y\n", lambda i, o: offer_recovery(
        _result(preflight=LOCKED_PREFLIGHT), uri, stdin=i, out=o))
    assert got == 0, text
    assert "reboot (sim.reboot): supervisor 0x" in text and "(locked) -> " in text, text
    assert "ok   supervisor" in text
    assert server.vehicle.supervisor.state != SupervisorState.LOCKED


def test_fly_on_a_locked_vehicle_ends_with_the_hint(locked_udp_fake):
    """The call site in ``fly``: no terminal here, so the hint, after the summary."""
    _server, uri = locked_udp_fake
    p = subprocess.run([sys.executable, "-m", "groundstation", "fly",
                        str(MISSIONS / "hover.yaml"), "--uri", uri, "--yes", "--no-record"],
                       capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert p.returncode == 1, p.stdout + p.stderr
    assert "Traceback" not in p.stdout + p.stderr
    last = p.stdout.strip().splitlines()[-1]
    assert last == ("recovery: the preflight found the Crazyflie locked; before the next "
                    f"flight run `groundstation reboot --uri {uri}` (or `fly --reboot`)"), \
        p.stdout
