"""The flight's corrections of the onboard state estimate near and on the wall.

Every correction has one interface, :class:`StateCorrection` (``correct(measured, ctx) ->
Measured``); :class:`StateCorrector` chains them for a tick:

- :class:`Bridging` (x, y, z and their velocities): the onboard estimate's jump when the
  down ranger reads the wall, bridged on the host (:class:`EstimateBridge`), first, so that
  the others see a whole estimate;
- :class:`Reanchoring` (x, y): range aiding before the wall (:class:`WallAiding`), the touch
  pinned on it, the last correction kept after it;
- :class:`FenceView`: the failsafes' view, with the touch height in the pitching stages.

Frames and units: docs/frames.md; the physics behind each: docs/perch-physics.md.
"""

from __future__ import annotations

from groundstation.flight.estimation.bridge import BridgeConfig, Bridging, EstimateBridge
from groundstation.flight.estimation.context import (
    CorrectionContext,
    EventNote,
    StateCorrection,
)
from groundstation.flight.estimation.fence import FenceView
from groundstation.flight.estimation.reanchor import Reanchoring
from groundstation.flight.estimation.wall_aiding import WallAiding, WallAidingConfig
from groundstation.flight.state import Measured, measure
from groundstation.flight.telemetry_store import TelemetrySnapshot


class StateCorrector:
    """One tick's corrections in order: the bridge (x, y, z), then re-anchoring (x, y); and
    the failsafes' view of the result."""

    def __init__(self, note: EventNote) -> None:
        self.bridging = Bridging(note)
        self.reanchoring = Reanchoring(note)
        self.fence = FenceView()

    def measure(self, snap: TelemetrySnapshot, t_s: float, ctx: CorrectionContext) -> Measured:
        """This tick's corrected view of ``snap`` at ``t_s`` (s): :func:`measure` and
        :meth:`correct` in one, the corrections written into the view ``measure`` has just
        built (nobody else holds it yet): one view a tick instead of two."""
        m = measure(snap, t_s)
        b = self.bridging.update(m, ctx)
        if b is not None:
            m.shift_in_place(b.dpos_m, b.dvel_mps)
        m.correct_in_place(*self._corrections(m, ctx), None)
        return m

    def correct(self, measured: Measured, ctx: CorrectionContext) -> Measured:
        """The state the executor and the controllers get: ``Bridging`` then
        ``Reanchoring``, applied in new views (``Measured.corrected``); ``measured`` is left
        as it was."""
        measured = self.bridging.correct(measured, ctx)
        return measured.corrected(*self._corrections(measured, ctx), None)

    def _corrections(self, m: Measured, ctx: CorrectionContext,
                     ) -> tuple[float, float, float, bool]:
        """This tick's re-anchoring ``(dx_m, dy_m, dvx_mps, still_xy)`` for ``m`` (updates
        its state: once a tick)."""
        r = self.reanchoring
        r.update(m, ctx)
        return r.dx_m, r.dy_m, r.dvx_mps, r.on_wall

    def fence_view(self, measured: Measured, ctx: CorrectionContext) -> Measured:
        """The state the failsafes get (of :meth:`correct`'s result)."""
        return self.fence.correct(measured, ctx)


__all__ = [
    "BridgeConfig",
    "Bridging",
    "CorrectionContext",
    "EstimateBridge",
    "EventNote",
    "FenceView",
    "Reanchoring",
    "StateCorrection",
    "StateCorrector",
    "WallAiding",
    "WallAidingConfig",
]
