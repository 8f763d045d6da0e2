"""The operator console (Textual): ``groundstation`` or ``groundstation tui [MISSION]``.

The console is a face on a flight that runs in its own process
(:class:`groundstation.flight.process.FlightProcess`); nothing outside this package imports
Textual (tests/tui/test_no_textual_in_the_core.py checks it).
"""

from __future__ import annotations

from pathlib import Path


def run(mission: str | None = None, uri: str | None = None, *, speed: str = "1",
        log_dir: str | Path | None = None, keys: str | Path | None = None) -> int:
    """Run the console until the operator quits; the exit code of the last flight."""
    from groundstation.tui.app import GroundStationApp
    from groundstation.tui.keys import load_keymap
    from groundstation.tui.priority import lower_console_priority

    keymap = load_keymap(keys)  # a bad keymap is refused before anything else happens
    # the flights keep the normal priority (see priority.py); only a console that will run
    # drops its own: an idle-class process that only prints an error could take seconds to
    # exit on a busy machine
    lower_console_priority()
    app = GroundStationApp(mission, uri, speed=speed, log_dir=log_dir, keymap=keymap)
    code = app.run()
    return int(code or 0)
