"""Wall contact and "perched" from telemetry alone: the Crazyflie has no force sensor.

Evidence of contact (see docs/perch-physics.md, the perch's physics):

- the **front ranger**: its ray (cos θ, 0, −sin θ) meets the wall at range·cos θ ahead of the
  vehicle. Perched at θ = 1 rad with the CoM 0.047 m from the wall it reads ≈ 0.09 m, i.e.
  ≈ 0.05 m horizontally, while at a 0.2 m stand-off it reads 0.2 m; so the *horizontal*
  projection is compared with ``contact_distance_m`` (0.08 m ≈ the prop-guard reach), which
  does not depend on the pitch at which the wall is met.
- an **x-deceleration spike**: the wall's normal force enters the specific force, so an impact
  while pitched toward the wall shows as a negative world-x acceleration.

The ranger updates at 10 Hz and drops readings, so contact is only declared lost after
``contact_lost_after_s`` (50 ms) without any evidence.

"Perched" (what can be measured of it): contact held, |θ − θ_d| < 0.1 rad, |φ| < 0.1 rad,
|v| < 0.05 m/s and no tumble by the firmware's rule (tilt beyond 60°, acc.z < 0.5 g, held for
``tumble_after_s``, 1 s, docs/perch-physics.md: a hold that swings past 60° for a moment is no
tumble), all held together for ``perched_after_s`` (2 s). The speed is the estimate's only
while nearly level: pitched on the wall the flow deck looks at the wall and the estimate's
velocity drifts by ≈ 0.1 m/s, so in contact beyond ``still_tilt_rad`` "still" means the
horizontal front range and the pitch both steady over ``still_window_s`` (|d(range·cos θ)/dt|
< 0.05 m/s, |dθ/dt| < ``still_pitch_rate_radps``) and the vertical estimated speed < 0.05 m/s
(until the window has filled, the whole estimated speed).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import repeat
from operator import mul, sub

from groundstation.geometry import rotation_from_euler

DETECTION_EVENTS = ("contact", "contact_lost", "perched")


@dataclass(frozen=True, slots=True, init=False)
class Telemetry:
    """What the executor sees of the vehicle at one tick (SI units; None = not available).

    ``acc_g`` is the body-frame accelerometer (specific force) in g, as the firmware logs it;
    ``front_range_m`` is None when the Multi-ranger reading is invalid or out of range.
    """

    t_s: float
    pos_m: Sequence[float]
    vel_mps: Sequence[float]
    rpy_rad: Sequence[float]
    front_range_m: float | None = None
    acc_g: Sequence[float] | None = None
    battery_v: float | None = None

    def __init__(
        self,
        t_s: float,
        pos_m: Sequence[float],
        vel_mps: Sequence[float],
        rpy_rad: Sequence[float],
        front_range_m: float | None = None,
        acc_g: Sequence[float] | None = None,
        battery_v: float | None = None,
    ) -> None:
        """The values as given. Built every tick: the slots are set through their own
        descriptors (a frozen dataclass's ``__init__`` goes through ``object.__setattr__``,
        about twice the cost); the class still refuses changes afterwards."""
        put_t, put_p, put_v, put_rpy, put_r, put_a, put_b = _TELEMETRY_SETTERS
        put_t(self, t_s)
        put_p(self, pos_m)
        put_v(self, vel_mps)
        put_rpy(self, rpy_rad)
        put_r(self, front_range_m)
        put_a(self, acc_g)
        put_b(self, battery_v)


_TELEMETRY_SETTERS = tuple(Telemetry.__dict__[n].__set__ for n in (
    "t_s", "pos_m", "vel_mps", "rpy_rad", "front_range_m", "acc_g", "battery_v"))


@dataclass(frozen=True, slots=True)
class DetectionConfig:
    contact_distance_m: float = 0.08
    """Horizontal distance to the wall along the front ray (range·cos θ) that counts as touching."""
    contact_lost_after_s: float = 0.05
    """Contact ends only after this long without evidence (hysteresis over ranger drop-outs)."""
    spike_decel_g: float = 0.5
    """World-x deceleration (in g) that counts as an impact ..."""
    spike_min_pitch_rad: float = 0.2
    """... but only while pitched toward the wall at least this much."""
    perched_theta_tol_rad: float = 0.1
    perched_roll_tol_rad: float = 0.1
    perched_speed_mps: float = 0.05
    max_tilt_rad: float = math.radians(60.0)
    """The firmware's tumble rule: acc.z < 0.5 g, i.e. a tilt beyond this on the wall ..."""
    tumble_after_s: float = 1.0
    """... held this long (s, the firmware's own time)."""
    perched_after_s: float = 2.0
    """All perched conditions must hold together this long."""
    still_tilt_rad: float = 0.35
    """In contact and tilted beyond this, "still" comes from the front range and the pitch,
    not from the (drifting) velocity estimate."""
    still_window_s: float = 0.5
    still_pitch_rate_radps: float = 0.3
    """The hold's slow pitch oscillation (±0.05 rad, ≈ 1.4 s) peaks at ≈ 0.2 rad/s."""


