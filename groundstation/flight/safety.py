"""The last word before a setpoint leaves, and the watchmen that decide a failsafe.

:class:`SafetyEnvelope` makes every RPYT setpoint finite and in range whatever the controller
produced: a NaN or inf anywhere gives the last good setpoint (level and idle before there is
one); angles are clamped to the phase's tilt limit and rate-limited, the yaw rate bounded, the
thrust an integer within 0..cap. It is deliberately dumb: no state but the last output, so a
controller bug cannot talk it out of its limits.

:class:`FailsafeMonitor` watches the telemetry and the loop for the conditions the issue
lists — link loss, low battery, geofence breach, tumble, NaN state, repeated overruns, UI
loss — and names the mission's policy for the current phase (hold, land, cut). Each cause
fires once and is latched until it clears, so a condition that persists is not re-applied
every tick, and everything is recorded by the caller with its cause.
"""

from __future__ import annotations

import functools
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from controllers.stages import Phase
from groundstation.flight.state import Measured
from groundstation.mission.model import Mission
from groundstation.mission.phases import MissionPhase

_GROUND, _FREE, _PERCH = MissionPhase.GROUND, MissionPhase.FREE, MissionPhase.PERCH

FLOOR_MARGIN_M = 0.05
CAUSES = ("link_loss", "low_battery", "geofence", "tumble", "nan", "overruns", "ui_loss")
POLICIES = ("hold", "land", "cut")


class Setpoint(NamedTuple):
    """What goes to ``send_setpoint``: degrees, pitch > 0 nose down, yaw rate > 0 clockwise.

    A named tuple, not a frozen dataclass: one is built every tick (the envelope's output),
    and a tuple is built at a quarter of the cost; it is just as immutable."""

    roll_deg: float
    pitch_deg: float
    yawrate_dps: float
    thrust: int
    flags: frozenset[str] = frozenset()
    rate_mode: bool = False
    """roll/pitch are body rates in deg/s (the firmware's rate stabilisation mode)."""

    def as_tuple(self) -> tuple[float, float, float, int]:
        return (self.roll_deg, self.pitch_deg, self.yawrate_dps, self.thrust)


IDLE = Setpoint(0.0, 0.0, 0.0, 0)
_new = tuple.__new__
"""``_new(Setpoint, (roll, pitch, yaw rate, thrust, flags, rate_mode))``: every field given,
without the named tuple's keyword-capable ``__new__`` (a third of the cost; the envelope
builds one every tick)."""


@dataclass(frozen=True, slots=True)
class EnvelopeLimits:
    max_tilt_free_deg: float = 30.0
    max_tilt_perch_deg: float = 58.0
    """Below the firmware's 60° tumble rule (docs/perch-physics.md, the tumble rule)."""
    max_angle_rate_dps: float = 720.0
    """A safety net well above the controllers' own rate limits and the perch ramp."""
    max_yaw_rate_dps: float = 200.0
    max_body_rate_dps: float = 300.0
    """Rate mode (the perch's pitch in contact): the roll and pitch rate commands."""
    thrust_max: int = 60000
    """The RPYT thrust cap."""


_REAL = (int, float)
"""What the envelope takes for a number (subclasses too: bool, numpy's float64)."""
_isfinite = math.isfinite


_NO_FLAGS: frozenset[str] = frozenset()
_NAN_GUARD = frozenset({"nan_guard"})
_RATE_CLAMPED = frozenset({"rate_clamped"})
_ANGLE_FLAG_NAMES = ("tilt_clamped", "rate_limited", "yaw_rate_clamped", "thrust_clamped")
_ANGLE_FLAGS = tuple(frozenset(name for bit, name in enumerate(_ANGLE_FLAG_NAMES) if m >> bit & 1)
                     for m in range(1 << len(_ANGLE_FLAG_NAMES)))
"""Angle mode's flag sets by bit mask (bit i: ``_ANGLE_FLAG_NAMES[i]``), built once."""


