"""Where the vehicle is in x, y around the wall: range aiding before it, re-anchoring after.

Before the wall, in free flight with the wall within ``WallAidingConfig.engage_m`` of the
front ranger, x and its velocity are range-aided (:class:`WallAiding`: the flow estimate
comes loose near the wall, the ranger does not); the correction freezes when the readings
stop, and the touch pins from there. On the wall the flow deck is blind (tilt > 45°) and the
onboard x, y estimate drifts by decimetres while the wall holds the vehicle where it touched.
From the touch until it has left the wall (and ``REANCHOR_SETTLE_S`` more) the position is
pinned there (the correction follows the drift) with no horizontal velocity; afterwards the
last correction stays applied, so the release, the landing and the geofence work from where
the vehicle really is. z (the down ranger) needs none. See docs/perch-physics.md, the pivot
about the bumper.
"""

from __future__ import annotations

import numpy as np

from groundstation.flight.estimation.context import CorrectionContext, EventNote
from groundstation.flight.estimation.wall_aiding import WallAiding
from groundstation.flight.state import Measured

REANCHOR_SETTLE_S = 0.5
"""After the wall the position stays pinned this long while the flow deck's velocity
settles (the onboard estimate's drifted velocity is corrected in a few frames)."""


class Reanchoring:
    """The x, y correction of the module docstring; one :meth:`update` (or :meth:`correct`)
    per tick."""

    def __init__(self, note: EventNote, aiding: WallAiding | None = None) -> None:
        self._note = note
        self.aiding = aiding or WallAiding()
        """Range-aided x before the wall."""
        self.dx_m = 0.0
        self.dy_m = 0.0
        """Added to the estimated x and y (world, m; z is never corrected)."""
        self.dvx_mps = 0.0
        """Added to the estimated x velocity this tick (m/s; the range aiding's)."""
        self.on_wall = False
        """Pinned to the touch: no horizontal velocity either."""
        self.wall_visited = False
        """Once on the wall the range aiding is over."""
        self._wall_left_s: float | None = None

    @property
    def correction_m(self) -> np.ndarray:
        """The correction added to the estimated position (world, m)."""
        return np.array([self.dx_m, self.dy_m, 0.0])

    def update(self, m: Measured, ctx: CorrectionContext) -> None:
        """This tick's correction (:attr:`dx_m`, :attr:`dy_m`, :attr:`dvx_mps`,
        :attr:`on_wall`) for ``m``; :meth:`correct` or ``Measured.corrected`` applies it."""
        self.dvx_mps = 0.0
        tel = m.telemetry
        on_wall_stage = ctx.stage.on_wall
        if on_wall_stage:
            self._wall_left_s = None
        elif self.on_wall and self._wall_left_s is None:
            self._wall_left_s = tel.t_s if tel is not None else 0.0
        settling = (self._wall_left_s is not None and tel is not None
                    and tel.t_s - self._wall_left_s < REANCHOR_SETTLE_S)
        pinned = (on_wall_stage or settling) and ctx.touch_x_m is not None
        if pinned and m.finite and m.complete:
            assert ctx.touch_x_m is not None and ctx.touch_y_m is not None
            x, y, _ = m.pos_m.tolist()
            self.dx_m = float(ctx.touch_x_m) - x
            self.dy_m = float(ctx.touch_y_m) - y
            if not self.on_wall:
                self.on_wall = True
                self.wall_visited = True
        elif self.on_wall:
            self.on_wall = False
            self._wall_left_s = None
            self._note({
                "event": "reanchor", "phase": ctx.phase,
                "detail": (f"off the wall: estimate corrected by ({self.dx_m:+.3f}, "
                           f"{self.dy_m:+.3f}) m")})
        elif not self.wall_visited and m.finite and m.complete and tel is not None:
            free = ctx.free_flight and not on_wall_stage
            aiding = self.aiding
            was = aiding.last.active
            aid = aiding.update(tel.t_s, float(m.pos_m[0]), float(m.vel_mps[0]),
                                tel.front_range_m, float(m.rpy_rad[1]), enabled=free)
            if aid.active != was:
                self._note({
                    "event": "wall_aiding", "phase": ctx.phase,
                    "detail": (f"{'on' if aid.active else 'frozen'}: x corrected by "
                               f"{aid.dx_m:+.3f} m")})
            self.dx_m = float(aid.dx_m)
            self.dy_m = 0.0
            self.dvx_mps = float(aid.dvx_mps)

    def correct(self, m: Measured, ctx: CorrectionContext) -> Measured:
        self.update(m, ctx)
        return m.corrected(self.dx_m, self.dy_m, self.dvx_mps, self.on_wall, None)
