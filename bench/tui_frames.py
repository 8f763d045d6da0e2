"""The console's drawing cost per frame, counted in CPU time (so a loaded machine changes it
little): the real App headless at 140×44 on the tests' stepped source (no flight process),
one new status per frame, frames at 15 Hz.

    uv run python bench/tui_frames.py [--frames 150]

Prints the console's CPU per frame and per second of flying, and the CPU each widget's
redraw took per frame (Textual's ``StylesCache.render_widget``, thread time). Run from
another tree to compare (``cd ../base && uv run python ../tui/bench/tui_frames.py``).
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import inspect
import os
import sys
import time
from pathlib import Path

from textual._styles_cache import StylesCache

sys.path.insert(0, os.getcwd())  # the tree under test's tests/ (its stepped source)
from tests.tui.conftest import SIZE, SteppedSource, begin_stepped_flight, stepped_app

FRAME_HZ = 15.0
WARM_UP_FRAMES = 5
cost: collections.Counter[str] = collections.Counter()
_render_widget = StylesCache.render_widget


def _timed(self, widget, crop):  # type: ignore[no-untyped-def]
    t0 = time.thread_time()
    try:
        return _render_widget(self, widget, crop)
    finally:
        cost[widget.id or type(widget).__name__] += time.thread_time() - t0


async def run(frames: int) -> None:
    StylesCache.render_widget = _timed  # type: ignore[method-assign]
    source = SteppedSource()
    from groundstation.tui.app import GroundStationApp
    staggered = "staggered" in inspect.signature(GroundStationApp.__init__).parameters
    app = stepped_app(source, staggered=True) if staggered else stepped_app(source)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        begin_stepped_flight(app, source)
        await pilot.pause()
        app.send_command("start")
        for _ in range(WARM_UP_FRAMES):
            source.step()
            app.frame()
            await pilot.pause(1 / FRAME_HZ)
        cost.clear()
        cpu0, wall0 = time.process_time(), time.monotonic()
        for _ in range(frames):
            source.step()
            app.frame()
            await asyncio.sleep(1 / FRAME_HZ)
        cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
    print(f"{Path.cwd().name}: {frames} frames: console CPU {1000 * cpu / frames:.2f} ms a frame "
          f"= {100 * cpu * FRAME_HZ / frames:.0f} % of a core at {FRAME_HZ:.0f} Hz "
          f"(load average {os.getloadavg()[0]:.1f}, {wall:.1f} s wall)")
    print("  redraw CPU ms a frame: " + ", ".join(
        f"{k} {1000 * v / frames:.2f}" for k, v in cost.most_common(8)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=150)
    asyncio.run(run(ap.parse_args().frames))


if __name__ == "__main__":
    main()
