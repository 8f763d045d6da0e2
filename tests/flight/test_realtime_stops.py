"""The emergency stop and the watchdog in real time, against a fake that outlives the flight.

These run on the wall clock on a shared machine, so their margins are generous: the missions
fly with the loaded-machine link margin (:func:`tests.conftest.with_link_margin`), and the
figures measured are printed (``-s``) for bench/RESULTS.md.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest

from controllers import make_controller
from groundstation.flight.process import FlightProcess
from groundstation.flight.session import FlightOptions, FlightSession
from groundstation.mission import loader
from groundstation.sim.config import from_mapping
from groundstation.sim.firmware.supervisor import SupervisorState
from groundstation.sim.udp_server import UdpSimServer
from tests.conftest import free_udp_port, with_link_margin
from tests.flight.conftest import MISSIONS

HOVER = MISSIONS / "hover.yaml"


@pytest.fixture
def udp_fake():
    """The fake served over UDP from this test process, so the test sees its motors."""
    server = UdpSimServer(from_mapping({"profile": "cf21", "seed": 4}), "127.0.0.1",
                          free_udp_port())
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    time.sleep(0.05)
    host, port = server.address
    yield server, f"udp://{host}:{port}"
    server._stop.set()
    thread.join(5)


def _wait_flying(proc: FlightProcess, vehicle, min_t_s: float = 1.5, timeout_s: float = 40.0):
    """The flight's published state once it is flying, ``min_t_s`` into the mission and
    above 0.3 m (climbing to the hover's 0.5 m)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        _, st = proc.status()
        if st is not None and st.state == "flying" and st.t_s > min_t_s \
                and vehicle.truth().z_m > 0.3:
            return st
        res = proc.poll_result(0.02)
        assert res is None, res.reason
    raise AssertionError("the flight never got airborne")


def _until_locked(vehicle, timeout_s: float) -> float:
    t0 = time.perf_counter()
    while vehicle.supervisor.state != SupervisorState.LOCKED:
        if time.perf_counter() - t0 > timeout_s:
            break
        time.sleep(0.0002)
    return time.perf_counter() - t0


def test_sigint_sends_the_stop_at_once_and_the_motors_stop(udp_fake, tmp_path):
    server, uri = udp_fake
    v = server.vehicle
    mission = with_link_margin(HOVER, tmp_path)
    with FlightProcess(mission, {"uri": uri, "log_dir": str(tmp_path)}) as proc:
        _wait_flying(proc, v)
        os.kill(proc.process.pid, signal.SIGINT)
        latency_s = _until_locked(v, 1.0)
        result = proc.wait(20)
    print(f"SIGINT -> stop packet at the fake: {latency_s * 1000:.2f} ms")
    assert latency_s < 0.020
    time.sleep(0.1)
    assert max(v.truth().motor_thrust_n) < 0.01
    assert result.estop is not None and result.estop["source"] == "SIGINT"
    assert result.exit_code == 1


def test_the_fakes_motors_stop_within_1_1s_after_the_flight_process_is_killed(udp_fake,
                                                                             tmp_path):
    server, uri = udp_fake
    v = server.vehicle
    mission = with_link_margin(HOVER, tmp_path)
    with FlightProcess(mission, {"uri": uri, "log_dir": str(tmp_path)}) as proc:
        _wait_flying(proc, v)
        proc.kill()
        stop_s = _until_locked(v, 3.0)
    print(f"SIGKILL -> motors stopped by the e-stop watchdog after {stop_s * 1000:.0f} ms")
    assert stop_s <= 1.1
    assert "watchdog" in v.supervisor.lock_reason
    leftovers = list(Path(tmp_path).glob("*.mcap.part"))
    assert leftovers  # the killed flight's recording waits for `groundstation recover`


class _Stalling:
    """A real controller that hangs for 2 s once, mid-flight."""

    def __init__(self, inner, stall_at_s: float, event: threading.Event):
        self.inner, self.stall_at_s, self.event = inner, stall_at_s, event
        self.name = inner.name
        self.stalled = False

    def reset(self):
        self.inner.reset()

    def internals(self):
        return self.inner.internals()

    def update(self, state, reference, dt_s):
        if not self.stalled and state.t_s > self.stall_at_s:
            self.stalled = True
            self.event.set()
            time.sleep(2.0)
        return self.inner.update(state, reference, dt_s)


def test_a_stalled_controller_does_not_delay_the_emergency_stop(tmp_path):
    mission = loader.load(with_link_margin(HOVER, tmp_path))
    stalled = threading.Event()

    def factory(kind, cfg, model):
        return _Stalling(make_controller(kind, cfg, model), 1.5, stalled)  # in the climb

    session = FlightSession(mission, FlightOptions(speed=1, log_dir=str(tmp_path),
                                                   controller_factory=factory))
    runner = threading.Thread(target=session.run)
    runner.start()
    assert stalled.wait(30)
    time.sleep(0.2)  # the loop is stuck inside the controller now
    v = session.vehicle
    session.estop("test", "test")
    latency_s = _until_locked(v, 1.0)
    runner.join(10)
    print(f"e-stop with the controller stalled: {latency_s * 1000:.2f} ms to the fake")
    assert latency_s < 0.05
    assert session.estop_info is not None
