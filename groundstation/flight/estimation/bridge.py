"""The estimate across the onboard filter's down-ranger glitch, bridged by the host.

The Flow deck's ranger looks along −z_b. Near the wall, any nose-up pitch (θ < 0: braking,
the kick of a bumper touching the wall) turns that ray onto the wall, and the ranger reports
the wall, a fraction of the height. The onboard filter trusts the ranger to millimetres and
takes the reading as the floor (the firmware's ``mm_tof.c`` has no outlier test; it fuses
every reading while R22 > 0.1): within a tenth of a second its height falls by decimetres
and its vertical velocity reaches metres per second. The horizontal estimate follows,
though no horizontal sensor saw anything: the flow's velocity is the pixel rate times that
wrong height, and the body-frame flow brings the wrong vertical velocity in through the
pitch (``v_bx = r00·vx + r10·vy + r20·vz``). The horizontal position jumps by decimetres to
metres, the horizontal velocity stays wrong by tenths of a metre per second for seconds
(the filter has grown sure of it), and nothing absolute ever takes the position back.

:class:`EstimateBridge` estimates x, y, z and their velocities on the host for as long as
that lasts, from the same sensors:

- **Detection**, from the estimate itself: its height moves faster than ``max_vz_mps`` from
  one tick to the next, its vertical velocity exceeds that, or the ranger reads less than
  ``wall_ratio`` of the last trusted height (through the tilt). Nothing else in flight moves
  the height that fast (the envelope's speed limit is 1 m/s).
- **The host's estimate**, from the last trusted tick: the velocity integrates the
  accelerometer's specific force rotated into the world less gravity (``a = R·f − g``: the
  thrust and the wall's push are in it). A ranger reading that agrees with the host's height
  (within ``range_gate_m``, through the tilt by the firmware's cone model) pulls the height
  and the vertical velocity, a second-order complementary filter at ``range_omega_radps``;
  one that does not is the wall, and is not used. Each new flow frame pulls the horizontal
  velocity toward the flow's (the firmware's flow model, :func:`flow_velocity`, with the
  host's height) with a time constant ``flow_tau_s``, while the ranger reads the floor (the
  camera looks where the ranger does). The position integrates the velocity.
- **The end**, when the onboard filter has healed: its height within ``agree_m`` of the
  host's, its vertical velocity within ``settled_vz_mps`` and its horizontal velocity within
  ``agree_mps`` of the host's, all for ``settle_s``; or after ``max_s``. From then on the
  horizontal jump is taken out: the offset between the host's x, y and the estimate's stays
  (it adds up over glitches); the height and the velocities are the estimate's again (the
  ranger took the onboard height back).

The output is an offset (:class:`BridgeOffset`, world, m and m/s) to add to the onboard
estimate before the other corrections see it. Off (and any bridge ended, its offset kept)
while the flight says so: on the wall the touch pins x and y
(:mod:`groundstation.flight.estimation.reanchor`). Pure: no I/O, no clock; one
:meth:`EstimateBridge.update` per tick. docs/perch-physics.md, the ranger on the wall.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from groundstation.flight.estimation.context import CorrectionContext, EventNote
from groundstation.flight.state import Measured
from groundstation.geometry import rotation_from_euler

GRAVITY_MPS2 = 9.81
FLOW_NPIX = 35.0
"""Pixels across the PMW3901 (the firmware's ``Npix``, ``mm_flow.c``)."""
FLOW_THETAPIX_RAD = 0.71674
"""The firmware's field-of-view constant (``thetapix``, 2·sin(42°/2))."""
FLOW_RES = 0.1
"""Pixels per count (``FLOW_RESOLUTION``)."""
FLOW_FRAME_S = 0.01
"""A frame's interval: the deck's task runs at 100 Hz, and ``motion.delta*`` is one frame's."""
FLOW_OUTLIER_COUNTS = 100
"""A frame with a delta this large is an outlier (the deck driver drops it)."""
FLOW_MIN_R22 = math.cos(math.radians(45.0))
"""Tilted further than 45° the camera does not see the floor usefully."""
FLOW_MIN_HEIGHT_M = 0.1
"""The firmware's floor under the flow model's height."""
TOF_MAX_M = 4.0
"""The ranger's reach: farther readings are not used."""
TOF_CONE_HALF_RAD = math.radians(7.5)
"""The ranger's cone: tilted by less than this it still reads the height straight down
(the firmware's ``mm_tof.c`` model: ``z = d·cos(max(0, tilt − 7.5°))``)."""

Vec3 = tuple[float, float, float]
Seq3 = Sequence[float]
"""Three floats (a tuple or the list ``ndarray.tolist()`` gives)."""


def flow_velocity(counts: tuple[float, float], height_m: float, rates_radps: Seq3,
                  rpy_rad: Seq3, vz_mps: float) -> tuple[float, float] | None:
    """The world horizontal velocity (m/s) one flow frame says, the firmware's model
    (``mm_flow.c``): the body-frame velocity along x_b is ``(−ΔY·c + q)·h/R22`` and along
    y_b ``(−ΔX·c − p)·h/R22`` (``c`` the counts' angle rate, ``h`` the height, p and q the
    body rates, rad/s), and ``v_b = Rᵀ·v`` solved for (vx, vy) with ``vz`` given. None when
    the frame is an outlier or the tilt too large."""
    dx, dy = counts
    if abs(dx) >= FLOW_OUTLIER_COUNTS or abs(dy) >= FLOW_OUTLIER_COUNTS:
        return None
    r = rotation_from_euler(*rpy_rad)
    r22 = r[8]
    if r22 < FLOW_MIN_R22:
        return None
    c = FLOW_RES * FLOW_THETAPIX_RAD / (FLOW_FRAME_S * FLOW_NPIX)
    scale = max(height_m, FLOW_MIN_HEIGHT_M) / r22
    vbx = (-dy * c + rates_radps[1]) * scale
    vby = (-dx * c - rates_radps[0]) * scale
    r00, r01, _, r10, r11, _, r20, r21, _ = r
    # v_bx = r00·vx + r10·vy + r20·vz, v_by = r01·vx + r11·vy + r21·vz
    bx, by = vbx - r20 * vz_mps, vby - r21 * vz_mps
    det = r00 * r11 - r10 * r01
    if abs(det) < 1e-6:
        return None
    return (bx * r11 - by * r10) / det, (r00 * by - r01 * bx) / det


@dataclass(frozen=True, slots=True)
class BridgeConfig:
    max_vz_mps: float = 2.0
    """A height rate (tick to tick) or vertical velocity above this is the glitch (m/s)."""
    wall_ratio: float = 0.75
    """A ranger reading, times R22, below this fraction of the trusted height is the wall."""
    min_height_m: float = 0.3
    """Below this trusted height the ranger test is off (take-off, landing)."""
    range_gate_m: float = 0.15
    """A ranger reading (through the tilt) this far from the host's height is not the
    floor."""
    range_omega_radps: float = 5.0
    """The ranger's pull on the host's height and vertical velocity (a second-order
    complementary filter's natural frequency, rad/s)."""
    flow_tau_s: float = 0.5
    """The flow's pull on the host's velocity (s): long against the frames' noise."""
    agree_m: float = 0.05
    """Healed: the estimate's height within this of the host's…"""
    settled_vz_mps: float = 0.3
    """… its vertical velocity within this of the host's…"""
    agree_mps: float = 0.1
    """… and its horizontal velocity within this of the host's…"""
    settle_s: float = 0.2
    """… for this long (s)."""
    max_s: float = 6.0
    """The bridge ends after this whatever the estimate says (s)."""


@dataclass(slots=True)
class BridgeOffset:
    """One tick's offset to add to the onboard estimate (world frame, m and m/s)."""

    dx_m: float = 0.0
    dy_m: float = 0.0
    dvx_mps: float = 0.0
    dvy_mps: float = 0.0
    dz_m: float = 0.0
    dvz_mps: float = 0.0
    """The height's (while bridging only: the ranger takes the onboard height back)."""

    @property
    def dpos_m(self) -> tuple[float, float, float]:
        return self.dx_m, self.dy_m, self.dz_m

    @property
    def dvel_mps(self) -> tuple[float, float, float]:
        return self.dvx_mps, self.dvy_mps, self.dvz_mps

    def applied_to(self, m: Measured) -> Measured:
        """A new view of ``m`` with this offset added (``Measured.shifted``)."""
        return m.shifted(np.array(self.dpos_m), False, np.array(self.dvel_mps))


_Tick = tuple[float, float, float, float, float, float, float]
"""(t, x, y, z, vx, vy, vz) of a trusted tick, x and y with the kept offset."""


class EstimateBridge:
    """See the module docstring."""

    def __init__(self, config: BridgeConfig | None = None) -> None:
        self.config = config or BridgeConfig()
        self.kept_x_m = 0.0
        self.kept_y_m = 0.0
        """The offset kept from the glitches bridged so far (world, m)."""
        self.bridges = 0
        """Glitches bridged so far."""
        self._prev: _Tick | None = None
        """The last trusted tick."""
        self._since_s: float | None = None
        """When the bridge started (None: not bridging)."""
        self._healed_since_s: float | None = None
        self._t = self._x = self._y = self._z = self._vx = self._vy = self._vz = 0.0
        """The host's estimate while bridging (world, m and m/s)."""
        self._a: Vec3 = (0.0, 0.0, 0.0)
        """The world acceleration of the bridge's last tick (m/s², gravity out)."""
        self._prev_imu: tuple[Seq3, Seq3 | None] = ((0.0, 0.0, 0.0), None)
        """The last trusted tick's attitude and accelerometer: a bridge starts from its
        acceleration (computed then, not on every tick)."""
        self._flow_seq = -1
        self._flow_t = 0.0

    @property
    def bridging(self) -> bool:
        return self._since_s is not None

    def update(self, t_s: float, pos_m: Seq3, vel_mps: Seq3, rpy_rad: Seq3,
               rates_radps: Seq3, acc_g: Seq3 | None, zrange_m: float | None,
               flow_counts: tuple[float, float] | None, flow_seq: int,
               enabled: bool = True) -> BridgeOffset:
        """This tick's offset, from the (finite) onboard estimate at ``t_s`` (s), its attitude
        (rad, docs/frames.md), the body rates (rad/s), the body accelerometer (g; None: not
        logged, so the host's velocity holds between the flow's and the ranger's
        corrections), the down ranger (m; None: no valid reading) and the latest flow frame
        (counts) with its block's sample count. ``enabled`` False: no bridge (one under way
        ends, its offset kept)."""
        x, y, z = pos_m
        vx, vy, vz = vel_mps
        if self._since_s is not None and not enabled:
            self._end(t_s, x, y, z, vx, vy, vz)
        if self._since_s is None:
            prev = self._prev
            if enabled and prev is not None and self._glitch(t_s, z, vz, rpy_rad, zrange_m,
                                                             prev):
                self._start(prev, flow_seq)
            else:
                kx, ky = self.kept_x_m, self.kept_y_m
                self._prev = (t_s, x + kx, y + ky, z, vx, vy, vz)
                self._prev_imu = (rpy_rad, acc_g)
                return BridgeOffset(kx, ky)
        a = _world_acc(rpy_rad, acc_g)
        dt = max(t_s - self._t, 0.0)
        self._propagate(t_s, a)
        self._aid(t_s, dt, rpy_rad, rates_radps, zrange_m, flow_counts, flow_seq)
        cfg = self.config
        healed = (abs(z - self._z) <= cfg.agree_m and abs(vz - self._vz) <= cfg.settled_vz_mps
                  and math.hypot(vx - self._vx, vy - self._vy) <= cfg.agree_mps)
        if not healed:
            self._healed_since_s = None
        elif self._healed_since_s is None:
            self._healed_since_s = t_s
        assert self._since_s is not None
        if ((self._healed_since_s is not None and t_s - self._healed_since_s >= cfg.settle_s)
                or t_s - self._since_s >= cfg.max_s):
            self._end(t_s, x, y, z, vx, vy, vz)
            self._prev_imu = (rpy_rad, acc_g)
            return BridgeOffset(self.kept_x_m, self.kept_y_m)
        return BridgeOffset(self._x - x, self._y - y, self._vx - vx, self._vy - vy,
                            self._z - z, self._vz - vz)

    def _glitch(self, t_s: float, z: float, vz: float, rpy_rad: Seq3,
                zrange_m: float | None, prev: _Tick) -> bool:
        cfg = self.config
        pt, pz = prev[0], prev[3]
        dt = t_s - pt
        if abs(vz) > cfg.max_vz_mps or (dt > 0.0 and abs(z - pz) > cfg.max_vz_mps * dt):
            return True
        if zrange_m is None or pz <= cfg.min_height_m:
            return False
        r22 = math.cos(rpy_rad[0]) * math.cos(rpy_rad[1])
        return r22 > 0.1 and zrange_m * r22 < cfg.wall_ratio * pz

    def _start(self, prev: _Tick, flow_seq: int) -> None:
        """From the last trusted tick, with its acceleration."""
        self._t, self._x, self._y, self._z, self._vx, self._vy, self._vz = prev
        self._a = _world_acc(*self._prev_imu)
        self._since_s = prev[0]
        self._healed_since_s = None
        self._flow_seq = flow_seq  # the frame on this tick may already be the wall's
        self._flow_t = prev[0]
        self.bridges += 1

    def _end(self, t_s: float, x: float, y: float, z: float, vx: float, vy: float,
             vz: float) -> None:
        self.kept_x_m, self.kept_y_m = self._x - x, self._y - y
        self._since_s = None
        self._prev = (t_s, self._x, self._y, z, vx, vy, vz)

    def _propagate(self, t_s: float, a: Vec3) -> None:
        """The velocity and position from the bridge's last time to ``t_s`` (trapezoids)."""
        dt = max(t_s - self._t, 0.0)
        ax, ay, az = a
        pax, pay, paz = self._a
        vx0, vy0, vz0 = self._vx, self._vy, self._vz
        self._vx += 0.5 * (ax + pax) * dt
        self._vy += 0.5 * (ay + pay) * dt
        self._vz += 0.5 * (az + paz) * dt
        self._x += 0.5 * (vx0 + self._vx) * dt
        self._y += 0.5 * (vy0 + self._vy) * dt
        self._z += 0.5 * (vz0 + self._vz) * dt
        self._t = t_s
        self._a = a

    def _aid(self, t_s: float, dt: float, rpy_rad: Seq3, rates_radps: Seq3,
             zrange_m: float | None, flow_counts: tuple[float, float] | None,
             flow_seq: int) -> None:
        """The ranger's height (when it reads the floor) and a new flow frame's velocity."""
        cfg = self.config
        r22 = math.cos(rpy_rad[0]) * math.cos(rpy_rad[1])
        floor = False
        if zrange_m is not None and zrange_m < TOF_MAX_M and r22 > 0.1:
            h = zrange_m * math.cos(max(0.0, math.acos(min(r22, 1.0)) - TOF_CONE_HALF_RAD))
            e = h - self._z
            floor = abs(e) <= cfg.range_gate_m
            if floor:  # a second-order complementary pull (natural frequency range_omega)
                w = cfg.range_omega_radps
                k = min(2.0 * w * dt, 1.0)
                self._z += k * e
                self._vz += w * w * dt * e
        if flow_counts is None or flow_seq == self._flow_seq:
            return
        self._flow_seq = flow_seq
        since = t_s - self._flow_t
        self._flow_t = t_s
        if not floor:
            return
        v = flow_velocity(flow_counts, self._z, rates_radps, rpy_rad, self._vz)
        if v is None:
            return
        k = min(max(since, 0.0) / cfg.flow_tau_s, 1.0)
        self._vx += k * (v[0] - self._vx)
        self._vy += k * (v[1] - self._vy)


def _world_acc(rpy_rad: Seq3, acc_g: Seq3 | None) -> Vec3:
    """The world acceleration (m/s²) from the body specific force (g): R·``acc_g``·g less
    gravity (zero when the accelerometer is not logged)."""
    if acc_g is None:
        return 0.0, 0.0, 0.0
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_from_euler(*rpy_rad)
    fx, fy, fz = acc_g
    g = GRAVITY_MPS2
    return ((r00 * fx + r01 * fy + r02 * fz) * g, (r10 * fx + r11 * fy + r12 * fz) * g,
            (r20 * fx + r21 * fy + r22 * fz - 1.0) * g)


class Bridging:
    """The bridge as the flight's first correction (a ``StateCorrection``): fed from a
    :class:`Measured` view, off on the wall, its start and end noted as ``estimate_bridge``
    events."""

    def __init__(self, note: EventNote, bridge: EstimateBridge | None = None) -> None:
        self._note = note
        self.bridge = bridge or EstimateBridge()

    def update(self, m: Measured, ctx: CorrectionContext) -> BridgeOffset | None:
        """This tick's offset for ``m`` (None: nothing to add; updates the bridge: once a
        tick)."""
        tel = m.telemetry
        if tel is None or not m.finite or not m.complete:
            return None
        down = m.down
        zr, flow, seq = (None, None, 0) if down is None else (
            down.zrange_m, down.flow_counts, down.flow_seq)
        b = self.bridge
        was = b.bridging
        acc = tel.acc_g
        off = b.update(tel.t_s, m.pos_m.tolist(), m.vel_mps.tolist(), m.rpy_rad.tolist(),
                       m.rates_radps.tolist(), acc, zr, flow, seq,
                       enabled=not ctx.stage.on_wall)
        if b.bridging != was:
            self._note({
                "event": "estimate_bridge", "phase": ctx.phase,
                "detail": (f"the onboard estimate jumped (height {float(m.pos_m[2]):.3f} m, "
                           f"vz {float(m.vel_mps[2]):+.2f} m/s): x, y, z bridged on the host"
                           if b.bridging else
                           f"onboard estimate trusted again, offset kept "
                           f"({b.kept_x_m:+.3f}, {b.kept_y_m:+.3f}) m")})
        if not b.bridging and off.dx_m == 0.0 and off.dy_m == 0.0:
            return None
        return off

    def correct(self, m: Measured, ctx: CorrectionContext) -> Measured:
        """:meth:`update`, applied to a new view (``m`` is left as it was)."""
        off = self.update(m, ctx)
        return m if off is None else off.applied_to(m)
