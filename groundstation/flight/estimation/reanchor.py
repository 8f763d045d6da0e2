"""Where the vehicle is in x, y around the wall: range aiding before it, re-anchoring after.

Before the wall, in free flight with the wall within ``WallAidingConfig.engage_m`` of the
front ranger, x and its velocity are range-aided (:class:`WallAiding`: the flow estimate
comes loose near the wall, the ranger does not); the correction freezes when the readings
stop, and the touch pins from there. On the wall the flow deck is blind (tilt > 45°) and the
onboard x, y estimate drifts by decimetres while the wall holds the vehicle where it touched.
From the touch until it has pitched back level (the ``wall-settle`` stage) the position is
pinned there (the correction follows the drift) with no horizontal velocity. Level beside the
wall the front ranger sees it again, and x is range-aided from the pinned x on (the wall where
the aiding fixed it before the touch; :meth:`WallAiding.resume`: neither x nor its velocity
steps), so the drift of leaving the wall is measured instead of hidden under a pin; y keeps
the last correction. The release, the landing and the geofence work from where the vehicle
really is. z (the down ranger) needs none. See docs/perch-physics.md, the pivot
about the bumper.
"""

from __future__ import annotations

import numpy as np

from controllers.stages import Stage
from groundstation.flight.estimation.context import CorrectionContext, EventNote
from groundstation.flight.estimation.wall_aiding import WallAiding
from groundstation.flight.state import Measured

_SETTLE = Stage.WALL_SETTLE

Y_SETTLE_S = 0.5
"""After the wall stages y stays pinned this long: back in sight of the floor, the onboard
filter's x, y jump by decimetres for a few tenths of a second while the flow corrects a
velocity that drifted on the wall (its position and velocity are correlated by then), and
nothing measures y to see through it."""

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
        self._y_free_s: float | None = None
        """Telemetry time from which y is no longer pinned (None: not yet off the wall)."""

    @property
    def correction_m(self) -> np.ndarray:
        """The correction added to the estimated position (world, m)."""
        return np.array([self.dx_m, self.dy_m, 0.0])

    def update(self, m: Measured, ctx: CorrectionContext) -> None:
        """This tick's correction (:attr:`dx_m`, :attr:`dy_m`, :attr:`dvx_mps`,
        :attr:`on_wall`) for ``m``; :meth:`correct` or ``Measured.corrected`` applies it."""
        self.dvx_mps = 0.0
        tel = m.telemetry
        stage = ctx.stage
        pinned = stage.on_wall and stage is not _SETTLE and ctx.touch_x_m is not None
        if pinned and m.finite and m.complete:
            assert ctx.touch_x_m is not None and ctx.touch_y_m is not None
            x, y, _ = m.pos_m.tolist()
            self.dx_m = float(ctx.touch_x_m) - x
            self.dy_m = float(ctx.touch_y_m) - y
            if not self.on_wall:
                self.on_wall = True
                self.wall_visited = True
            self._y_free_s = None
            return
        if self.on_wall and not pinned:
            self.on_wall = False
            if tel is not None and m.finite and m.complete:
                x = float(m.pos_m[0])
                self.aiding.resume(tel.t_s, x + self.dx_m, x, float(m.vel_mps[0]))
            self._note({
                "event": "reanchor", "phase": ctx.phase,
                "detail": (f"off the wall: estimate corrected by ({self.dx_m:+.3f}, "
                           f"{self.dy_m:+.3f}) m, x range-aided from there")})
        if not (m.finite and m.complete and tel is not None) or pinned:
            return
        if self.wall_visited:
            if stage.on_wall:
                self._y_free_s = None
            elif self._y_free_s is None:
                self._y_free_s = tel.t_s + Y_SETTLE_S
            if self._y_free_s is None or tel.t_s < self._y_free_s:
                self.dy_m = float(ctx.touch_y_m or 0.0) - float(m.pos_m[1])
        # before the wall in free flight; after it (level beside it, then free) always
        enabled = (ctx.free_flight and not stage.on_wall) or self.wall_visited
        aiding = self.aiding
        was = aiding.last.active
        aid = aiding.update(tel.t_s, float(m.pos_m[0]), float(m.vel_mps[0]),
                            tel.front_range_m, float(m.rpy_rad[1]), enabled=enabled)
        if aid.active != was:
            self._note({
                "event": "wall_aiding", "phase": ctx.phase,
                "detail": (f"{'on' if aid.active else 'frozen'}: x corrected by "
                           f"{aid.dx_m:+.3f} m")})
        self.dx_m = float(aid.dx_m)
        if not self.wall_visited:
            self.dy_m = 0.0
        self.dvx_mps = float(aid.dvx_mps)

    def correct(self, m: Measured, ctx: CorrectionContext) -> Measured:
        self.update(m, ctx)
        return m.corrected(self.dx_m, self.dy_m, self.dvx_mps, self.on_wall, None)
