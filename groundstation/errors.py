"""The exit codes of every ``groundstation`` command and the error a flight fails to start with.

One definition for the command line (:mod:`groundstation.cli`) and the flight
(:mod:`groundstation.flight`), so that a script can tell a bad input from a failed flight
whichever path reported it (docs/architecture.md, the CLI).
"""

from __future__ import annotations

from typing import Final

EXIT_OK: Final = 0
"""The command did what it was asked (a flight: the mission completed)."""
EXIT_FAILED: Final = 1
"""It ran and failed: a flight that aborted, failed its criteria or was e-stopped; a review
of a flight that did not hold; no link; a failed preflight."""
EXIT_BAD_INPUT: Final = 2
"""It could not run: an unreadable or invalid mission, file or option."""


class FlightError(Exception):
    """A flight that could not start: bad input, no link, preflight failure.

    ``str(exc)`` is the one-line reason; ``exit_code`` is one of the ``EXIT_*`` codes above;
    ``lines`` are the preflight's report lines when the preflight failed (else empty).
    """

    def __init__(self, message: str, exit_code: int = EXIT_FAILED,
                 lines: list[str] | None = None) -> None:
        super().__init__(message)
        self.exit_code = exit_code
        self.lines = lines or []