class SafetyEnvelope:
    def __init__(self, limits: EnvelopeLimits | None = None) -> None:
        self.limits = limits or EnvelopeLimits()
        self.last: Setpoint = IDLE
        self.nan_guards = 0
        """Setpoints replaced because the controller produced a non-finite value."""

    @classmethod
    def for_mission(cls, mission: Mission) -> SafetyEnvelope:
        cap = int(mission.vehicle.thrust_cap_cmd)
        return cls(EnvelopeLimits(max_tilt_free_deg=float(mission.safety.max_tilt_deg),
                                  thrust_max=max(0, min(cap, 65535))))

    def apply(self, roll_deg: float, pitch_deg: float, yawrate_dps: float, thrust: float,
              phase: str, dt_s: float, rate_mode: bool = False) -> Setpoint:
        """The setpoint that may leave for this command (see the module docstring): every
        value finite, angles (deg) or body rates (deg/s) and the yaw rate clamped, angles
        rate-limited from :attr:`last` over ``dt_s`` (s), the thrust an int in 0..cap. The
        clamps are ``min(max(x, lo), hi)`` written out (the same value, no calls)."""
        lim = self.limits
        last = self.last
        isf = _isfinite
        if not (isinstance(roll_deg, _REAL) and isf(roll_deg)
                and isinstance(pitch_deg, _REAL) and isf(pitch_deg)
                and isinstance(yawrate_dps, _REAL) and isf(yawrate_dps)
                and isinstance(thrust, _REAL) and isf(thrust)):
            self.nan_guards += 1
            if last.rate_mode:  # rates: hold still rather than repeat a rotation
                sp = Setpoint(0.0, 0.0, 0.0, last.thrust, _NAN_GUARD, True)
            else:
                sp = Setpoint(last.roll_deg, last.pitch_deg, 0.0, last.thrust, _NAN_GUARD)
            self.last = sp
            return sp
        ymax = lim.max_yaw_rate_dps
        y = -ymax if -ymax > yawrate_dps else yawrate_dps
        y = ymax if ymax < y else y
        t = 0.0 if thrust < 0.0 else thrust
        tmax = float(lim.thrust_max)
        t = round(tmax if tmax < t else t)
        if rate_mode:
            b = lim.max_body_rate_dps
            r = -b if -b > roll_deg else roll_deg
            r = b if b < r else r
            p = -b if -b > pitch_deg else pitch_deg
            p = b if b < p else p
            sp = _new(Setpoint, (float(r), float(p), float(y), t,
                                 _RATE_CLAMPED if r != roll_deg or p != pitch_deg else _NO_FLAGS,
                                 True))
            self.last = sp
            return sp
        mask = 0
        tilt = lim.max_tilt_perch_deg if phase == Phase.PERCH else lim.max_tilt_free_deg
        r = -tilt if -tilt > roll_deg else roll_deg
        r = tilt if tilt < r else r
        p = -tilt if -tilt > pitch_deg else pitch_deg
        p = tilt if tilt < p else p
        if r != roll_deg or p != pitch_deg:
            mask = 1  # tilt_clamped
        step = lim.max_angle_rate_dps * (0.0 if dt_s < 0.0 else dt_s)
        if step > 0.0 and not last.rate_mode:  # after rates there is no last angle
            lo, hi = last.roll_deg - step, last.roll_deg + step
            r2 = lo if lo > r else r
            r2 = hi if hi < r2 else r2
            lo, hi = last.pitch_deg - step, last.pitch_deg + step
            p2 = lo if lo > p else p
            p2 = hi if hi < p2 else p2
            if r2 != r or p2 != p:
                mask |= 2  # rate_limited
            r, p = r2, p2
        if y != yawrate_dps:
            mask |= 4  # yaw_rate_clamped
        if abs(t - thrust) >= 1.0:
            mask |= 8  # thrust_clamped
        sp = _new(Setpoint, (float(r), float(p), float(y), t, _ANGLE_FLAGS[mask], False))
        self.last = sp
        return sp

    def reset_to(self, sp: Setpoint) -> None:
        """Make ``sp`` the reference of the rate limit (after the thrust unlock)."""
        self.last = sp


