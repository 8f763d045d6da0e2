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
        self._y_m: float | None = None
        self._y_t_s = 0.0
        """Off the wall: y dead-reckoned from the estimate's y velocity, and its time."""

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
            self._y_m = None
            return
        if self.on_wall and not pinned:
            self.on_wall = False
            if tel is not None and m.finite and m.complete:
                x = float(m.pos_m[0])
                self.aiding.resume(tel.t_s, x + self.dx_m, x, float(m.vel_mps[0]))
            self._note({
                "event": "reanchor", "phase": ctx.phase,
                "detail": (f"off the wall: estimate corrected by ({self.dx_m:+.3f}, "
                           f"{self.dy_m:+.3f}) m; x range-aided, y dead-reckoned from there")})
        if not (m.finite and m.complete and tel is not None) or pinned:
            return
        if self.wall_visited:
            self._dead_reckon_y(m, tel.t_s, ctx, stage.on_wall)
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

    def _dead_reckon_y(self, m: Measured, t_s: float, ctx: CorrectionContext,
                       on_wall: bool) -> None:
        """y off the wall: pinned at the touch while the stage is still on the wall (level
        beside it the height estimate is still healing, and the flow's velocity, scaled by
        that height, is wrong by as much as the vehicle moves); from the first free tick,
        the touch's y plus the integral of the estimate's y velocity. Not the onboard y: its
        position is unobserved on the wall and correlated with its drifted velocity, so the
        flow's first corrections move it by decimetres that the vehicle never moved."""
        y, vy = float(m.pos_m[1]), float(m.vel_mps[1])
        if on_wall or self._y_m is None:
            if on_wall or ctx.touch_y_m is None:
                self._y_m = None
                if ctx.touch_y_m is not None:
                    self.dy_m = float(ctx.touch_y_m) - y
                return
            self._y_m = float(ctx.touch_y_m)
        else:
            self._y_m += vy * max(t_s - self._y_t_s, 0.0)
        self._y_t_s = t_s
        self.dy_m = self._y_m - y

    def correct(self, m: Measured, ctx: CorrectionContext) -> Measured:
        self.update(m, ctx)
        return m.corrected(self.dx_m, self.dy_m, self.dvx_mps, self.on_wall, None)
