"""The console's cost, counted rather than timed (a loaded machine cannot fail these): how
many panel redraws a run of status updates causes, and that an e-stop key stops the motors
while the event loop is busy (a long redraw) rather than after it."""

from __future__ import annotations

import threading
import time

import pytest
from textual import events

from groundstation.tui.redraw import PHASES, due
from tests.tui.conftest import SIZE, SteppedSource, begin_stepped_flight, stepped_app

pytestmark = pytest.mark.timeout(60)

FRAMES = 60
NUMBER_PANELS = ("health", "telemetry", "steps", "controller")


async def _flying(pilot, app, source) -> None:
    await pilot.pause()
    begin_stepped_flight(app, source)
    await pilot.pause()
    app.send_command("start")
    for _ in range(5):
        source.step()
        app.frame()
    await pilot.pause()


def test_each_part_is_due_once_a_cycle_and_no_frame_draws_the_whole_screen():
    frames = [due(i) for i in range(PHASES * 10)]
    for part in ("left", "right", "plots"):
        assert sum(getattr(d, part) for d in frames) == 10, part
    assert all(d.header for d in frames)
    assert not any(d.left + d.right + d.plots > 1 for d in frames)
    assert all(d.left and d.right and d.header for d in (due(i, staggered=False)
                                                         for i in range(9)))


@pytest.mark.asyncio
async def test_status_updates_redraw_each_panel_at_most_once_a_cycle():
    source = SteppedSource()
    app = stepped_app(source, staggered=True)
    async with app.run_test(size=SIZE) as pilot:
        await _flying(pilot, app, source)
        screen = app.flight_screen
        screen.redraws.clear()
        for _ in range(FRAMES):  # a new status every frame: every number moves
            source.step()
            app.frame()
        await pilot.pause()
        budget = FRAMES // PHASES + 1
        for part in (*NUMBER_PANELS, "plots"):
            assert 0 < screen.redraws[part] <= budget, (part, screen.redraws)
        assert screen.redraws["flight-header"] <= FRAMES
        total = sum(screen.redraws[p] for p in (*NUMBER_PANELS, "plots", "flight-header"))
        assert total <= FRAMES + 5 * budget, screen.redraws


@pytest.mark.asyncio
async def test_an_unchanged_status_redraws_nothing():
    source = SteppedSource()
    app = stepped_app(source, staggered=True)
    async with app.run_test(size=SIZE) as pilot:
        await _flying(pilot, app, source)
        screen = app.flight_screen
        for _ in range(PHASES):  # every part drawn once with the current status
            app.frame()
        screen.redraws.clear()
        for _ in range(FRAMES):  # the same status read again and again
            app.frame()
        await pilot.pause()
        assert sum(screen.redraws.values()) == 0, screen.redraws


@pytest.mark.asyncio
async def test_the_estop_key_stops_the_motors_while_the_event_loop_is_busy():
    source = SteppedSource()
    app = stepped_app(source)
    async with app.run_test(size=SIZE) as pilot:
        await _flying(pilot, app, source)
        # the terminal driver's input thread hands the key over while the loop is stuck in
        # a (here: simulated, 0.2 s) redraw
        key = threading.Thread(target=app.post_message, args=(events.Key("f12", None),))
        key.start()
        key.join()
        time.sleep(0.2)  # the loop still blocked: nothing queued has run
        assert source.estops == [("operator (key)", "ui")]
        assert app.estops_sent == 0
        await pilot.pause()  # the binding's action then gives the feedback (and repeats
        await pilot.pause()  # the idempotent stop: the event first, as ever)
        assert app.estops_sent == 1
        assert source.estops == [("operator (key)", "ui")] * 2


@pytest.mark.asyncio
async def test_a_remapped_estop_key_takes_the_fast_path_and_the_old_one_does_not():
    source = SteppedSource()
    app = stepped_app(source, keymap={"estop": "f10"})
    async with app.run_test(size=SIZE) as pilot:
        await _flying(pilot, app, source)
        assert app.estop_keys == {"f10"}
        app.post_message(events.Key("f12", None))
        assert source.estops == []
        app.post_message(events.Key("f10", None))
        assert source.estops == [("operator (key)", "ui")]