@dataclass(frozen=True, slots=True)
class FailsafeConfig:
    link_timeout_s: float = 0.1
    """No state telemetry for this long = link lost (10 missed samples at 100 Hz)."""
    low_battery_hold_s: float = 1.0
    """The battery must stay below the mission's minimum this long (load sags are brief)."""
    tumble_tilt_deg: float = 70.0
    """Tilt beyond which the vehicle is tumbling (the perch sits at 57°) ..."""
    tumble_hold_s: float = 0.3
    """... for this long."""
    nan_hold_s: float = 0.05
    overrun_limit: int = 10
    """This many overruns ..."""
    overrun_window_s: float = 1.0
    """... within this window."""
    ui_timeout_s: float = 1.0
    """No heartbeat from an attached UI for this long = UI lost."""
    geofence_margin_m: float = 0.0
    policies: dict[str, dict[str, str]] = field(default_factory=dict)
    """cause → phase → policy; see :meth:`for_mission` for the defaults."""

    @classmethod
    def for_mission(cls, mission: Mission, **overrides: float) -> FailsafeConfig:
        link = dict(mission.safety.link_loss)
        policies = {
            "link_loss": link,
            "ui_loss": link,
            "nan": link,
            "low_battery": {_GROUND: "cut", _FREE: "land", _PERCH: "land"},
            "geofence": {_GROUND: "cut", _FREE: "land", _PERCH: "land"},
            "tumble": {_GROUND: "cut", _FREE: "cut", _PERCH: "cut"},
            "overruns": {_GROUND: "cut", _FREE: "land", _PERCH: "land"},
        }
        values: dict[str, Any] = {"link_timeout_s": mission.safety.link_timeout_s}
        values.update(overrides)
        return cls(policies=policies, **values)

    def policy(self, cause: str, phase: str) -> str:
        p = self.policies.get(cause, {}).get(phase)
        if p in POLICIES:
            return p
        return "cut" if phase == MissionPhase.GROUND else "land"


@dataclass(frozen=True, slots=True)
class Failsafe:
    cause: str
    policy: str
    phase: str
    detail: str
    t_s: float


UPRIGHT_COS_MARGIN = 1e-6
"""A tilt's cosine this far above the limit's is within the limit whatever the rounding of
``degrees(acos(·))`` (1e-6 in the cosine is ≥ 5.7e-5°; the rounding is ~1e-13°)."""


@functools.cache
def upright_cos(limit_deg: float) -> float:
    """A cosine above which a tilt is certainly below ``limit_deg`` (2.0, i.e. never, for a
    limit too near 0° or 180° for the margin to hold): the tumble check needs ``acos``
    only near or beyond the limit."""
    if not 1.0 <= limit_deg <= 179.0:
        return 2.0
    return math.cos(math.radians(limit_deg)) + UPRIGHT_COS_MARGIN


