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
from groundstation.flight.state import Measured, measure
from groundstation.flight.telemetry_store import TelemetrySnapshot


class StateCorrector:
    """One tick's corrections in order: re-anchoring (x, y), then the height (z); and the
    failsafes' view of the result."""

    def __init__(self, note: EventNote) -> None:
        self.reanchoring = Reanchoring(note)
        self.height = HeightHolding(note)
        self.fence = FenceView()

    def measure(self, snap: TelemetrySnapshot, t_s: float, ctx: CorrectionContext) -> Measured:
        """This tick's corrected view of ``snap`` at ``t_s`` (s): :func:`measure` and
        :meth:`correct` in one, the corrections written into the view ``measure`` has just
        built (nobody else holds it yet): one view a tick instead of two."""
        m = measure(snap, t_s)
        m.correct_in_place(*self._corrections(m, ctx))
        return m

    def correct(self, measured: Measured, ctx: CorrectionContext) -> Measured:
        """The state the executor and the controllers get: ``Reanchoring.correct`` then
        ``HeightHolding.correct``, applied in one new view (``Measured.corrected``);
        ``measured`` is left as it was."""
        return measured.corrected(*self._corrections(measured, ctx))

    def _corrections(self, m: Measured, ctx: CorrectionContext,
                     ) -> tuple[float, float, float, bool, tuple[float, float] | None]:
        """This tick's ``(dx_m, dy_m, dvx_mps, still_xy, height)`` for ``m`` (updates the
        corrections' state: once a tick)."""
        r = self.reanchoring
        r.update(m, ctx)
        dx, dy, dvx, still = r.dx_m, r.dy_m, r.dvx_mps, r.on_wall
        fed = None
        tel = m.telemetry
        if tel is not None and m.finite and m.complete:
            # the height the re-anchored view has: ``z + 0`` once shifted, as in its arrays
            shift = dx != 0.0 or dy != 0.0 or still or dvx != 0.0
            z, vz = float(m.pos_m[2]), float(m.vel_mps[2])
            if shift:
                z += 0.0
                if dvx != 0.0:
                    vz += 0.0
            fed = self.height.update(tel.t_s, z, vz, float(m.rpy_rad[1]), tel.front_range_m,
                                     ctx)
        return dx, dy, dvx, still, fed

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
