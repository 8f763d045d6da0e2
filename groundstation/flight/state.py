"""From a telemetry snapshot to what the executor and the controllers read (SI, project signs).

The variable names are the firmware's (``stateEstimate.x`` …) whatever representation the log
plan packed them in; the plan decodes to the firmware's units (m, m/s, deg with the legacy
pitch sign, deg/s, g, mm, V), and the conversions to radians and right-handed angles happen
here, through :mod:`groundstation.link.conventions`, once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import itemgetter

import numpy as np

from controllers import RateLoopState, VehicleState
from groundstation.flight.telemetry_store import TelemetrySnapshot
from groundstation.link.conventions import (
    body_rates_from_firmware_dps,
    rate_integrals_from_firmware,
    rpy_from_firmware_deg,
)
from groundstation.mission.detection import Telemetry

POS = ("stateEstimate.x", "stateEstimate.y", "stateEstimate.z")
VEL = ("stateEstimate.vx", "stateEstimate.vy", "stateEstimate.vz")
ATT = ("stateEstimate.roll", "stateEstimate.pitch", "stateEstimate.yaw")
GYRO = ("gyro.x", "gyro.y", "gyro.z")
ACC = ("acc.x", "acc.y", "acc.z")
RATE_LOOP = ("pid_rate.roll_outI", "pid_rate.pitch_outI", "controller.yaw")
"""The firmware's loop state (optional: a TOC without it leaves ``rate_loop`` None)."""
FRONT = "range.front"
ZRANGE = "range.zrange"
FLOW = ("motion.deltaX", "motion.deltaY")
VBAT = "pm.vbat"
SUPERVISOR = "supervisor.info"
STATE_VARIABLES = POS + VEL + ATT
"""What a tick cannot do without."""
RANGER_INVALID_MM = 8000
"""cflib's rule (utils/multiranger.py): readings at or above this are no reading."""


def range_m(mm: float | None) -> float | None:
    """A ranger reading in metres, None when invalid (≥ 8000 mm, 0, or not a number)."""
    if mm is None or not math.isfinite(mm) or mm <= 0 or mm >= RANGER_INVALID_MM:
        return None
    return mm / 1000.0


@dataclass(frozen=True, slots=True)
class DownSensors:
    """The Flow deck as logged at one tick: what the host needs to estimate on its own when
    the onboard filter cannot be trusted (:mod:`groundstation.flight.estimation.bridge`)."""

    zrange_m: float | None
    """The down ranger (m; None: no valid reading)."""
    flow_counts: tuple[float, float] | None
    """The latest flow frame's ``(motion.deltaX, motion.deltaY)`` (counts; None: not
    logged)."""
    flow_seq: int
    """Samples of the flow's log block so far: a new value is a new frame."""


