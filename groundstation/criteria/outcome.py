"""How a mission step ended, as the flight's result and the recording's review report it.

A :class:`enum.StrEnum`: a member equals and prints as the text of the mission event that
ended the step (``complete``, ``guard``, ``timeout``, ``abort``, ``skipped``) or as the text
for a step that did not end (``running``, ``interrupted``, ``not reached``).
"""

from __future__ import annotations

from enum import StrEnum


class StepOutcome(StrEnum):
    COMPLETE = "complete"
    """Its completion condition held."""
    GUARD = "guard"
    """It ended on its guard (e.g. a hover that ends when the wall is in range)."""
    TIMEOUT = "timeout"
    """It ran out of time."""
    ABORT = "abort"
    """The mission was aborted during it."""
    SKIPPED = "skipped"
    """The mission skipped it."""
    RUNNING = "running"
    """Recording only: it started and no event ended it."""
    INTERRUPTED = "interrupted"
    """Flight result only: it started and the flight ended before it did."""
    NOT_REACHED = "not reached"
    """Flight result only: it never started."""

    @property
    def ok(self) -> bool:
        """The step ended as it should (complete, or on its guard)."""
        return self in _OK


_OK = frozenset({StepOutcome.COMPLETE, StepOutcome.GUARD})
