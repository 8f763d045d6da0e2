"""The console's screens: connect, flight, Crazyflie, review, and the confirmations."""

from __future__ import annotations

from textual.screen import Screen
from textual.widgets import Input


def apply_cursor_blink(screen: Screen[object]) -> None:
    """Snapshot tests turn the cursor blink off (``GroundStationApp(cursor_blink=False)``)."""
    if not getattr(screen.app, "cursor_blink", True):
        for inp in screen.query(Input):
            inp.cursor_blink = False
