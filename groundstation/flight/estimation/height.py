"""The height the height loop is fed in free flight near the wall.

While :class:`HeightGuard` says the down ranger's ray is on the wall (so the height estimate
reads low), the loop keeps the error it had at the last trusted height and follows the
reference's vertical velocity: the fed height is ``z_ref − e_held``. On the wall the stages
have their own (the touch height, :mod:`groundstation.flight.estimation.fence`).
"""

from __future__ import annotations

from groundstation.flight.estimation.context import CorrectionContext, EventNote
from groundstation.flight.estimation.height_guard import HeightGuard
from groundstation.flight.state import Measured


class HeightHolding:
    """The height correction of the module docstring; one :meth:`correct` per tick."""

    def __init__(self, note: EventNote, guard: HeightGuard | None = None) -> None:
        self._note = note
        self.guard = guard or HeightGuard()
        self.error_m = 0.0
        """The height loop's error while the guard holds (reference − last trusted height)."""

    def correct(self, m: Measured, ctx: CorrectionContext) -> Measured:
        tel = m.telemetry
        if tel is None or not m.finite or not m.complete:
            return m
        z, vz = float(m.pos_m[2]), float(m.vel_mps[2])
        fed = self.update(tel.t_s, z, vz, float(m.rpy_rad[1]), tel.front_range_m, ctx)
        return m if fed is None else m.with_height(*fed)

    def update(self, t_s: float, z_m: float, vz_mps: float, pitch_rad: float,
               front_range_m: float | None, ctx: CorrectionContext) -> tuple[float, float] | None:
        """This tick's ``(z_m, vz_mps)`` for the height loop from the (finite, complete)
        estimate's height, vertical velocity and pitch at ``t_s``; None: the estimate's own."""
        enabled = ctx.free_flight and not ctx.stage.on_wall
        guard = self.guard
        was = guard.holding
        if not enabled and not was:  # a released guard stays as it is, disabled: no height
            return None
        h = guard.update(t_s, z_m, vz_mps, pitch_rad, front_range_m, enabled=enabled)
        if guard.holding != was:
            self._note({
                "event": "height_guard", "phase": ctx.phase,
                "detail": (f"holding z {h.z_m:.3f} m: the down ranger sees the wall"
                           if guard.holding else
                           f"estimate trusted again at z {z_m:.3f} m")})
        if not h.held or ctx.reference_z_m is None or ctx.reference_vz_mps is None:
            return None
        ref_z = ctx.reference_z_m
        if not was:  # the loop's error as it was at the last trusted height, kept
            self.error_m = ref_z - h.z_m
        return ref_z - self.error_m, ctx.reference_vz_mps