@dataclass(frozen=True, slots=True)
class DetectionEvent:
    t_s: float
    event: str
    """One of :data:`DETECTION_EVENTS`."""
    detail: str = ""


def world_x_accel_g(rpy_rad: Sequence[float], acc_g: Sequence[float]) -> float:
    """World-x acceleration in g from the body specific force (gravity has no x component).

    R = Rz(ψ)·Ry(θ)·Rx(φ) with the project's signs (θ > 0 nose down, φ > 0 right side down).
    """
    r00, r01, r02, *_ = rotation_from_euler(*(float(a) for a in rpy_rad))
    fx, fy, fz = (float(a) for a in acc_g)
    return r00 * fx + r01 * fy + r02 * fz


def _slope(ts: Sequence[float], vs: Sequence[float]) -> float | None:
    """Least-squares slope of the points (``ts[k]``, ``vs[k]``); None for fewer than two
    distinct times. Two passes (means, then centred sums), each a left-to-right ``sum``."""
    n = len(ts)
    if n < 2:
        return None
    mt = sum(ts) / n
    mv = sum(vs) / n
    dts = list(map(sub, ts, repeat(mt)))
    den = sum(map(math.pow, dts, repeat(2.0)))  # math.pow(d, 2.0) is d ** 2 (libm pow)
    if den <= 0.0:
        return None
    return sum(map(mul, dts, map(sub, vs, repeat(mv)))) / den


def tilt_rad(roll_rad: float, pitch_rad: float) -> float:
    """Angle between body z and world z."""
    c = math.cos(roll_rad) * math.cos(pitch_rad)
    # max(−1, min(1, c)) spelled as its comparisons (NaN → 1, as min(1.0, NaN) gives)
    c = c if c < 1.0 else 1.0
    return math.acos(c if c > -1.0 else -1.0)


