"""The console shuts down cleanly: no frame draws once the App has stopped running.

Under ``run_test`` (and so in every console test) the App is shut down while its frame timer
may still fire: the screens are pruned while the App's message loop runs on. A frame that
then wrote to the flight screen's event log started the Log's thread worker (its width) on a
Log already unmounted; no unmount cancelled it, and once the Log was detached the worker failed
with NoActiveAppError, which ``run_test`` raises at the end: the teardown error that
tests/tui/test_estop.py's last test (a flight just ended, its notes still to draw) showed now
and then."""

from __future__ import annotations

import pytest

from tests.tui.conftest import SIZE, SteppedSource, begin_stepped_flight, stepped_app

pytestmark = [pytest.mark.asyncio, pytest.mark.timeout(60)]


async def test_a_frame_while_the_app_shuts_down_draws_nothing_and_starts_no_worker():
    source = SteppedSource()
    app = stepped_app(source)
    seen: dict[str, object] = {}
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        begin_stepped_flight(app, source)
        await pilot.pause()
        app.frame()
        screen = app.flight_screen
        assert screen is not None and screen.redraws["events"] > 0  # the log is drawn
        drawn = screen.redraws["events"]
        close_all = app._close_all

        async def a_frame_then_close_all() -> None:
            # run_test's shutdown: the App has stopped running, its screens are not pruned yet
            # and the frame timer fires once more, with an event to draw
            seen["running"] = app.is_running
            assert app.monitor is not None
            app.monitor.note("a note while shutting down")
            source.step()
            before = set(app.workers)
            app.frame()
            seen["events drawn"] = screen.redraws["events"] - drawn
            seen["new workers"] = [w.name for w in app.workers if w not in before]
            await close_all()

        app._close_all = a_frame_then_close_all  # type: ignore[method-assign]
    assert seen == {"running": False, "events drawn": 0, "new workers": []}, seen