@dataclass(slots=True)
class Measured:
    """One tick's view of the vehicle, or why there is none.

    A record that nobody changes: a correction builds a new view (:meth:`shifted`,
    :meth:`with_height`, :meth:`corrected`) and leaves this one, and its arrays, as they were.
    Not frozen: a frozen dataclass pays an ``object.__setattr__`` per field, and one or two of
    these are built every tick."""

    telemetry: Telemetry | None
    pos_m: np.ndarray
    vel_mps: np.ndarray
    rpy_rad: np.ndarray
    rates_radps: np.ndarray
    finite: bool
    """False if any state variable is NaN/inf (the NaN failsafe keys on it)."""
    complete: bool
    """False until every state variable has arrived at least once."""
    rate_loop: RateLoopState | None = None
    """The firmware's rate integrals and yaw setpoint, when logged."""
    down: DownSensors | None = None
    """The Flow deck's ranger and flow, when logged."""

    def shifted(self, correction_m: np.ndarray, still_xy: bool = False,
                vel_correction_mps: np.ndarray | None = None) -> Measured:
        """The same view with ``correction_m`` added to the position (and
        ``vel_correction_mps`` to the velocity; ``still_xy``: no horizontal velocity): the
        flight's range aiding near the wall and its re-anchoring after it."""
        dv = vel_correction_mps is not None and bool(np.count_nonzero(vel_correction_mps))
        if not np.count_nonzero(correction_m) and not still_xy and not dv:
            return self
        pos = self.pos_m + correction_m
        vel = self.vel_mps + vel_correction_mps if dv else self.vel_mps.copy()
        if still_xy:
            vel[0:2] = 0.0
        return self._with(pos, vel)

    def with_height(self, z_m: float, vz_mps: float) -> Measured:
        """The same view with the height and vertical velocity replaced (the flight's
        height guard near the wall)."""
        pos = self.pos_m.copy()
        vel = self.vel_mps.copy()
        pos[2] = z_m
        vel[2] = vz_mps
        return self._with(pos, vel)

    def corrected(self, dx_m: float, dy_m: float, dvx_mps: float, still_xy: bool,
                  height: tuple[float, float] | None) -> Measured:
        """One tick's corrections in one view, as :meth:`shifted` by ``(dx_m, dy_m, 0)`` (and
        ``(dvx_mps, 0, 0)``; ``still_xy``: no horizontal velocity) and then, if ``height`` is
        ``(z_m, vz_mps)``, :meth:`with_height`: the same floats, one copy instead of two.
        ``self`` when nothing changes."""
        if not (dx_m != 0.0 or dy_m != 0.0 or still_xy or dvx_mps != 0.0) and height is None:
            return self  # (a NaN shift is a change, as count_nonzero counts it)
        view = self._with(self.pos_m.copy(), self.vel_mps.copy())
        view.correct_in_place(dx_m, dy_m, dvx_mps, still_xy, height)
        return view

    def correct_in_place(self, dx_m: float, dy_m: float, dvx_mps: float, still_xy: bool,
                         height: tuple[float, float] | None) -> None:
        """:meth:`corrected`'s corrections written into this view's own arrays (and so into
        its telemetry record's): for the one who just built it, before anyone else sees it
        (``StateCorrector.measure``), and for :meth:`corrected` on its copy."""
        dv = dvx_mps != 0.0
        shift = dx_m != 0.0 or dy_m != 0.0 or still_xy or dv
        if shift:  # element by element: numpy's item writes are cheaper than a slice's
            pos, vel = self.pos_m, self.vel_mps
            x, y, z = pos.tolist()
            pos[0] = x + dx_m
            pos[1] = y + dy_m
            pos[2] = z + 0.0
            if dv:
                vx, vy, vz = vel.tolist()
                vel[0] = vx + dvx_mps
                vel[1] = vy + 0.0
                vel[2] = vz + 0.0
            if still_xy:
                vel[0] = vel[1] = 0.0
        if height is not None:
            self.pos_m[2], self.vel_mps[2] = height

    def shift_in_place(self, dpos_m: tuple[float, float, float],
                       dvel_mps: tuple[float, float, float]) -> None:
        """Add an offset to this view's own position and velocity arrays (the bridge's,
        :mod:`groundstation.flight.estimation.bridge`): for the one who just built the view,
        before anyone else sees it."""
        pos, vel = self.pos_m, self.vel_mps
        for i in range(3):
            pos[i] += dpos_m[i]
            vel[i] += dvel_mps[i]

    def _with(self, pos: np.ndarray, vel: np.ndarray) -> Measured:
        """This view with a new position and velocity, in its telemetry record too (the
        executor reads that)."""
        tel = self.telemetry
        if tel is not None:
            tel = Telemetry(tel.t_s, pos, vel, tel.rpy_rad, tel.front_range_m, tel.acc_g,
                            tel.battery_v)
        return Measured(tel, pos, vel, self.rpy_rad, self.rates_radps, self.finite,
                        self.complete, self.rate_loop, self.down)

    def vehicle_state(self, t_s: float, contact: bool) -> VehicleState:
        """The controllers' view of this one at ``t_s`` (s) with the contact detector's
        verdict."""
        tel = self.telemetry
        if tel is None:
            front = acc_z = None
        else:
            front = tel.front_range_m
            acc = tel.acc_g
            acc_z = acc[2] if acc is not None else None
        # positional (t_s, pos_m, vel_mps, rpy_rad, rates_radps, contact, front_range_m,
        # rate_loop, acc_z_g): keywords cost a tenth of the call, once a tick or two
        return VehicleState(t_s, self.pos_m, self.vel_mps, self.rpy_rad, self.rates_radps,
                            contact, front, self.rate_loop, acc_z)


