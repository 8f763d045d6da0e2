"""The height estimate near the wall, in free flight: held while the down ranger sees the wall.

The Flow deck's ranger looks along −z_b. Within a few centimetres of the wall a nose-up
pitch (θ < 0: braking, or the kick of a bumper touching the wall) turns that ray onto the
wall once ``z·tan(−θ)`` exceeds the horizontal distance to it, and the ranger then reports
the wall, a fraction of the height. The onboard EKF takes that reading as the floor: the
height estimate falls by decimetres within a tenth of a second, even below zero, and takes
a few tenths more to come back once the ray is on the floor again. A free-flight height loop
fed that estimate cuts the thrust and drops the vehicle for real, and the geofence trips on
the height (docs/perch-physics.md, the ranger's cone).

:class:`HeightGuard` says when the estimate is not to be trusted: from the tick the geometry
says the ray is on the wall (the host knows it: the front ranger gives the horizontal
distance, the estimate the pitch) until the ray has been off for ``settle_s`` *and* the
estimate is back within ``agree_m`` of the height it had before, at most ``max_s``. It holds
that height (with a zero vertical velocity) as its output. The flight
(:class:`groundstation.flight.estimation.height.HeightHolding`) keeps the height loop's
*error* meanwhile: the height it feeds the loop is the reference less the error the last
trusted height had, with the reference's vertical velocity, so the loop keeps the thrust that
carried the weight. Feeding the held height with a zero velocity instead makes the loop's
damping term push against a climb it no longer sees; feeding the reference itself leaves no
error, so a fixed-gain law flies the nominal hover thrust and a vehicle short of thrust sinks.

Pure: no I/O, no clock; the flight calls :meth:`update` once per tick in free flight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class HeightGuardConfig:
    near_m: float = 0.4
    """Horizontal front range (m) below which the geometry is checked at all."""
    reach_margin: float = 0.8
    """The ray counts as on the wall once its forward reach ``z·tan(−θ)`` is this fraction
    of the horizontal distance (the ranger's cone is wider than its axis)."""
    settle_s: float = 0.3
    """The ray off the wall this long before the estimate is trusted again (the onboard
    filter needs a few tenths of a second to take the floor back)."""
    agree_m: float = 0.04
    """… and the estimate back within this of the held height."""
    max_s: float = 0.6
    """Never hold longer than this (s: the height loop is open meanwhile; the onboard
    estimate takes ≈ 0.3-0.5 s to take the floor back)."""


@dataclass(slots=True)
class HeldHeight:
    """One tick's height (a record nobody changes; not frozen, being built every tick)."""

    z_m: float
    """The height to use."""
    vz_mps: float
    """The vertical velocity to use."""
    held: bool
    """True while the estimate is replaced."""


class HeightGuard:
    """See the module docstring."""

    def __init__(self, config: HeightGuardConfig | None = None) -> None:
        self.config = config or HeightGuardConfig()
        self._trusted_z: float | None = None
        self._held_z: float | None = None
        self._held_since_s: float | None = None
        self._ray_off_since_s: float | None = None
        self._rearm = True
        """False after a hold ran out with the ray still on the wall: the estimate is then
        no "height from before", so no new hold starts until the ray has left the wall."""

    @property
    def holding(self) -> bool:
        return self._held_z is not None

    def ray_on_wall(self, z_m: float, pitch_rad: float, front_range_m: float | None) -> bool:
        """Whether the down ranger's ray meets the wall (with ``reach_margin``)."""
        cfg = self.config
        if front_range_m is None or not math.isfinite(front_range_m) or front_range_m <= 0.0:
            return False
        horizontal = front_range_m * math.cos(pitch_rad)
        if horizontal > cfg.near_m or pitch_rad >= 0.0 or z_m <= 0.0:
            return False
        return z_m * math.tan(-pitch_rad) >= cfg.reach_margin * horizontal

    def update(self, t_s: float, z_m: float, vz_mps: float, pitch_rad: float,
               front_range_m: float | None, enabled: bool = True) -> HeldHeight:
        """This tick's height and vertical velocity (the estimate's unless held)."""
        cfg = self.config
        if not enabled or not (math.isfinite(z_m) and math.isfinite(vz_mps)
                               and math.isfinite(pitch_rad)):
            self._release()
            if enabled and math.isfinite(z_m):
                self._trusted_z = z_m
            return HeldHeight(z_m, vz_mps, False)
        if self._held_z is None:
            geometry_z = self._trusted_z if self._trusted_z is not None else z_m
            on_wall = self.ray_on_wall(geometry_z, pitch_rad, front_range_m)
            if not on_wall:
                self._rearm = True
            if on_wall and self._rearm:
                self._held_z = geometry_z
                self._held_since_s = t_s
                self._ray_off_since_s = None
            else:
                self._trusted_z = z_m
                return HeldHeight(z_m, vz_mps, False)
        held = self._held_z
        assert held is not None and self._held_since_s is not None
        if self.ray_on_wall(held, pitch_rad, front_range_m):
            self._ray_off_since_s = None
        elif self._ray_off_since_s is None:
            self._ray_off_since_s = t_s
        settled = (self._ray_off_since_s is not None
                   and t_s - self._ray_off_since_s >= cfg.settle_s
                   and abs(z_m - held) <= cfg.agree_m)
        if settled or t_s - self._held_since_s >= cfg.max_s:
            self._rearm = settled or self._ray_off_since_s is not None
            self._release()
            self._trusted_z = z_m
            return HeldHeight(z_m, vz_mps, False)
        return HeldHeight(held, 0.0, True)

    def _release(self) -> None:
        self._held_z = None
        self._held_since_s = None
        self._ray_off_since_s = None
