"""Free-flight position control: x, y, z channels → virtual accelerations → RPYT.

Each channel runs the FL law of eqs (24)–(26) (``adaptive=True``: with its ChNN; ``False``:
plain FL + PD, the ``fl`` baseline) and yields a virtual acceleration u_i; the nominal drag
−k_i·ẋ_i/m is the known f_nom, gravity is added here. The thrust vector that realises
(u_x, u_y, u_z) is inverted exactly (docs/perch-physics.md, free flight; the paper's eqs 3–4
generalised to any yaw):

    U1  = m·√(u_x² + u_y² + (u_z + g)²)
    φ_d = asin(m·(u_x sin ψ − u_y cos ψ)/U1)
    θ_d = atan2(u_x cos ψ + u_y sin ψ, u_z + g)

from ẍ = (cφ sθ cψ + sφ sψ)·U1/m, ÿ = (cφ sθ sψ − sφ cψ)·U1/m, z̈ = cφ cθ·U1/m − g. The
paper's eq. (4) divides by √(1 − (u_x sψ − u_y cψ)²) with the m/U1 factor missing; atan2 is
the same angle without that slip and without asin's domain trouble.

Saturation order, and which channels it freezes (anti-windup):

1. u_z + g is floored at min_thrust/m (a demand to fall faster than that) → z frozen;
2. the horizontal part is scaled so that the tilt ≤ max_tilt, keeping the vertical part and the
   direction (altitude has priority over horizontal speed) → x, y frozen;
3. the shared output stage rate-limits the angles → x, y frozen, and clips U1 to
   [min_thrust, cap] → x, y, z frozen (the whole vector is then not delivered).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from controllers.base import (
    FLAG_NO_NOSE_UP,
    FLAG_THRUST_MIN,
    FLAG_TILT,
    OutputStage,
    as_lists,
    internals_record,
    lists_finite,
)
from controllers.config import ControllerConfig, as_config
from controllers.feedback_linearization import ChannelLaw
from controllers.stages import Stage
from controllers.types import Command, Reference, VehicleModel, VehicleState

_sqrt = math.sqrt
_asin = math.asin
_atan2 = math.atan2
_cos = math.cos
_sin = math.sin
_isfinite = math.isfinite
_HALF_PI = 0.5 * math.pi
_CLOSE_IN = Stage.CLOSE_IN
_BACK_OFF = Stage.BACK_OFF
NOSE_UP_RAY_MARGIN = 0.6
"""Fraction of atan(wall distance / height) a nose-up pitch may use near a wall."""


class TranslationalController:
    """ChNN (or plain FL) position controller for free flight; see the module docstring."""

    def __init__(
        self,
        config: ControllerConfig | Mapping[str, Any] | None = None,
        model: VehicleModel | None = None,
        adaptive: bool = True,
        stage: OutputStage | None = None,
    ) -> None:
        cfg = as_config(config)
        self.config = cfg
        self.model = model or VehicleModel()
        self.adaptive = adaptive
        self.name = "chnn" if adaptive else "fl"
        self.stage = stage or OutputStage(self.model, cfg.limits, cfg.yaw)
        self.x = ChannelLaw("x", cfg.channels["x"], adaptive)
        self.y = ChannelLaw("y", cfg.channels["y"], adaptive)
        self.z = ChannelLaw("z", cfg.channels["z"], adaptive)
        m = self.model.mass_kg
        kx, ky, kz = self.model.drag_nspm
        self._m = m
        self._g = self.model.g_mps2
        self._kx_m, self._ky_m, self._kz_m = kx / m, ky / m, kz / m
        self._tan_tilt = math.tan(math.radians(cfg.limits.max_tilt_deg))
        self._az_min = self.stage.u1_min / m
        self.reset_channels()

    def reset_channels(self) -> None:
        self.x.reset()
        self.y.reset()
        self.z.reset()
        self.u1_n = self.model.hover_thrust_n
        self.phi_d_rad = 0.0
        self.theta_d_rad = 0.0

    def reset(self) -> None:
        """Weights to zero (plain FL), rate limiter forgotten."""
        self.reset_channels()
        self.stage.reset()

    def update(self, state: VehicleState, reference: Reference, dt_s: float) -> Command:
        stage = self.stage
        vectors = as_lists(state, reference)
        if not lists_finite(vectors, reference, state.t_s, dt_s):
            return self._safe(dt_s)
        p, v, (roll, pitch, yaw), rp, rv, ra = vectors
        if stage.last_phi is None:
            stage.prime(roll, pitch)

        ux = self.x.control(rp[0] - p[0], rv[0] - v[0], ra[0], -self._kx_m * v[0])
        uy = self.y.control(rp[1] - p[1], rv[1] - v[1], ra[1], -self._ky_m * v[1])
        uz = self.z.control(rp[2] - p[2], rv[2] - v[2], ra[2], -self._kz_m * v[2])

        flags: list[str] = []
        az = uz + self._g
        z_sat = False
        if az < self._az_min:
            az = self._az_min
            z_sat = True
            flags.append(FLAG_THRUST_MIN)
        h2 = ux * ux + uy * uy
        hmax = az * self._tan_tilt
        tilt_limited = h2 > hmax * hmax
        if tilt_limited:
            k = hmax / _sqrt(h2)
            ux *= k
            uy *= k
            h2 = hmax * hmax
            flags.append(FLAG_TILT)
        n = _sqrt(h2 + az * az)
        cy = _cos(yaw)
        sy = _sin(yaw)
        q = (ux * sy - uy * cy) / n
        q = q if q < 1.0 else 1.0  # max(−1, min(1, q)), NaN included
        phi = _asin(q if q > -1.0 else -1.0)
        theta = _atan2(ux * cy + uy * sy, az)
        # Near the wall a nose-up pitch turns the down ranger's ray (−z_b) onto the wall,
        # which the onboard filter takes for the floor: its estimate jumps (the flight
        # bridges the jump on the host, but the approach's braking, the touch's height and y
        # and a retry's climb are better off without it). So the ray stays on the floor,
        # |θ| < atan(wall distance / height) with a margin (in the close-in, no nose-up at all
        # without a range); only the release's back-off, leaving the wall for good, pitches
        # nose up as it needs to.
        theta_min = -_HALF_PI
        if reference.stage is not _BACK_OFF:
            r = state.front_range_m
            if r is not None and _isfinite(r) and r > 0.0 and p[2] > 0.05:
                theta_min = -NOSE_UP_RAY_MARGIN * _atan2(r * _cos(pitch), p[2])
            elif reference.stage is _CLOSE_IN:
                theta_min = 0.0
        no_nose_up = theta < theta_min
        if no_nose_up:
            theta = theta_min
            flags.append(FLAG_NO_NOSE_UP)
        yaw_rate = stage.yaw_rate(yaw, reference, flags)
        cmd = stage.emit(phi, theta, yaw_rate, self._m * n, dt_s, flags)

        thrust_sat = z_sat or stage.thrust_saturated
        xy_sat = tilt_limited or no_nose_up or stage.rate_limited or stage.thrust_saturated
        self.x.adapt(dt_s, saturated=xy_sat)
        self.y.adapt(dt_s, saturated=xy_sat)
        self.z.adapt(dt_s, saturated=thrust_sat)
        self.u1_n = stage.last_u1
        self.phi_d_rad = stage.last_phi
        self.theta_d_rad = stage.last_theta
        return cmd

    def _safe(self, dt_s: float) -> Command:
        cmd = self.stage.safe(hold=False)
        for ch in (self.x, self.y, self.z):
            ch.valid = False
            ch.adapt(dt_s, freeze=True)
        self.u1_n = self.stage.last_u1
        self.phi_d_rad = 0.0
        self.theta_d_rad = 0.0
        return cmd

    def internals(self) -> dict[str, Any]:
        return internals_record(
            self.name,
            {"x": self.x.internals(), "y": self.y.internals(), "z": self.z.internals()},
            self.u1_n,
            self.phi_d_rad,
            self.theta_d_rad,
        )
