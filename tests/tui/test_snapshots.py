"""SVG snapshots of the connect, flight and review screens (140×44, cursor blink off), and of
the connect and flight screens at 80×24 (the smallest terminal the console is laid out for:
Connect, the mission list and the e-stop on screen without scrolling), fed by a stepped
source: no flight process, no clock, the same pixels every run.

Regenerate after a deliberate change with ``uv run pytest tests/tui/test_snapshots.py
--snapshot-update`` and look at the SVGs before committing them."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.flight.status import FlightResult
from groundstation.tui.recording_summary import RecordingSummary
from groundstation.tui.screens.review import ReviewScreen
from tests.tui.conftest import ROOT, SIZE, SteppedSource, begin_stepped_flight, stepped_app

SMALL = (80, 24)


@pytest.fixture
def in_repo(monkeypatch):
    monkeypatch.chdir(ROOT)  # the screens show relative paths (missions/, logs/)


def test_connect_screen(snap_compare, in_repo):
    app = stepped_app(SteppedSource())
    assert snap_compare(app, terminal_size=SIZE)


async def _fly_to_mid_hover(pilot, app, source) -> None:
    await pilot.pause()
    begin_stepped_flight(app, source)
    await pilot.pause()
    for _ in range(10):
        source.step()
        app.frame()
    app.flight_screen.action_start()
    await pilot.pause()
    await pilot.press("y")
    for _ in range(90):  # 4.5 s of mission time: the hover step, a third through
        source.step()
        app.frame()
    await pilot.pause()


def test_flight_screen_mid_hover(snap_compare, in_repo):
    source = SteppedSource()
    app = stepped_app(source)

    async def run_before(pilot) -> None:
        await _fly_to_mid_hover(pilot, app, source)

    assert snap_compare(app, terminal_size=SIZE, run_before=run_before)
    assert source.commands == ["start"]
    assert app.firmware == SteppedSource.FIRMWARE  # asked once the flight was ready


def test_connect_screen_at_80x24(snap_compare, in_repo):
    app = stepped_app(SteppedSource())

    async def run_before(pilot) -> None:
        await pilot.pause()
        screen = app.screen.region
        for wid in ("#connect", "#missions", "#uri", "#mission-path"):
            assert screen.contains_region(app.screen.query_one(wid).region), wid
        assert app.screen.query_one("#missions").option_count >= 3

    assert snap_compare(app, terminal_size=SMALL, run_before=run_before)


def test_flight_screen_at_80x24_after_an_estop_offers_the_recovery(snap_compare, in_repo):
    source = SteppedSource()
    app = stepped_app(source)

    async def run_before(pilot) -> None:
        await _fly_to_mid_hover(pilot, app, source)
        source.result = FlightResult(
            ok=False, exit_code=1, reason="emergency stop: operator (key)", mission="hover",
            estop={"source": "ui", "reason": "operator (key)", "latency_ms": 3.1},
            loop={"ticks": 455})
        app.frame()
        await pilot.pause()
        screen = app.screen.region
        for wid in ("#estop-button", "#recover-button", "#health", "#steps"):
            assert screen.contains_region(app.screen.query_one(wid).region), wid

    assert snap_compare(app, terminal_size=SMALL, run_before=run_before)
    assert app.recovery_reason() == "the emergency stop locked the Crazyflie"


def _summary() -> RecordingSummary:
    t = np.linspace(0.0, 10.0, 400)
    z_ref = np.clip(np.minimum(t / 4.0, 0.5), 0.0, 0.5) * (t < 7) + \
        np.clip(0.5 * (1 - (t - 7) / 3), 0, 0.5) * (t >= 7)
    return RecordingSummary(
        path="logs/2026-12-12T08-00-49_hover.mcap", mission="hover",
        start_utc="2026-12-12T08:00:49Z", outcome="completed: mission complete",
        duration_s=10.4, messages=10222, dropped=0, topics={"/cf/setpoint": 1002},
        phases=["  0.1 s  1:takeoff start", "  2.1 s  1:takeoff complete",
                "  2.1 s  2:hover start", "  7.1 s  2:hover complete", "  7.1 s  3:land start",
                " 10.1 s  3:land complete", " 10.1 s  3:land done (ok)"],
        events=[],
        series={"t": t, "z": z_ref - 0.01 * np.sin(t), "z_ref": z_ref,
                "x": 0.02 * np.sin(1.3 * t), "x_ref": 0 * t,
                "pitch": 1.5 * np.sin(2.1 * t), "pitch_ref": 0 * t})


def test_review_screen(snap_compare, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "logs").mkdir()
    app = stepped_app(SteppedSource(), log_dir="logs")

    async def run_before(pilot) -> None:
        await pilot.pause()
        await pilot.press("f4")
        await pilot.pause()
        screen = app.screen
        assert isinstance(screen, ReviewScreen)
        screen.show(_summary())
        await pilot.pause()

    assert snap_compare(app, terminal_size=SIZE, run_before=run_before)
