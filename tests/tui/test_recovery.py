"""Fly again without a power cycle, from the console: the real App at 80×24 against the fake
Crazyflie of ``groundstation sim`` over udp:// (a process of its own that outlives each flight
process, as a real drone does: what a flight leaves behind, the next connection finds).

One sequence, in real time: connect (the header shows the firmware read after the
preflight), take off, e-stop (the recovery is offered); a new connection finds the vehicle
locked (the preflight refuses; the recovery is offered); ``b`` recovers it and the preflight
passes; fly again, land by abort (the recovery is offered: the e-stop watchdog latches).
The key's rules (refused while flying, the e-stop untouched by it, the options it reconnects
with) on the stepped source: no flight process."""

from __future__ import annotations

import multiprocessing as mp
from dataclasses import replace

import pytest

from groundstation.flight.status import FlightResult
from groundstation.tui.app import GroundStationApp
from groundstation.tui.priority import flight_start_method
from tests.conftest import free_udp_port, with_link_margin
from tests.tui.conftest import (
    HOVER,
    ROOT,
    SteppedSource,
    begin_stepped_flight,
    connect_and_take_off,
    wait_until,
)

pytestmark = [pytest.mark.asyncio, pytest.mark.timeout(120)]

SMALL = (80, 24)


def _serve(port: int, bound: object) -> None:
    from groundstation.sim.config import from_mapping
    from groundstation.sim.udp_server import UdpSimServer

    server = UdpSimServer(from_mapping({"seed": 2}), "127.0.0.1", port)
    bound.set()  # type: ignore[attr-defined]
    server.serve_forever()


@pytest.fixture
def udp_fake():
    """``groundstation sim``'s server in a process of its own (forked from the fork server,
    which has the simulator imported: ready in a fraction of a second); yields its URI."""
    port = free_udp_port()
    ctx = mp.get_context(flight_start_method())
    bound = ctx.Event()
    proc = ctx.Process(target=_serve, args=(port, bound), daemon=True)
    proc.start()
    assert bound.wait(60), "the fake's server did not start"
    try:
        yield f"udp://127.0.0.1:{port}"
    finally:
        proc.terminate()
        proc.join(5)


def _events(app: GroundStationApp) -> list[str]:
    return list(app.flight_screen.query_one("#events").lines)


def _header(app: GroundStationApp) -> str:
    return str(app.flight_screen.query_one("#flight-header").render())


async def _offered(pilot, app: GroundStationApp, why: str) -> None:
    """The ended flight offers the recovery, for ``why``: the button, the header, the log."""
    assert app.recovery_reason() == why, (app.recovery_reason(), app.result.reason)
    button = app.screen.query_one("#recover-button")
    await wait_until(pilot, lambda: button.display, 5, "the recovery button")
    assert app.screen.region.contains_region(button.region)  # on screen at 80×24
    await wait_until(pilot, lambda: "b: recover" in _header(app), 5, "the header's offer")
    await wait_until(pilot, lambda: any(f"{why}: b recovers it" in ln for ln in _events(app)),
                     5, "the event log's line")


async def test_recover_after_the_flight_and_fly_again(tmp_path, udp_fake):
    app = GroundStationApp(str(with_link_margin(HOVER, tmp_path)), udp_fake, log_dir=tmp_path)
    async with app.run_test(size=SMALL) as pilot:
        await connect_and_take_off(pilot, app)
        await wait_until(pilot, lambda: app.firmware, 10, "the firmware")
        assert "on " in app.firmware and "CRTP protocol" in app.firmware, app.firmware
        await wait_until(pilot, lambda: " fw " in _header(app), 5, "the header's firmware")
        assert not app.screen.query_one("#recover-button").display  # flying: not offered

        await pilot.press("f12")  # the e-stop path is the usual one, recovery or not
        await wait_until(pilot, lambda: app.result is not None, what="the e-stop's result")
        assert app.result.reason.startswith("emergency stop"), app.result.reason
        await _offered(pilot, app, "the emergency stop locked the Crazyflie")

        await pilot.press("n")  # a new connection, without recovery, finds it locked
        await pilot.pause()
        await pilot.press("ctrl+g")
        await wait_until(pilot, lambda: app.result is not None, 30, "the refusal")
        assert "locked" in app.result.reason and "preflight" in app.result.reason, \
            app.result.reason
        await _offered(pilot, app, "the preflight found the Crazyflie locked")

        first = app.flight
        await pilot.click("#recover-button")
        assert app.flight is not first  # a new flight process, for the same mission and URI
        await wait_until(pilot, lambda: app.flight_state() == "ready", 30, "ready after it")
        await wait_until(pilot, lambda: any(
            "recovery: crash recovery or a reboot, then a fresh preflight" in line
            for line in _events(app)), 5, "the recovery's line")
        assert not app.screen.query_one("#recover-button").display

        await pilot.press("s")
        await pilot.pause()
        await pilot.press("y")
        await wait_until(pilot, lambda: app.monitor.status.pos_m[2] > 0.1, what="airborne")
        await pilot.press("a")  # land now: the flight ends on the ground, fed until then
        await wait_until(pilot, lambda: app.result is not None, what="the landing")
        assert app.result.estop is None, app.result.reason
        await _offered(pilot, app, "the e-stop watchdog latched when the flight stopped "
                                   "feeding it")
        await pilot.press("q")  # landed: quits at once
        await wait_until(pilot, lambda: not app.is_running, 20, "the exit")


async def test_the_recovery_key_waits_for_the_end_and_never_for_the_estop():
    source, again = SteppedSource(), SteppedSource()
    again._status = replace(again._status, state="connecting", message="connecting")
    started: list[dict] = []

    def factory(_path: str, options: dict) -> SteppedSource:
        started.append(options)
        return (source, again)[len(started) - 1]

    app = GroundStationApp(str(HOVER.relative_to(ROOT)), "udp://127.0.0.1:19850", frame_hz=0,
                           clock=source.now, flight_factory=factory, cursor_blink=False)
    async with app.run_test(size=SMALL) as pilot:
        await pilot.pause()
        begin_stepped_flight(app, source)
        await pilot.pause()
        app.flight_screen.action_start()
        await pilot.pause()
        await pilot.press("y")
        for _ in range(20):
            source.step()
            app.frame()
        await pilot.press("b")  # flying: refused, nothing started
        assert len(started) == 1 and app.recovery_reason() is None
        await pilot.press("f12")
        assert source.estops == [("operator (key)", "ui")] * 2  # the fast path, then the action
        source.result = FlightResult(ok=False, exit_code=1, reason="emergency stop: operator",
                                     estop={"source": "ui"}, loop={"ticks": 100})
        app.frame()
        await pilot.press("b")
        await pilot.pause()
        assert len(started) == 2 and started[1]["reboot"] is True
        assert {k: v for k, v in started[1].items() if k != "reboot"} == \
            {k: v for k, v in started[0].items() if k != "reboot"}
        assert app.recovering and app.result is None
        app.frame()
        assert "RECOVERING" in str(app.flight_screen.query_one("#flight-header").render())
