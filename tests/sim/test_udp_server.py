"""`groundstation sim` as a separate process: flight, params, e-stop, client takeover, Ctrl-C."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time

import pytest
from cflib.crazyflie.log import LogConfig

from tests.conftest import connected, free_udp_port, set_param_sync


def _latest(scf, names: list[str]) -> tuple[LogConfig, dict]:
    latest: dict = {}
    lc = LogConfig("udp", 20)
    for n in names:
        lc.add_variable(n)
    lc.data_received_cb.add_callback(lambda ts, d, c: latest.update(d))
    scf.cf.log.add_config(lc)
    lc.start()
    return lc, latest


CRASHING_GROUND_STATION = """
import os, sys, time
import cflib.crtp
from cflib.crazyflie.syncCrazyflie import SyncCrazyflie
cflib.crtp.init_drivers()
scf = SyncCrazyflie(sys.argv[1])
scf.open_link()
scf.cf.param.set_value("pm.lowVoltage", 3.25)
scf.cf.high_level_commander.takeoff(0.6, 1.5)
time.sleep(2.5)
os._exit(0)  # dies without closing the link (cflib's close_link would stop the motors)
"""


def test_new_client_takes_over_from_a_silent_one_and_the_vehicle_keeps_its_state(udp_sim):
    subprocess.run(
        [sys.executable, "-c", CRASHING_GROUND_STATION, udp_sim], check=True, timeout=60
    )
    with connected(udp_sim) as scf:  # the restarted ground station, from a new UDP port
        assert float(scf.cf.param.get_value("pm.lowVoltage")) == pytest.approx(3.25, abs=1e-5)
        lc, latest = _latest(scf, ["stateEstimate.z", "supervisor.info"])
        time.sleep(0.4)
        assert latest["stateEstimate.z"] == pytest.approx(0.6, abs=0.12)
        assert latest["supervisor.info"] & 0x0010  # still flying on the high-level commander
        scf.cf.supervisor.send_emergency_stop()
        time.sleep(0.3)
        assert latest["supervisor.info"] & 0x0040  # locked
        set_param_sync(scf, "sim.reboot", 1)  # simulated power cycle for the next tests
        time.sleep(0.2)
        assert not latest["supervisor.info"] & 0x0040
        lc.delete()


def test_udp_server_answers_the_scan_probe_and_ignores_garbage(udp_sim):
    port = int(udp_sim.rsplit(":", 1)[1])
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.settimeout(1.0)
    s.connect(("127.0.0.1", port))
    s.send(b"\xff")
    assert s.recv(64) == b"\xff"
    for junk in (b"", b"\x2c", b"\x5d", b"\x3c\x01\x02", bytes(40)):
        s.send(junk)
    s.send(b"\xfd\x00")  # link source: still answers
    assert s.recv(64)[1:19] == b"Bitcraze Crazyflie"
    s.close()


def test_ctrl_c_stops_the_server_cleanly():
    port = free_udp_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "groundstation", "sim", "--port", str(port)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONFAULTHANDLER": "1"},
    )
    assert proc.stdout is not None
    assert f"udp://127.0.0.1:{port}" in proc.stdout.readline()
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)  # the fault handler prints every thread's stack
        out, err = proc.communicate(timeout=10)
        raise AssertionError(f"still running 10 s after Ctrl-C; its threads:\n{err}") from None
    assert proc.returncode == 0, err
    assert "stopped after" in out
    assert "Traceback" not in err


def test_bad_settings_exit_2_with_the_key_named():
    proc = subprocess.run(
        [sys.executable, "-m", "groundstation", "sim", "--set", "loss=3"],
        capture_output=True, text=True, timeout=30,
    )
    assert proc.returncode == 2
    assert "loss must be within 0..1" in proc.stderr


def test_busy_port_exits_2_with_a_clear_message():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "groundstation", "sim", "--port", str(port)],
            capture_output=True, text=True, timeout=30,
        )
    finally:
        s.close()
    assert proc.returncode == 2
    assert f"cannot bind 127.0.0.1:{port}" in proc.stderr


def test_in_process_server_serves_cflib():
    from groundstation.sim.config import parse_sim_uri
    from groundstation.sim.udp_server import UdpSimServer

    server = UdpSimServer(parse_sim_uri("sim://x?seed=3")[1], "127.0.0.1", 0)
    server.start()
    try:
        uri = f"udp://127.0.0.1:{server.address[1]}"
        with connected(uri) as scf:
            assert scf.cf.param.get_value("deck.bcFlow2") == "1"
            assert server.vehicle.counters.up_packets > 0
    finally:
        server.stop()