_NAN3 = np.full(3, math.nan)
_ZERO3 = (0.0, 0.0, 0.0)
_isfinite = math.isfinite
_state_of = itemgetter(*STATE_VARIABLES)
_gyro_of = itemgetter(*GYRO)
_acc_of = itemgetter(*ACC)
_rate_loop_of = itemgetter(*RATE_LOOP)


def _all_finite(xs: tuple[float, ...]) -> bool:
    """Whether every value is finite: their sum is (a NaN or an infinity carries into it)
    unless finite values overflow it, which only the element-wise test then tells."""
    return _isfinite(sum(xs)) or all(map(_isfinite, xs))


def measure(snap: TelemetrySnapshot, t_s: float) -> Measured:
    """This tick's view of ``snap`` at mission time ``t_s`` (s): SI units, the project's
    signs; arrays and records new for every call (nobody changes them). The position,
    velocity, attitude and rates are views of one new array (one allocation, not four)."""
    v = snap.values
    try:
        state = _state_of(v)
    except KeyError:
        return Measured(None, _NAN3.copy(), _NAN3.copy(), _NAN3.copy(),
                        np.zeros(3), False, False)
    # radians() of a finite value is finite, of a non-finite one not: the logged values say
    finite = _all_finite(state)
    try:
        gyro = _gyro_of(v)
    except KeyError:
        rates: tuple[float, ...] = _ZERO3
    else:
        rates = (body_rates_from_firmware_dps(*gyro)
                 if _all_finite(gyro) else _ZERO3)
    a = np.array((*state[0:6], *rpy_from_firmware_deg(*state[6:9]), *rates), dtype=float)
    pos, vel, rpy = a[0:3], a[3:6], a[6:9]
    rates_a = a[9:12]
    try:
        loop = _rate_loop(*_rate_loop_of(v))
    except KeyError:
        loop = None
    if not finite:
        return Measured(None, pos, vel, rpy, rates_a, False, True, loop)
    try:
        acc = _acc_of(v)
    except KeyError:
        acc = None
    else:
        if not _all_finite(acc):
            acc = None
    battery = v.get(VBAT)
    if battery is not None and not math.isfinite(battery):
        battery = None
    tel = Telemetry(t_s, pos, vel, rpy, range_m(v.get(FRONT)), acc, battery)
    return Measured(tel, pos, vel, rpy, rates_a, True, True, loop, _down(snap))


def _down(snap: TelemetrySnapshot) -> DownSensors | None:
    """The Flow deck's part of ``snap`` (None when neither the ranger nor the flow is
    logged)."""
    v = snap.values
    zr = v.get(ZRANGE)
    dx, dy = v.get(FLOW[0]), v.get(FLOW[1])
    if zr is None and dx is None:
        return None
    flow = None
    seq = 0
    if dx is not None and dy is not None and math.isfinite(dx) and math.isfinite(dy):
        flow = (dx, dy)
        block = snap.blocks_of.get(FLOW[0])
        stamp = snap.stamps.get(block) if block is not None else None
        seq = stamp.count if stamp is not None else 0
    return DownSensors(range_m(zr), flow, seq)


def _rate_loop(roll_out_i: float, pitch_out_i: float, yaw_deg: float) -> RateLoopState | None:
    roll_i, pitch_i = rate_integrals_from_firmware(roll_out_i, pitch_out_i)
    yaw = math.radians(yaw_deg)
    if not _all_finite((roll_i, pitch_i, yaw)):
        return None
    return RateLoopState(roll_i, pitch_i, yaw)
