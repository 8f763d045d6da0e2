"""Range-aided x near the wall: the front ranger, not the flow estimate, says where x is.

Near the wall the onboard flow-based x estimate comes loose from the vehicle (it reads
stopped while the vehicle still closes at a decimetre a second), while the Multi-ranger's
front ToF measures the distance to the wall directly (10 Hz, ±3 mm). :class:`WallAiding`
turns those readings into a correction of the estimate's x (and x velocity) in the
*estimate's* frame:

- the wall's x is fixed once, at the first reading in range: ``x_wall = x̂ + r·cos θ`` (so the
  correction starts at exactly zero: no step the controllers would see as an error);
- between readings the aided x moves with the estimate's x *velocity* (smooth, unlike its
  x, which jumps by centimetres tick to tick near the wall) plus a bias ``b``; at every
  distinct reading the innovation ``e = (x_wall − r·cos θ) − x`` corrects both
  (``x += k_x·e``, ``b += k_b·e``: a critically damped second-order observer at
  ``omega_radps``), so the 10 Hz readings are extrapolated with a velocity whose bias the
  ranger has removed, and a dropped reading just extends the extrapolation;
- the aided x starts equal to the estimate's (the first reading fixes the wall there, so the
  innovation starts at zero) and ``b`` at zero: no step in x or in its velocity;
- off the wall (:meth:`resume`) it restarts from the pinned x with the same wall (fixed in
  the estimate's frame before the touch), so the back-off and the landing beside it are
  range-aided too;
- without a reading for ``hold_s`` (or disabled) the correction freezes: the offset to the
  estimate's x is kept, the velocity bias dropped; readings in range again restart the
  observer from there (``x`` = the estimate + the frozen offset) with the same wall.

Pure: no I/O and no clock; the flight's re-anchoring
(:class:`groundstation.flight.estimation.reanchor.Reanchoring`) calls :meth:`WallAiding.update`
once per tick before the wall and applies the result with ``Measured.shifted``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class WallAidingConfig:
    engage_m: float = 0.6
    """Horizontal front range (m) below which the aiding (re)starts."""
    release_m: float = 0.75
    """Horizontal range above which readings are no longer used (hysteresis)."""
    omega_radps: float = 3.0
    """The observer's bandwidth: per reading k_x = 2ω·Δt, k_b = ω²·Δt (Δt since the last)."""
    hold_s: float = 0.35
    """Extrapolate this long past the last reading, then freeze."""
    repeat_s: float = 0.15
    """An unchanged value for this long counts as a new (identical) reading: the telemetry
    repeats the ranger's last value between its 10 Hz readings, so a change marks a reading."""
    max_bias_mps: float = 0.4
    """Bound on the velocity correction (a wild reading must not throw the vehicle)."""
    max_gap_s: float = 0.2
    """Δt in the gains is capped at this (a reading after a gap is not trusted more)."""


@dataclass(slots=True)
class Aid:
    """One tick's correction (a record nobody changes; not frozen, being built every tick)."""

    dx_m: float
    """Add to the estimate's x."""
    dvx_mps: float
    """Add to the estimate's x velocity."""
    active: bool
    """Readings are being used now (False: frozen or never started)."""


class WallAiding:
    """See the module docstring."""

    def __init__(self, config: WallAidingConfig | None = None) -> None:
        self.config = config or WallAidingConfig()
        self.x_wall_m: float | None = None
        """The wall's x in the estimate's frame (fixed at the first reading in range)."""
        self._x: float | None = None
        """The aided x (None: not running)."""
        self._b = 0.0
        self._t: float | None = None
        self._last_raw: float | None = None
        self._last_raw_t: float | None = None
        self._last_reading_t: float | None = None
        self._out = Aid(0.0, 0.0, False)

    @property
    def last(self) -> Aid:
        return self._out

    def update(self, t_s: float, x_est_m: float, vx_est_mps: float, range_m: float | None,
               pitch_rad: float, enabled: bool = True) -> Aid:
        """One tick: the estimate's x and x velocity, the front range (None: no valid
        reading) and the pitch; ``enabled`` False (on the wall, the perch phase) freezes."""
        cfg = self.config
        r_h = None
        if range_m is not None and math.isfinite(range_m) and range_m > 0.0:
            r_h = range_m * math.cos(pitch_rad)
        new = r_h is not None and self._is_new(t_s, range_m)  # type: ignore[arg-type]
        if not enabled:
            return self._freeze()
        if self._x is not None and self._t is not None:  # predict
            self._x += (vx_est_mps + self._b) * max(t_s - self._t, 0.0)
        self._t = t_s
        if new and r_h is not None:
            limit = cfg.release_m if self._x is not None else cfg.engage_m
            if r_h <= limit:
                if self.x_wall_m is None:  # where the aided x is (the estimate's, at first)
                    self.x_wall_m = (self._x if self._x is not None
                                     else x_est_m + self._out.dx_m) + r_h
                if self._x is None:  # (re)start from the estimate and the frozen offset
                    self._x = x_est_m + self._out.dx_m
                    self._b = 0.0
                else:
                    dt = min(t_s - (self._last_reading_t or t_s), cfg.max_gap_s)
                    e = (self.x_wall_m - r_h) - self._x
                    w = cfg.omega_radps
                    self._x += 2.0 * w * dt * e
                    self._b = min(max(self._b + w * w * dt * e, -cfg.max_bias_mps),
                                  cfg.max_bias_mps)
                self._last_reading_t = t_s
        if self._x is None:
            return self._out
        if self._last_reading_t is None or t_s - self._last_reading_t > cfg.hold_s:
            return self._freeze()
        self._out = Aid(self._x - x_est_m, self._b, True)
        return self._out

    def resume(self, t_s: float, x_m: float, x_est_m: float, vx_est_mps: float) -> Aid:
        """Restart the observer off the wall, at the pinned ``x_m`` (the corrected x) with
        the corrected x velocity at zero (the pinned view had none; the estimate's own has
        drifted on the wall): ``x`` = ``x_m``, ``b`` = −``vx_est_mps`` (bounded), the wall
        where it was. Neither x nor its velocity steps at the switch; the ranger's
        readings then pull both to where the vehicle is (the observer's ω)."""
        cfg = self.config
        self._x = x_m
        self._b = min(max(-vx_est_mps, -cfg.max_bias_mps), cfg.max_bias_mps)
        self._t = t_s
        self._last_reading_t = t_s
        self._out = Aid(x_m - x_est_m, self._b, True)
        return self._out

    def _is_new(self, t_s: float, raw: float) -> bool:
        if self._last_raw is None or raw != self._last_raw or (
                self._last_raw_t is not None and t_s - self._last_raw_t >= self.config.repeat_s):
            self._last_raw = raw
            self._last_raw_t = t_s
            return True
        return False

    def _freeze(self) -> Aid:
        self._x = None
        self._t = None
        self._b = 0.0
        if self._out.active:  # an inactive one already is (dx, 0, False)
            self._out = Aid(self._out.dx_m, 0.0, False)
        return self._out
