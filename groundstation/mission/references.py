"""Smooth references for the feed-forward laws: r, ṙ, r̈ (and θ, θ̇, θ̈) as quintic segments.

The controllers are feedback-linearising, so ẍ_d enters the command directly (see
docs/perch-physics.md, the control laws): a reference with a jump in ṙ or r̈ kicks the
vehicle. Every segment here is a quintic per axis that starts from a given (p, v, a) and
ends at rest (or at a given cruise velocity with zero acceleration), so chaining segments by
starting each one from the *current reference* sample keeps r and ṙ (and r̈) continuous at
every step and phase change. Starting from the vehicle's measured state instead would put its
tracking error into the reference as a jump.

Axes are (x, y, z, θ): world position in metres and the perch pitch θ_d in radians.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

MIN_JERK_PEAK_FACTOR = 1.875
"""Peak speed of a rest-to-rest minimum-jerk move is 1.875·d/T (at τ = ½)."""
SMOOTHSTEP_PEAK_FACTOR = 1.5
"""Peak acceleration of a cubic-smoothstep velocity change Δv over T is 1.5·Δv/T."""


def min_jerk_duration_s(distance_m: float, speed_mps: float) -> float:
    """Shortest rest-to-rest minimum-jerk time whose peak speed stays ≤ ``speed_mps``."""
    if speed_mps <= 0.0 or not math.isfinite(speed_mps):
        raise ValueError(f"speed_mps must be > 0, got {speed_mps!r}")
    return MIN_JERK_PEAK_FACTOR * abs(distance_m) / speed_mps


def min_jerk_peak_speed_mps(distance_m: float, duration_s: float) -> float:
    """Peak speed of a rest-to-rest minimum-jerk move of ``distance_m`` over ``duration_s``."""
    return MIN_JERK_PEAK_FACTOR * abs(distance_m) / duration_s


def blend_duration_s(delta_v_mps: float, accel_mps2: float) -> float:
    """Time for a smooth velocity change Δv whose peak acceleration stays ≤ ``accel_mps2``."""
    if accel_mps2 <= 0.0:
        raise ValueError(f"accel_mps2 must be > 0, got {accel_mps2!r}")
    return SMOOTHSTEP_PEAK_FACTOR * abs(delta_v_mps) / accel_mps2


def quintic_coeffs(
    p0: float, v0: float, a0: float, p1: float, v1: float, a1: float, duration_s: float
) -> tuple[float, float, float, float, float, float]:
    """Coefficients c0..c5 of p(t) = Σ cᵢ tⁱ meeting (p, v, a) at t = 0 and t = T.

    With v0 = a0 = v1 = a1 = 0 this is the minimum-jerk 10τ³ − 15τ⁴ + 6τ⁵.
    """
    T = float(duration_s)
    if T <= 0.0:
        raise ValueError(f"duration_s must be > 0, got {duration_s!r}")
    h = p1 - p0
    T2 = T * T
    T3 = T2 * T
    c3 = (20.0 * h - (8.0 * v1 + 12.0 * v0) * T - (3.0 * a0 - a1) * T2) / (2.0 * T3)
    c4 = (-30.0 * h + (14.0 * v1 + 16.0 * v0) * T + (3.0 * a0 - 2.0 * a1) * T2) / (2.0 * T3 * T)
    c5 = (12.0 * h - 6.0 * (v1 + v0) * T + (a1 - a0) * T2) / (2.0 * T3 * T2)
    return (p0, v0, 0.5 * a0, c3, c4, c5)


@dataclass(frozen=True, slots=True)
class Quintic:
    """One axis from ``t0_s`` over ``duration_s``; after the end it continues at its end
    velocity with zero acceleration (so a cruise is a quintic that ends moving).

    Sampled every tick: the derivatives' coefficients and the values at both ends are
    computed once, when it is built (the same operations as at a sample, so the same
    floats)."""

    t0_s: float
    duration_s: float
    coeffs: tuple[float, float, float, float, float, float]
    _dcoeffs: tuple[float, float, float, float, float] = field(
        init=False, repr=False, compare=False)
    """(2c₂, 3c₃, 4c₄, 6c₃, 12c₄): the constant factors of ṗ's and p̈'s polynomials."""
    _start: tuple[float, float, float] = field(init=False, repr=False, compare=False)
    """(p, ṗ, p̈) at the start (τ = 0)."""
    _end: tuple[float, float, float] = field(init=False, repr=False, compare=False)
    """(p, ṗ, p̈) at the end (τ = ``duration_s``)."""

    def __post_init__(self) -> None:
        _, _, c2, c3, c4, _ = self.coeffs
        object.__setattr__(self, "_dcoeffs", (2.0 * c2, 3.0 * c3, 4.0 * c4, 6.0 * c3, 12.0 * c4))
        object.__setattr__(self, "_start", self._poly(0.0))
        object.__setattr__(self, "_end", self._poly(self.duration_s))

    @classmethod
    def constant(cls, value: float, t0_s: float) -> Quintic:
        return cls(t0_s, 0.0, (value, 0.0, 0.0, 0.0, 0.0, 0.0))

    @classmethod
    def between(
        cls,
        t0_s: float,
        duration_s: float,
        start: tuple[float, float, float],
        end: tuple[float, float, float],
    ) -> Quintic:
        """From ``start`` = (p, v, a) to ``end`` = (p, v, a) over ``duration_s``."""
        return cls(t0_s, float(duration_s), quintic_coeffs(*start, *end, duration_s))

    @property
    def end_s(self) -> float:
        return self.t0_s + self.duration_s

    def _poly(self, tau_s: float) -> tuple[float, float, float]:
        """(p, ṗ, p̈) of the polynomial at ``tau_s`` after the start (Horner, from c₅ down;
        the factors 5 and 20 of c₅ multiply τ first, as written)."""
        c0, c1, c2, c3, c4, c5 = self.coeffs
        k2, k3, k4, k6, k12 = self._dcoeffs
        t = tau_s
        p = c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * c5))))
        v = c1 + t * (k2 + t * (k3 + t * (k4 + t * 5.0 * c5)))
        a = k2 + t * (k6 + t * (k12 + t * 20.0 * c5))
        return p, v, a

    def end_value(self) -> tuple[float, float, float]:
        return self._end

    def sample(self, t_s: float) -> tuple[float, float, float]:
        """(p, ṗ, p̈) at ``t_s``; before the start the start values, after the end the end
        position moving on at the end velocity."""
        dt = t_s - self.t0_s
        if dt <= 0.0:
            return self._start
        d = self.duration_s
        if dt <= d:
            # _poly, inline (four axes sampled every tick)
            c0, c1, c2, c3, c4, c5 = self.coeffs
            k2, k3, k4, k6, k12 = self._dcoeffs
            return (c0 + dt * (c1 + dt * (c2 + dt * (c3 + dt * (c4 + dt * c5)))),
                    c1 + dt * (k2 + dt * (k3 + dt * (k4 + dt * 5.0 * c5))),
                    k2 + dt * (k6 + dt * (k12 + dt * 20.0 * c5)))
        p, v, _ = self._end
        return p + v * (dt - d), v, 0.0


@dataclass(slots=True)
class RefSample:
    """The reference at one instant: position with two derivatives, and the pitch θ_d with
    two derivatives (θ̇, θ̈ are not sent — :class:`controllers.Reference` carries θ_d only —
    but they keep θ continuous across segments and are recorded).

    Read-only once made (one is built every tick, and a frozen dataclass's checked
    assignments cost twice a plain one's): the track hands the same sample to every reader
    of a tick, and its arrays become the tick's :class:`controllers.Reference`'s."""

    pos_m: np.ndarray
    vel_mps: np.ndarray
    acc_mps2: np.ndarray
    theta_rad: float = 0.0
    theta_rate_radps: float = 0.0
    theta_acc_radps2: float = 0.0

    @classmethod
    def at_rest(cls, pos_m: Sequence[float], theta_rad: float = 0.0) -> RefSample:
        return cls(np.asarray(pos_m, dtype=float).copy(), np.zeros(3), np.zeros(3), theta_rad)

    def axis(self, i: int) -> tuple[float, float, float]:
        """(p, v, a) of axis i: 0..2 position, 3 θ."""
        if i == 3:
            return (self.theta_rad, self.theta_rate_radps, self.theta_acc_radps2)
        return (float(self.pos_m[i]), float(self.vel_mps[i]), float(self.acc_mps2[i]))

    @property
    def speed_mps(self) -> float:
        return float(np.linalg.norm(self.vel_mps))


def _blend_axis(
    t0_s: float, start: tuple[float, float, float], v1: float, duration_s: float
) -> Quintic:
    """Change velocity v0 → v1 over T along a cubic-Hermite velocity (monotone for small a0),
    ending with zero acceleration; its end position is the integral of that velocity."""
    p0, v0, a0 = start
    if duration_s <= 0.0:
        return Quintic.constant(p0, t0_s) if v1 == 0.0 else Quintic(
            t0_s, 0.0, (p0, v1, 0.0, 0.0, 0.0, 0.0))
    T = duration_s
    p1 = p0 + 0.5 * (v0 + v1) * T + a0 * T * T / 12.0
    return Quintic.between(t0_s, T, start, (p1, v1, 0.0))


_AT_REST_EPS = 1e-9


@dataclass(frozen=True, slots=True)
class Segment:
    """Four independent axes (x, y, z, θ), each a :class:`Quintic` with its own duration,
    so that e.g. the perch's x drift can be slower than its pitch ramp."""

    axes: tuple[Quintic, Quintic, Quintic, Quintic]
    _t0_s: float = field(init=False, repr=False, compare=False)
    _end_s: float = field(init=False, repr=False, compare=False)
    """The earliest start and the latest end of the axes (s), read every tick."""
    _theta_goal_rad: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_t0_s", min(q.t0_s for q in self.axes))
        object.__setattr__(self, "_end_s", max(q.end_s for q in self.axes))
        object.__setattr__(self, "_theta_goal_rad", self.axes[3].end_value()[0])

    @property
    def t0_s(self) -> float:
        return self._t0_s

    @property
    def end_s(self) -> float:
        return self._end_s

    def finished(self, t_s: float) -> bool:
        return t_s >= self._end_s - 1e-12

    @property
    def theta_goal_rad(self) -> float:
        """θ at the end of the segment: what the perch detector compares the pitch with."""
        return self._theta_goal_rad

    @property
    def pos_goal_m(self) -> np.ndarray:
        return np.array([q.end_value()[0] for q in self.axes[:3]])

    def sample(self, t_s: float) -> RefSample:
        qx, qy, qz, qt = self.axes
        (px, vx, ax), (py, vy, ay), (pz, vz, az) = qx.sample(t_s), qy.sample(t_s), qz.sample(t_s)
        return RefSample(np.array([px, py, pz]), np.array([vx, vy, vz]),
                         np.array([ax, ay, az]), *qt.sample(t_s))

    # -- builders: all start from a RefSample, so chained segments are continuous --------

    @classmethod
    def hold(cls, start: RefSample, t0_s: float) -> Segment:
        """Stay at ``start``; only continuous if ``start`` is at rest (else use :meth:`stop`)."""
        return cls(tuple(Quintic.constant(start.axis(i)[0], t0_s) for i in range(4)))  # type: ignore[arg-type]

    @classmethod
    def dwell(cls, start: RefSample, t0_s: float, duration_s: float) -> Segment:
        """Stay at ``start`` (at rest) for ``duration_s``: a hold that takes time, so a stage
        built on it lasts that long."""
        p = start.axis(0)[0]
        axes = list(cls.hold(start, t0_s).axes)
        axes[0] = Quintic.between(t0_s, max(duration_s, 1e-3), (p, 0.0, 0.0), (p, 0.0, 0.0))
        return cls(tuple(axes))  # type: ignore[arg-type]

    @classmethod
    def to_pose(
        cls,
        start: RefSample,
        t0_s: float,
        pos_m: Sequence[float],
        theta_rad: float,
        duration_s: float | Sequence[float],
    ) -> Segment:
        """Minimum-jerk (quintic, starting with the current v and a) to rest at
        (``pos_m``, ``theta_rad``); ``duration_s`` is one time or four (x, y, z, θ)."""
        if isinstance(duration_s, int | float):
            durations = [float(duration_s)] * 4
        else:
            durations = [float(d) for d in duration_s]
            if len(durations) != 4:
                raise ValueError("duration_s must be one value or four (x, y, z, θ)")
        goal = [float(pos_m[0]), float(pos_m[1]), float(pos_m[2]), float(theta_rad)]
        axes = []
        for i in range(4):
            p0, v0, a0 = start.axis(i)
            T = durations[i]
            at_rest = abs(v0) < _AT_REST_EPS and abs(a0) < _AT_REST_EPS
            if at_rest and abs(goal[i] - p0) < _AT_REST_EPS:
                axes.append(Quintic.constant(goal[i], t0_s))
                continue
            if T <= 0.0:
                raise ValueError(f"axis {i}: a move needs a duration > 0, got {T!r}")
            axes.append(Quintic.between(t0_s, T, (p0, v0, a0), (goal[i], 0.0, 0.0)))
        return cls(tuple(axes))  # type: ignore[arg-type]

    @classmethod
    def velocity_blend(
        cls,
        start: RefSample,
        t0_s: float,
        vel_mps: Sequence[float],
        duration_s: float,
        theta_duration_s: float | None = None,
    ) -> Segment:
        """Smoothly reach the constant velocity ``vel_mps`` over ``duration_s``, then cruise at
        it; θ comes to rest where its current rate carries it."""
        axes = [_blend_axis(t0_s, start.axis(i), float(vel_mps[i]), duration_s)
                for i in range(3)]
        th = start.axis(3)
        t_th = duration_s if theta_duration_s is None else theta_duration_s
        if abs(th[1]) < _AT_REST_EPS and abs(th[2]) < _AT_REST_EPS:
            axes.append(Quintic.constant(th[0], t0_s))
        else:
            axes.append(_blend_axis(t0_s, th, 0.0, t_th))
        return cls(tuple(axes))  # type: ignore[arg-type]

    @classmethod
    def stop(cls, start: RefSample, t0_s: float, duration_s: float) -> Segment:
        """Come to rest from the current motion over ``duration_s`` (no overshoot for small
        start accelerations): the smooth way to "hold the reference" while moving."""
        if start.speed_mps < _AT_REST_EPS and float(np.linalg.norm(start.acc_mps2)) < _AT_REST_EPS \
                and abs(start.theta_rate_radps) < _AT_REST_EPS \
                and abs(start.theta_acc_radps2) < _AT_REST_EPS:
            return cls.hold(start, t0_s)
        return cls.velocity_blend(start, t0_s, (0.0, 0.0, 0.0), duration_s)


def stop_distance_m(speed_mps: float, duration_s: float) -> float:
    """Distance a :meth:`Segment.stop` from ``speed_mps`` over ``duration_s`` travels (a0 = 0)."""
    return 0.5 * speed_mps * duration_s
