"""The emergency stop reaches the real flight (sim://, its own process) from every UI state:
focus in an input, a modal open, the command palette open, another screen pushed; from the
on-screen button too. The figure checked: the flight's result is the e-stop, sent within
250 ms of the key (the bench measures it properly: bench/tui_estop.py).

Each e-stop ends its flight, so each UI state in the air takes a flight of its own; the two
tests on the ground share one connection (``on_the_ground``, module-scoped): the Crazyflie
screen's round trip first, then the button's e-stop, which ends it."""

from __future__ import annotations

import pytest
import pytest_asyncio
from textual.command import CommandPalette
from textual.widgets import Input

from groundstation.tui.screens.crazyflie import CrazyflieScreen
from groundstation.tui.screens.modals import ConfirmModal
from groundstation.tui.screens.review import ReviewScreen
from tests.tui.conftest import SIZE, connect_and_take_off, live_app, wait_until

pytestmark = [pytest.mark.asyncio, pytest.mark.timeout(120)]


async def _assert_stopped(pilot, app) -> None:
    await wait_until(pilot, lambda: app.result is not None, what="the flight's result")
    r = app.result
    assert r.estop is not None, r.reason
    assert r.reason.startswith("emergency stop"), r.reason
    assert r.estop["latency_ms"] < 250.0
    # the why travels with the event (shared memory), not later on the pipe
    assert r.estop["source"] == "ui" and r.estop["reason"].startswith("operator ("), r.estop


async def test_estop_with_the_focus_in_an_input(tmp_path):
    app = live_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await connect_and_take_off(pilot, app)
        await pilot.press("f3")  # the Crazyflie screen: type into its search box
        await pilot.pause()
        search = app.screen.query_one("#param-search", Input)
        search.focus()
        await pilot.press("s", "t", "a", "b")
        assert search.value == "stab" and app.focused is search
        await pilot.press("f12")
        await _assert_stopped(pilot, app)


async def test_estop_with_a_modal_open(tmp_path):
    app = live_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await connect_and_take_off(pilot, app)
        await pilot.press("q")  # quit while flying asks first
        await pilot.pause()
        assert isinstance(app.screen, ConfirmModal)
        await pilot.press("ctrl+e")
        await _assert_stopped(pilot, app)


async def test_estop_with_the_command_palette_open(tmp_path):
    app = live_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await connect_and_take_off(pilot, app)
        await pilot.press("ctrl+p")
        await pilot.pause()
        assert isinstance(app.screen, CommandPalette)
        await pilot.press("h", "o")  # typing in the palette's input
        await pilot.press("f12")
        await _assert_stopped(pilot, app)


async def test_estop_with_another_screen_pushed(tmp_path):
    app = live_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await connect_and_take_off(pilot, app)
        await pilot.press("f4")
        await pilot.pause()
        assert isinstance(app.screen, ReviewScreen)
        await pilot.press("ctrl+e")
        await _assert_stopped(pilot, app)


@pytest_asyncio.fixture(scope="module", loop_scope="module")
async def on_the_ground(tmp_path_factory):
    """One App connected to one flight on the ground (ready, not armed), for the module."""
    app = live_app(tmp_path_factory.mktemp("ground"))
    async with app.run_test(size=SIZE) as pilot:
        await connect_and_take_off(pilot, app, fly=False)
        yield app, pilot


@pytest.mark.asyncio(loop_scope="module")
async def test_the_crazyflie_screen_lists_and_sets_params_through_the_flight(on_the_ground):
    app, pilot = on_the_ground
    assert app.flight_state() == "ready"
    await pilot.press("f3")
    screen = app.screen
    assert isinstance(screen, CrazyflieScreen)
    await wait_until(pilot, lambda: screen.params and screen.log_toc, 15, "the TOCs")
    names = {r["name"] for r in screen.params}
    assert {"stabilizer.controller", "sim.lossUp"} <= names
    assert any(r["name"] == "stateEstimate.z" for r in screen.log_toc)
    screen.query_one("#param-search", Input).focus()
    await pilot.press(*"sim.lossup")
    table = screen.query_one("#param-table")
    assert table.row_count == 1
    table.focus()
    await pilot.press("enter")  # the value dialog
    await pilot.pause()
    value = app.screen.query_one("#param-value", Input)
    value.value = ""
    await pilot.press(*"0.25", "enter")
    await pilot.pause()
    assert isinstance(app.screen, ConfirmModal)
    await pilot.press("y")
    await wait_until(pilot, lambda: next(r for r in screen.params
                                         if r["name"] == "sim.lossUp")["value"]
                     .startswith("0.25"), 10, "the echo")
    await pilot.press("escape")  # back to the flight screen, still connected


@pytest.mark.asyncio(loop_scope="module")
async def test_estop_button_on_the_flight_screen(on_the_ground):
    app, pilot = on_the_ground
    assert app.flight_state() == "ready"  # on the ground, connected
    await pilot.click("#estop-button")
    await _assert_stopped(pilot, app)
    assert app.result.estop["source"] == "ui"