class ContactDetector:
    """Contact (with hysteresis) and perched, updated once per tick from :class:`Telemetry`."""

    def __init__(self, config: DetectionConfig | None = None) -> None:
        self.config = config or DetectionConfig()
        cfg = self.config
        self._keep_s = cfg.still_window_s + 1e-9
        """A sample older than this (s) has left the still window."""
        self._filled_s = 0.6 * cfg.still_window_s
        """The window has filled once it spans this long (s)."""
        self._ranged_span_s = 0.3 * cfg.still_window_s
        """The wall speed needs readings spanning this long (s)."""
        self.reset()

    def reset(self) -> None:
        self.contact = False
        self.perched = False
        self.evidence: str | None = None
        """What supported contact at the last tick: "range", "spike", or None."""
        self.last_evidence_s: float | None = None
        self.conditions_since_s: float | None = None
        """When all perched conditions started to hold together (None = not holding)."""
        self.perched_since_s: float | None = None
        self.tilted_since_s: float | None = None
        """Since when the tilt is beyond ``max_tilt_rad`` (None: it is not)."""
        self._tumbled = False
        """The tilt has been beyond ``max_tilt_rad`` for ``tumble_after_s`` (the firmware's
        tumble rule), as of the last :meth:`update`."""
        self._hist_t: deque[float] = deque()
        """The sample times over the last ``still_window_s`` (oldest first) ..."""
        self._hist_pitch: deque[float] = deque()
        """... the pitch at each ..."""
        self._hist_z: deque[float] = deque()
        """... the height estimate at each ..."""
        self._ranged: deque[tuple[int, float, float]] = deque()
        """... and (sample number, t, horizontal front range) of those with a reading."""
        self._samples = 0
        """Samples noted so far (numbers the window's entries)."""
        self._window_filled = False
        """The window spans enough time for the rates below."""
        self._climb: tuple[int, float | None] | None = None
        """:attr:`climb_rate_mps` and the sample count it was computed at."""
        self.wall_speed_mps: float | None = None
        """Closing speed from the front range over the window (None: not enough readings)."""
        self.pitch_rate_radps: float | None = None

    def _note_wall(self, t: float, pitch: float, z: float, horizontal: float | None) -> None:
        """Add the sample at ``t`` (its pitch, height and horizontal front range, None
        without a reading) to the still window and update the window's rates."""
        ts, pitches, zs, ranged = self._hist_t, self._hist_pitch, self._hist_z, self._ranged
        ts.append(t)
        pitches.append(pitch)
        zs.append(z)
        if horizontal is not None:
            ranged.append((self._samples, t, horizontal))
        self._samples += 1
        keep_s = self._keep_s
        while ts and t - ts[0] > keep_s:
            ts.popleft()
            pitches.popleft()
            zs.popleft()
        first = self._samples - len(ts)
        while ranged and ranged[0][0] < first:
            ranged.popleft()
        span = t - ts[0]
        self._window_filled = span >= self._filled_s
        if not self._window_filled:
            self.wall_speed_mps = self.pitch_rate_radps = None
            return
        self.pitch_rate_radps = (pitch - pitches[0]) / span
        if len(ranged) >= 2 and ranged[-1][1] - ranged[0][1] >= self._ranged_span_s:
            _, t0, h0 = ranged[0]
            _, t1, h1 = ranged[-1]
            self.wall_speed_mps = (h1 - h0) / (t1 - t0)
        else:
            self.wall_speed_mps = None

    @property
    def climb_rate_mps(self) -> float | None:
        """Vertical speed as the height estimate's slope over the window (None until it has
        filled): on the wall the estimator's own vz wanders by ±0.05 m/s (the down ranger
        sees the floor through a tilted cone), which would end a steady perch every few
        seconds. Computed when read (only a tilted contact needs it), once per sample."""
        if self._climb is None or self._climb[0] != self._samples:
            climb = _slope(self._hist_t, self._hist_z) if self._window_filled else None
            self._climb = (self._samples, climb)
        return self._climb[1]

    def _still(self, tel: Telemetry, tilt: float) -> bool:
        """Still enough to be perched; ``tilt`` is :func:`tilt_rad` of ``tel``'s attitude."""
        cfg = self.config
        wall_speed, pitch_rate = self.wall_speed_mps, self.pitch_rate_radps
        if self.contact and tilt > cfg.still_tilt_rad \
                and wall_speed is not None and pitch_rate is not None:
            # the height estimate (the down ranger's cone) stays usable, as a slope over the
            # window; the horizontal one drifts with the flow deck looking at the wall. A
            # wall speed means a filled window (≥ 2 samples ≥ 0.3 s apart), where the climb
            # rate is a number: it is computed (the costly one) only when the others pass
            if not (abs(wall_speed) < cfg.perched_speed_mps
                    and abs(pitch_rate) < cfg.still_pitch_rate_radps):
                return False
            climb = self.climb_rate_mps
            if climb is not None:
                return abs(climb) < cfg.perched_speed_mps
        v = tel.vel_mps
        # ``** 2`` (libm pow), added in the order ``sum`` over the components adds them
        speed = math.sqrt(float(v[0]) ** 2 + float(v[1]) ** 2 + float(v[2]) ** 2)
        return speed < cfg.perched_speed_mps

    def _evidence(self, tel: Telemetry, pitch: float, horizontal: float | None) -> str | None:
        """What says the vehicle touches the wall now (``pitch`` and ``horizontal``, the
        front range's horizontal part, are ``tel``'s)."""
        cfg = self.config
        if horizontal is not None and 0.0 < horizontal < cfg.contact_distance_m:
            return "range"
        if tel.acc_g is not None and pitch > cfg.spike_min_pitch_rad:
            ax = world_x_accel_g(tel.rpy_rad, tel.acc_g)
            if math.isfinite(ax) and ax < -cfg.spike_decel_g:
                return "spike"
        return None

    def perched_conditions(self, tel: Telemetry, theta_d_rad: float) -> list[str]:
        """The perched conditions that fail now (empty = all hold); for messages and tests."""
        cfg = self.config
        roll, pitch = float(tel.rpy_rad[0]), float(tel.rpy_rad[1])
        tilt = tilt_rad(roll, pitch)
        failing = []
        if not self.contact:
            failing.append("no contact")
        if not abs(pitch - theta_d_rad) < cfg.perched_theta_tol_rad:
            failing.append("|θ-θd|")
        if not abs(roll) < cfg.perched_roll_tol_rad:
            failing.append("|φ|")
        if not self._still(tel, tilt):
            failing.append("|v|")
        if self._tumbled:
            failing.append("tilt")
        return failing

    def _conditions_hold(self, tel: Telemetry, pitch: float, theta_d_rad: float) -> bool:
        """All perched conditions hold now (:meth:`perched_conditions` would be empty): the
        same tests, cheapest first, up to the first that fails (none has a side effect);
        ``pitch`` is ``tel``'s."""
        if not self.contact or self._tumbled:
            return False
        cfg = self.config
        roll = float(tel.rpy_rad[0])
        if not (abs(pitch - theta_d_rad) < cfg.perched_theta_tol_rad
                and abs(roll) < cfg.perched_roll_tol_rad):
            return False
        return self._still(tel, tilt_rad(roll, pitch))

    def update(self, tel: Telemetry, theta_d_rad: float) -> list[DetectionEvent]:
        """Feed one sample; ``theta_d_rad`` is the pitch the vehicle should settle at (the goal
        of the current perch pose, not the ramp's instantaneous value)."""
        cfg = self.config
        t = float(tel.t_s)
        events: list[DetectionEvent] = []
        pitch = float(tel.rpy_rad[1])
        r = tel.front_range_m
        horizontal = r * math.cos(pitch) if r is not None and math.isfinite(r) and r > 0.0 \
            else None
        self._note_wall(t, pitch, float(tel.pos_m[2]), horizontal)
        if not tilt_rad(float(tel.rpy_rad[0]), pitch) > cfg.max_tilt_rad:
            self.tilted_since_s = None
        elif self.tilted_since_s is None:
            self.tilted_since_s = t
        since = self.tilted_since_s
        self._tumbled = since is not None and t - since >= cfg.tumble_after_s - 1e-9
        self.evidence = self._evidence(tel, pitch, horizontal)
        if self.evidence is not None:
            self.last_evidence_s = t
            if not self.contact:
                self.contact = True
                events.append(DetectionEvent(t, "contact", f"evidence: {self.evidence}"))
        elif self.contact and (
            self.last_evidence_s is None or t - self.last_evidence_s > cfg.contact_lost_after_s
        ):
            self.contact = False
            gap = 0.0 if self.last_evidence_s is None else t - self.last_evidence_s
            events.append(DetectionEvent(t, "contact_lost", f"no evidence for {gap:.3f} s"))

        if not self._conditions_hold(tel, pitch, theta_d_rad):
            self.conditions_since_s = None
            self.perched = False
            self.perched_since_s = None
        else:
            if self.conditions_since_s is None:
                self.conditions_since_s = t
            if not self.perched and t - self.conditions_since_s >= cfg.perched_after_s - 1e-9:
                self.perched = True
                self.perched_since_s = t
                events.append(DetectionEvent(
                    t, "perched", f"conditions held {t - self.conditions_since_s:.2f} s"))
        return events
