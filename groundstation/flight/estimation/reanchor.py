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
    """The x, y correction of the module docstring; one :meth:`correct` per tick."""

    def __init__(self, note: EventNote, aiding: WallAiding | None = None) -> None:
        self._note = note
        self.aiding = aiding or WallAiding()
        """Range-aided x before the wall."""
        self.correction_m = np.zeros(3)
        """Added to the estimated position (world, m)."""
        self.on_wall = False
        self.wall_visited = False
        """Once on the wall the range aiding is over."""
        self._wall_left_s: float | None = None

    def correct(self, m: Measured, ctx: CorrectionContext) -> Measured:
        on_wall_stage = ctx.stage.on_wall
        if on_wall_stage:
            self._wall_left_s = None
        elif self.on_wall and self._wall_left_s is None:
            self._wall_left_s = m.telemetry.t_s if m.telemetry is not None else 0.0
        settling = (self._wall_left_s is not None and m.telemetry is not None
                    and m.telemetry.t_s - self._wall_left_s < REANCHOR_SETTLE_S)
        pinned = (on_wall_stage or settling) and ctx.touch_x_m is not None
        vel_corr = None
        if pinned and m.finite and m.complete:
            assert ctx.touch_x_m is not None and ctx.touch_y_m is not None
            corr = np.array([ctx.touch_x_m - m.pos_m[0], ctx.touch_y_m - m.pos_m[1], 0.0])
            if not self.on_wall:
                self.on_wall = True
                self.wall_visited = True
            self.correction_m = corr
        elif self.on_wall:
            self.on_wall = False
            self._wall_left_s = None
            c = self.correction_m
            self._note({
                "event": "reanchor", "phase": ctx.phase,
                "detail": f"off the wall: estimate corrected by ({c[0]:+.3f}, {c[1]:+.3f}) m"})
        elif not self.wall_visited and m.finite and m.complete and m.telemetry is not None:
            tel = m.telemetry
            free = ctx.free_flight and not on_wall_stage
            was = self.aiding.last.active
            aid = self.aiding.update(tel.t_s, float(m.pos_m[0]), float(m.vel_mps[0]),
                                     tel.front_range_m, float(m.rpy_rad[1]), enabled=free)
            if aid.active != was:
                self._note({
                    "event": "wall_aiding", "phase": ctx.phase,
                    "detail": (f"{'on' if aid.active else 'frozen'}: x corrected by "
                               f"{aid.dx_m:+.3f} m")})
            self.correction_m = np.array([aid.dx_m, 0.0, 0.0])
            vel_corr = np.array([aid.dvx_mps, 0.0, 0.0])
        return m.shifted(self.correction_m, still_xy=self.on_wall, vel_correction_mps=vel_corr)
