"""Which parts of the flight screen a frame redraws: a rate a person can read, and the work
spread over the frames so that no frame is a full-screen redraw.

The frame tick runs at ``FRAME_HZ`` (the status read, the heartbeat, the replies). Each part
of the screen is due on some frames only, and a due part is redrawn only if what it shows
changed (``FlightScreen.show``). The numbers panels and the traces each refresh at 5 Hz, on
different frames: a redraw of a tall panel costs Textual in proportion to its lines, whatever
they hold, so one frame draws at most a third of the screen and a key press never waits behind
more than that (the e-stop is handled between frames). The header (the flight's state and
clock) is due every frame: a state change shows within one frame.
"""

from __future__ import annotations

from dataclasses import dataclass

FRAME_HZ = 15.0
"""The App's frame tick: status read, UI heartbeat, replies drained."""
PHASES = 3
"""Frames in one redraw cycle: the left numbers, the right numbers and the traces each get
one of them (5 Hz at 15 Hz)."""
PLOT_EVERY = PHASES
"""Frames between trace redraws."""
LOG_EVERY = 4
"""Frames between event-log batches (about 4 Hz)."""


@dataclass(frozen=True)
class Due:
    """The parts of the flight screen a frame may redraw."""

    header: bool
    left: bool
    """health and telemetry."""
    right: bool
    """the mission's steps and the controller."""
    plots: bool
    log: bool


def due(frame: int, staggered: bool = True) -> Due:
    """The parts due on frame number ``frame``. Unstaggered (a stepped test source drives the
    frames by hand): every part on every frame, the traces on every ``PLOT_EVERY``-th."""
    plots = frame % PLOT_EVERY == 0
    if not staggered:
        return Due(header=True, left=True, right=True, plots=plots, log=True)
    phase = frame % PHASES
    return Due(header=True, left=phase == 1, right=phase == 2, plots=plots,
               log=frame % LOG_EVERY == 0)