class FailsafeMonitor:
    """The failsafe conditions of the module docstring, every one checked on every tick
    (:meth:`check`); the mission's limits are read once, at construction (a mission is
    frozen)."""

    def __init__(self, mission: Mission, config: FailsafeConfig | None = None) -> None:
        self.mission = mission
        self.config = config or FailsafeConfig.for_mission(mission)
        self.active: dict[str, Failsafe] = {}
        """Latched causes (cleared when the condition goes away)."""
        self.history: list[Failsafe] = []
        self._since: dict[str, float] = {}
        self._overruns: deque[float] = deque()
        safety = mission.safety
        self._min_battery_v = safety.min_battery_v
        fence = safety.geofence
        (x0, x1), (y0, y1), z = fence.x_m, fence.y_m, fence.z_m
        self._fence = ((x0, x1), (y0, y1), tuple(z))
        """The geofence's (min, max) per axis, m."""
        self._corner_inside = x0 <= x1 and y0 <= y1
        """Whether the fence's corner (x min, y min) is inside it horizontally: on the wall
        only the height is fenced, as the height at that corner."""

    def _cond(self, name: str, holds: bool, t_s: float, hold_s: float) -> bool:
        """True once ``holds`` has been true for ``hold_s``."""
        if not holds:
            self._since.pop(name, None)
            return False
        t0 = self._since.setdefault(name, t_s)
        return t_s - t0 >= hold_s - 1e-9

    def note_overrun(self, t_s: float) -> None:
        self._overruns.append(t_s)

    def check(self, t_s: float, phase: str, measured: Measured, state_age_s: float,
              ui_age_s: float | None, armed: bool) -> list[Failsafe]:
        """New failsafes this tick (each cause at most once until it clears), in a fixed
        order: link loss, NaN, low battery, geofence, tumble, overruns, UI loss."""
        cfg = self.config
        cond = self._cond
        found: list[tuple[str, str]] = []
        if state_age_s > cfg.link_timeout_s:
            found.append(("link_loss", f"no state telemetry for {state_age_s * 1000:.0f} ms"))
        if measured.complete and not measured.finite and cond("nan", True, t_s, cfg.nan_hold_s):
            found.append(("nan", "non-finite state estimate"))
        elif measured.finite:
            self._since.pop("nan", None)
        tel = measured.telemetry
        if tel is not None and armed:
            vb = tel.battery_v
            low = vb is not None and vb < self._min_battery_v
            if cond("low_battery", low, t_s, cfg.low_battery_hold_s):
                found.append(("low_battery", f"battery {vb:.2f} V below "
                                             f"{self._min_battery_v:.2f} V"))
            pos = tel.pos_m
            x, y, z = pos.tolist() if type(pos) is np.ndarray else pos
            x, y, z = float(x), float(y), float(z)
            (x0, x1), (y0, y1), (z0, z1) = self._fence
            # the estimate reads a few cm below a floor-level bound while landed
            lz = z + FLOOR_MARGIN_M if z < z0 else z
            if phase == MissionPhase.PERCH:
                # on the wall the flow is blind (tilt > 45°) and x, y drift in the estimate
                # while the wall holds them: only the height is checked
                inside = self._corner_inside and z0 <= lz <= z1
            else:
                inside = x0 <= x <= x1 and y0 <= y <= y1 and z0 <= lz <= z1
            if not inside:
                found.append(("geofence",
                              f"outside the geofence at ({x:.2f}, {y:.2f}, {z:.2f}) m"))
            rpy = tel.rpy_rad
            roll, pitch = float(rpy[0]), float(rpy[1])
            c = math.cos(roll) * math.cos(pitch)  # the cosine of the tilt
            limit = cfg.tumble_tilt_deg
            if c > upright_cos(limit):  # clearly within the limit
                tumbling, tilt = False, 0.0
            else:
                c = c if c < 1.0 else 1.0  # max(-1.0, min(1.0, c)) written out
                tilt = math.degrees(math.acos(c if c > -1.0 else -1.0))
                tumbling = tilt > limit
            if cond("tumble", tumbling, t_s, cfg.tumble_hold_s):
                found.append(("tumble", f"tilt {tilt:.0f}° beyond {limit:.0f}°"))
        overruns = self._overruns
        if overruns:
            while overruns and overruns[0] < t_s - cfg.overrun_window_s:
                overruns.popleft()
            if len(overruns) >= cfg.overrun_limit:
                found.append(("overruns", f"{len(overruns)} loop overruns within "
                                          f"{cfg.overrun_window_s:g} s"))
        if ui_age_s is not None and ui_age_s > cfg.ui_timeout_s:
            found.append(("ui_loss", f"no UI heartbeat for {ui_age_s:.1f} s"))

        active = self.active
        if not found:  # the usual tick: nothing holds, so nothing stays latched
            if active:
                active.clear()
            return []
        if active:
            causes = {cause for cause, _ in found}
            for cause in list(active):
                if cause not in causes:
                    del active[cause]
        new = []
        for cause, detail in found:
            if cause in active:
                continue
            fs = Failsafe(cause, cfg.policy(cause, phase), phase, detail, t_s)
            active[cause] = fs
            self.history.append(fs)
            new.append(fs)
        return new
