"""What the failsafes see of the height while the vehicle pitches on the wall or off it.

In the stages ``contact-pitch``, ``wall-leave`` and ``wall-settle`` the down ranger's ray can
meet the wall, and the height estimate reads decimetres low, even below the floor, for a few
tenths of a second: the geofence then checks the height at the touch, which the wall holds.
In the hold the estimate is good again (the ranger's cone; docs/perch-physics.md). Only the
failsafes see this view; the controllers get the corrected estimate.
"""

from __future__ import annotations

import numpy as np

from controllers.stages import Stage
from groundstation.flight.estimation.context import CorrectionContext
from groundstation.flight.state import Measured

TOUCH_HEIGHT_STAGES = frozenset({Stage.CONTACT_PITCH, Stage.WALL_LEAVE, Stage.WALL_SETTLE})
"""The stages whose height is taken from the touch."""


class FenceView:
    """Stateless; :meth:`correct` is the failsafes' view of a tick's state."""

    def correct(self, m: Measured, ctx: CorrectionContext) -> Measured:
        touch_z = ctx.touch_z_m
        if not ctx.has_reference or touch_z is None or not m.complete \
                or ctx.stage not in TOUCH_HEIGHT_STAGES:
            return m
        return m.shifted(np.array([0.0, 0.0, touch_z - float(m.pos_m[2])]))
