"""End to end: the console against sim:// flies missions/hover.yaml to completion driven only
by key presses (connect, arm, confirm, then quit), and leaves a complete recording.

The flight runs in lockstep (``speed="max"``): what is under test is the key path and the
console's view of a whole mission, not real-time pacing, and a real-time flight on a loaded
machine may (rightly) trip the link-loss failsafe when the fake's thread is starved. The
real-time console paths (the e-stop under load) are tested in ``test_estop.py``."""

from __future__ import annotations

import pytest

from groundstation.recording import FlightLog
from tests.tui.conftest import SIZE, connect_and_take_off, live_app, wait_until

pytestmark = [pytest.mark.asyncio, pytest.mark.timeout(120)]


async def test_hover_flown_by_keys_leaves_a_complete_recording(tmp_path):
    app = live_app(tmp_path, speed="max")
    async with app.run_test(size=SIZE) as pilot:
        await connect_and_take_off(pilot, app, airborne=False)
        await wait_until(pilot, lambda: app.result is not None, what="the end of the mission")
        result = app.result
        assert result.ok, result.reason
        assert [s.outcome for s in result.steps] == ["complete"] * 3
        assert app.monitor.status.state == "done"
        assert [v.state for v in app.monitor.steps()] == ["done"] * 3
        await pilot.press("q")  # landed: quits at once
        await pilot.pause()
    assert app.return_code == 0
    with FlightLog(result.log_path) as log:
        counts = log.message_counts()
        end = log.metadata()["flight_end"]
        events = [s.data["event"] for s in log.messages("/mission/event")]
        inputs = [s.data["command"] for s in log.messages("/operator/input")]
    assert end["reason"] == "completed" and end["messages_dropped"] == "0"
    assert float(end["duration_s"]) > 10.0
    assert counts["/cf/setpoint"] > 900 and counts["/loop/timing"] > 900  # 10 s at 100 Hz
    assert counts["/cf/pose"] > 900 and counts["/controller/state"] > 900
    assert events.count("start") == 3 and events.count("complete") == 3 and "done" in events
    assert "start" in inputs  # the operator's arm went through the console
