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

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers.stages import Phase
from groundstation.flight.state import Measured
from groundstation.mission.model import Mission
from groundstation.mission.phases import MissionPhase

_GROUND, _FREE, _PERCH = MissionPhase.GROUND, MissionPhase.FREE, MissionPhase.PERCH

FLOOR_MARGIN_M = 0.05
CAUSES = ("link_loss", "low_battery", "geofence", "tumble", "nan", "overruns", "ui_loss")
POLICIES = ("hold", "land", "cut")


@dataclass(frozen=True, slots=True)
class Setpoint:
    """What goes to ``send_setpoint``: degrees, pitch > 0 nose down, yaw rate > 0 clockwise."""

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


def _finite(*xs: float) -> bool:
    return all(isinstance(x, (int, float)) and math.isfinite(x) for x in xs)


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
        lim = self.limits
        flags: set[str] = set()
        if not _finite(roll_deg, pitch_deg, yawrate_dps, thrust):
            self.nan_guards += 1
            if self.last.rate_mode:  # rates: hold still rather than repeat a rotation
                sp = Setpoint(0.0, 0.0, 0.0, self.last.thrust, frozenset({"nan_guard"}), True)
            else:
                sp = Setpoint(self.last.roll_deg, self.last.pitch_deg, 0.0, self.last.thrust,
                              frozenset({"nan_guard"}))
            self.last = sp
            return sp
        if rate_mode:
            b = lim.max_body_rate_dps
            r, p = min(max(roll_deg, -b), b), min(max(pitch_deg, -b), b)
            if (r, p) != (roll_deg, pitch_deg):
                flags.add("rate_clamped")
            y = min(max(yawrate_dps, -lim.max_yaw_rate_dps), lim.max_yaw_rate_dps)
            t = round(min(max(thrust, 0.0), float(lim.thrust_max)))
            sp = Setpoint(float(r), float(p), float(y), t, frozenset(flags), True)
            self.last = sp
            return sp
        tilt = lim.max_tilt_perch_deg if phase == Phase.PERCH else lim.max_tilt_free_deg
        r = min(max(roll_deg, -tilt), tilt)
        p = min(max(pitch_deg, -tilt), tilt)
        if (r, p) != (roll_deg, pitch_deg):
            flags.add("tilt_clamped")
        step = lim.max_angle_rate_dps * max(dt_s, 0.0)
        if step > 0.0 and not self.last.rate_mode:  # after rates there is no last angle
            r2 = min(max(r, self.last.roll_deg - step), self.last.roll_deg + step)
            p2 = min(max(p, self.last.pitch_deg - step), self.last.pitch_deg + step)
            if (r2, p2) != (r, p):
                flags.add("rate_limited")
            r, p = r2, p2
        y = min(max(yawrate_dps, -lim.max_yaw_rate_dps), lim.max_yaw_rate_dps)
        if y != yawrate_dps:
            flags.add("yaw_rate_clamped")
        t = round(min(max(thrust, 0.0), float(lim.thrust_max)))
        if abs(t - thrust) >= 1.0:
            flags.add("thrust_clamped")
        sp = Setpoint(float(r), float(p), float(y), t, frozenset(flags))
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


class FailsafeMonitor:
    def __init__(self, mission: Mission, config: FailsafeConfig | None = None) -> None:
        self.mission = mission
        self.config = config or FailsafeConfig.for_mission(mission)
        self.active: dict[str, Failsafe] = {}
        """Latched causes (cleared when the condition goes away)."""
        self.history: list[Failsafe] = []
        self._since: dict[str, float] = {}
        self._overruns: deque[float] = deque()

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
        """New failsafes this tick (each cause at most once until it clears)."""
        cfg = self.config
        found: dict[str, str] = {}
        if state_age_s > cfg.link_timeout_s:
            found["link_loss"] = f"no state telemetry for {state_age_s * 1000:.0f} ms"
        if measured.complete and not measured.finite and self._cond("nan", True, t_s,
                                                                     cfg.nan_hold_s):
            found["nan"] = "non-finite state estimate"
        elif measured.finite:
            self._since.pop("nan", None)
        tel = measured.telemetry
        if tel is not None and armed:
            vb = tel.battery_v
            low = vb is not None and vb < self.mission.safety.min_battery_v
            if self._cond("low_battery", low, t_s, cfg.low_battery_hold_s):
                found["low_battery"] = (f"battery {vb:.2f} V below "
                                        f"{self.mission.safety.min_battery_v:.2f} V")
            p = tuple(np.asarray(tel.pos_m, dtype=float).tolist())
            fence = self.mission.safety.geofence
            # the estimate reads a few cm below a floor-level bound while landed
            lifted = (p[0], p[1], p[2] + FLOOR_MARGIN_M if p[2] < fence.z_m[0] else p[2])
            if phase == MissionPhase.PERCH:
                # on the wall the flow is blind (tilt > 45°) and x, y drift in the estimate
                # while the wall holds them: only the height is checked
                lifted = (fence.x_m[0], fence.y_m[0], lifted[2])
            if not fence.contains(lifted):
                found["geofence"] = "outside the geofence at ({:.2f}, {:.2f}, {:.2f}) m".format(*p)
            roll, pitch = float(tel.rpy_rad[0]), float(tel.rpy_rad[1])
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, math.cos(roll) * math.cos(pitch)))))
            if self._cond("tumble", tilt > cfg.tumble_tilt_deg, t_s, cfg.tumble_hold_s):
                found["tumble"] = f"tilt {tilt:.0f}° beyond {cfg.tumble_tilt_deg:.0f}°"
        while self._overruns and self._overruns[0] < t_s - cfg.overrun_window_s:
            self._overruns.popleft()
        if len(self._overruns) >= cfg.overrun_limit:
            found["overruns"] = (f"{len(self._overruns)} loop overruns within "
                                 f"{cfg.overrun_window_s:g} s")
        if ui_age_s is not None and ui_age_s > cfg.ui_timeout_s:
            found["ui_loss"] = f"no UI heartbeat for {ui_age_s:.1f} s"

        for cause in list(self.active):
            if cause not in found:
                del self.active[cause]
        new = []
        for cause, detail in found.items():
            if cause in self.active:
                continue
            fs = Failsafe(cause, cfg.policy(cause, phase), phase, detail, t_s)
            self.active[cause] = fs
            self.history.append(fs)
            new.append(fs)
        return new
