"""The flight's corrections of the onboard state estimate near and on the wall.

Every correction has one interface, :class:`StateCorrection` (``correct(measured, ctx) ->
Measured``); :class:`StateCorrector` chains them for a tick:

- :class:`Reanchoring` (x, y): range aiding before the wall (:class:`WallAiding`), the touch
  pinned on it, the last correction kept after it;
- :class:`HeightHolding` (z): the height loop's error kept while the down ranger sees the wall
  (:class:`HeightGuard`);
- :class:`FenceView`: the failsafes' view, with the touch height in the pitching stages.

Frames and units: docs/frames.md; the physics behind each: docs/perch-physics.md.
"""

from __future__ import annotations

from groundstation.flight.estimation.context import (
    CorrectionContext,
    EventNote,
    StateCorrection,
)
from groundstation.flight.estimation.fence import FenceView
from groundstation.flight.estimation.height import HeightHolding
from groundstation.flight.estimation.height_guard import HeightGuard, HeightGuardConfig
from groundstation.flight.estimation.reanchor import Reanchoring
from groundstation.flight.estimation.wall_aiding import WallAiding, WallAidingConfig
from groundstation.flight.state import Measured


class StateCorrector:
    """One tick's corrections in order: re-anchoring (x, y), then the height (z); and the
    failsafes' view of the result."""

    def __init__(self, note: EventNote) -> None:
        self.reanchoring = Reanchoring(note)
        self.height = HeightHolding(note)
        self.fence = FenceView()

    def correct(self, measured: Measured, ctx: CorrectionContext) -> Measured:
        """The state the executor and the controllers get."""
        return self.height.correct(self.reanchoring.correct(measured, ctx), ctx)

    def fence_view(self, measured: Measured, ctx: CorrectionContext) -> Measured:
        """The state the failsafes get (of :meth:`correct`'s result)."""
        return self.fence.correct(measured, ctx)


__all__ = [
    "CorrectionContext",
    "EventNote",
    "FenceView",
    "HeightGuard",
    "HeightGuardConfig",
    "HeightHolding",
    "Reanchoring",
    "StateCorrection",
    "StateCorrector",
    "WallAiding",
    "WallAidingConfig",
]
