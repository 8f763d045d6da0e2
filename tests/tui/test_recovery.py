"""Fly again without a power cycle, from the console: the real App at 80×24 against a fake
Crazyflie over udp:// (the fake outlives each flight process, as a real drone does, so what a
flight leaves behind, the next connection finds).

One real-time flight on one fake: connect (the header shows the firmware read after the
preflight), take off, e-stop (the supervisor locks), click the recovery button (a new flight
process reboots the fake, connects and runs the preflight), fly again, land by abort (the
e-stop watchdog latches once the feeding stops), press ``b``: the vehicle is recovered again
and the preflight passes."""

from __future__ import annotations

import threading

import pytest

from groundstation.sim.config import from_mapping
from groundstation.sim.firmware.supervisor import SupervisorState
from groundstation.sim.udp_server import UdpSimServer
from groundstation.tui.app import GroundStationApp
from tests.conftest import free_udp_port, with_link_margin
from tests.tui.conftest import HOVER, connect_and_take_off, wait_until

pytestmark = [pytest.mark.asyncio, pytest.mark.timeout(120)]

SMALL = (80, 24)


@pytest.fixture
def udp_fake():
    server = UdpSimServer(from_mapping({"profile": "paper", "seed": 0, "wall_x": 1.06}),
                          "127.0.0.1", free_udp_port())
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    host, port = server.address
    try:
        yield server, f"udp://{host}:{port}"
    finally:
        server._stop.set()
        thread.join(5)


def _header(app: GroundStationApp) -> str:
    return str(app.flight_screen.query_one("#flight-header").render())


async def test_recover_after_the_flight_and_fly_again(tmp_path, udp_fake):
    server, uri = udp_fake
    v = server.vehicle
    app = GroundStationApp(str(with_link_margin(HOVER, tmp_path)), uri, log_dir=tmp_path)
    async with app.run_test(size=SMALL) as pilot:
        await connect_and_take_off(pilot, app)
        await wait_until(pilot, lambda: app.firmware, 10, "the firmware")
        assert "on " in app.firmware and "CRTP protocol" in app.firmware, app.firmware
        await wait_until(pilot, lambda: " fw " in _header(app), 5, "the header's firmware")
        button = app.screen.query_one("#recover-button")
        assert not button.display  # flying: no recovery on offer

        await pilot.press("f12")  # the e-stop path is the usual one, recovery or not
        await wait_until(pilot, lambda: app.result is not None, what="the e-stop's result")
        assert app.result.reason.startswith("emergency stop"), app.result.reason
        assert v.supervisor.state == SupervisorState.LOCKED
        assert app.recovery_reason() == "the emergency stop locked the Crazyflie"
        await wait_until(pilot, lambda: button.display, 5, "the recovery button")
        assert "b: recover" in _header(app)

        first = app.flight
        await pilot.click("#recover-button")  # reachable at 80×24
        assert app.flight is not first and app.recovering
        await wait_until(pilot, lambda: app.flight_state() == "ready", 30, "ready after it")
        assert v.supervisor.state != SupervisorState.LOCKED
        assert not app.screen.query_one("#recover-button").display

        await pilot.press("s")
        await pilot.pause()
        await pilot.press("y")
        await wait_until(pilot, lambda: app.monitor.status.pos_m[2] > 0.1, what="airborne")
        await pilot.press("a")  # land now: the flight ends on the ground, fed until then
        await wait_until(pilot, lambda: app.result is not None, what="the landing")
        assert app.result.estop is None, app.result.reason
        assert app.recovery_reason() == ("the e-stop watchdog latched when the flight "
                                         "stopped feeding it")
        await wait_until(pilot, lambda: v.supervisor.state == SupervisorState.LOCKED, 5,
                         "the watchdog's lock")

        await pilot.press("b")
        await wait_until(pilot, lambda: app.flight_state() == "ready", 30, "ready again")
        assert v.supervisor.state != SupervisorState.LOCKED
        await pilot.press("q")  # on the ground, connected: quits at once
        await wait_until(pilot, lambda: app.result is not None or not app.is_running, 20)
