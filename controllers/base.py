"""The one interface every controller offers, and the output stage they all share.

Interface (:class:`Controller`): ``reset()``, ``update(state, reference, dt_s) -> Command`` and
``internals() -> dict`` shaped exactly::

    {"controller": name,
     "channels": {"x": {"e", "e_dot", "E", "f_hat", "w_norm", "weights", "u",
                        "saturated", "frozen"}, ...},
     "u1_n": float, "phi_d_rad": float, "theta_d_rad": float}

with plain floats, bools and lists only (JSON-serialisable, never NaN), so the recorder can
write it as it is. The free-flight channels are x, y, z; the perch channels theta, z, x.

:class:`OutputStage` turns desired angles and collective thrust into a :class:`Command`: angle
rate limit, thrust window, yaw-rate law and the cflib units. Every controller (ChNN, FL, PID,
both phases) goes through the same stage object, so their saturations are identical (like for
like comparisons; docs/perch-physics.md, the output stage) and a phase switch never makes the
angles jump.
"""

from __future__ import annotations

import math
from typing import Any, Protocol, runtime_checkable

from controllers.config import LimitsConfig, YawConfig
from controllers.types import Command, Reference, VehicleModel, VehicleState

_isfinite = math.isfinite
_degrees = math.degrees
_EMPTY: frozenset[str] = frozenset()
_PI = math.pi
_TWO_PI = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi


def _clip_half_pi(angle_rad: float) -> float:
    return _HALF_PI if angle_rad > _HALF_PI else (-_HALF_PI if angle_rad < -_HALF_PI else angle_rad)

FLAG_NONFINITE = "nonfinite_input"
FLAG_SAFE = "safe_output"
FLAG_TILT = "tilt_limited"
FLAG_RATE = "rate_limited"
FLAG_THRUST_MAX = "thrust_max"
FLAG_THRUST_MIN = "thrust_min"
FLAG_YAW_RATE = "yaw_rate_limited"
FLAG_PERCH_WINDOW = "perch_window"
FLAG_PERCH_INFEASIBLE = "perch_infeasible"
FLAG_CONTACT_FREEZE = "contact_freeze"
FLAG_COS_FLOOR = "cos_tilt_floor"
FLAG_NO_NOSE_UP = "no_nose_up"
FLAG_RATE_MODE = "rate_mode"
"""The command is a rate-mode one (``Command.rate_mode``): roll/pitch are body rates."""


@runtime_checkable
class Controller(Protocol):
    """What the flight loop calls; see the module docstring for the internals' shape."""

    name: str

    def reset(self) -> None: ...

    def update(self, state: VehicleState, reference: Reference, dt_s: float) -> Command: ...

    def internals(self) -> dict[str, Any]: ...


def wrap_pi(angle_rad: float) -> float:
    """Angle wrapped into [−π, π), so a yaw error never takes the long way round."""
    return (angle_rad + math.pi) % _TWO_PI - math.pi


def clean(x: float) -> float:
    """A JSON-safe float for the internals."""
    return float(x) if _isfinite(x) else 0.0


def inputs_finite(state: VehicleState, reference: Reference, dt_s: float) -> bool:
    """True if everything the translational laws read is finite (rates excepted).

    One sum over the values: NaN and ±inf both survive addition (inf − inf = NaN), so a
    single ``isfinite`` tells; only sums beyond 1e308 of finite values would be rejected,
    which are not states anyway.
    """
    return lists_finite(as_lists(state, reference), reference, state.t_s, dt_s)


Vectors = tuple[list[float], list[float], list[float], list[float], list[float], list[float]]
"""A tick's vectors as lists: the state's position, velocity and attitude, the reference's
position, velocity and acceleration (what the laws read as plain floats)."""


def as_lists(state: VehicleState, reference: Reference) -> Vectors:
    """The :data:`Vectors` of ``state`` and ``reference``."""
    return (
        state.pos_m.tolist(),
        state.vel_mps.tolist(),
        state.rpy_rad.tolist(),
        reference.pos_m.tolist(),
        reference.vel_mps.tolist(),
        reference.acc_mps2.tolist(),
    )


def lists_finite(vectors: Vectors, reference: Reference, t_s: float, dt_s: float) -> bool:
    """:func:`inputs_finite` of the :data:`Vectors` a law already took, the same sum."""
    p, v, rpy, rp, rv, ra = vectors
    # each vector's sum as sum() makes it (0 + x0 = x0 but for the sign of a zero)
    total = (
        (p[0] + p[1] + p[2])
        + (v[0] + v[1] + v[2])
        + (rpy[0] + rpy[1] + rpy[2])
        + (rp[0] + rp[1] + rp[2])
        + (rv[0] + rv[1] + rv[2])
        + (ra[0] + ra[1] + ra[2])
        + reference.yaw_rad
        + reference.yaw_rate_radps
        + reference.theta_d_rad
        + t_s
        + dt_s
    )
    return _isfinite(total) and dt_s >= 0.0


def limit_tilt(phi_rad: float, theta_rad: float, max_tilt_rad: float) -> tuple[float, float, bool]:
    """Limit the total tilt of the thrust axis, keeping its horizontal direction.

    The thrust axis in the yaw frame is (cos φ sin θ, −sin φ, cos φ cos θ); its tilt is
    acos(cos φ cos θ). Clipping φ and θ separately would let the diagonal exceed the limit and
    turn the demanded direction; scaling the horizontal part does neither.
    """
    cphi = math.cos(phi_rad)
    nz = cphi * math.cos(theta_rad)
    if nz >= math.cos(max_tilt_rad):
        return phi_rad, theta_rad, False
    nx = cphi * math.sin(theta_rad)
    ny = -math.sin(phi_rad)
    h = math.hypot(nx, ny)
    if h <= 0.0:
        return phi_rad, theta_rad, False
    s, c = math.sin(max_tilt_rad), math.cos(max_tilt_rad)
    nx, ny = nx / h * s, ny / h * s
    return math.asin(-ny), math.atan2(nx, c), True


class OutputStage:
    """Shared last stage: rate-limit the angles, clip the thrust, convert to cflib units.

    After :meth:`emit`, ``rate_limited`` and ``thrust_saturated`` tell the caller which of its
    channels must not adapt on this tick (anti-windup).
    """

    __slots__ = (
        "_cap_cmd",
        "_newtons_per_cmd",
        "last_phi",
        "last_theta",
        "last_thrust",
        "last_u1",
        "max_rate_radps",
        "max_tilt_rad",
        "model",
        "rate_limited",
        "thrust_saturated",
        "u1_max",
        "u1_min",
        "yaw_kp",
        "yaw_max_radps",
    )

    def __init__(
        self,
        model: VehicleModel | None = None,
        limits: LimitsConfig | None = None,
        yaw: YawConfig | None = None,
    ) -> None:
        self.model = model or VehicleModel()
        limits = limits or LimitsConfig()
        yaw = yaw or YawConfig()
        cap = self.model.u1_cap_n
        self.u1_max = min(cap, limits.max_thrust_n) if limits.max_thrust_n else cap
        self.u1_min = limits.min_thrust_n
        if self.u1_min >= self.u1_max:
            raise ValueError(
                f"controller.limits.min_thrust_n must be < the thrust cap ({self.u1_max:.4f} N)"
            )
        self.max_tilt_rad = math.radians(limits.max_tilt_deg)
        self.max_rate_radps = math.radians(limits.max_tilt_rate_dps)
        self.yaw_kp = yaw.kp
        self.yaw_max_radps = math.radians(yaw.max_rate_dps)
        self._newtons_per_cmd = self.model.newtons_per_cmd
        self._cap_cmd = self.model.thrust_cap_cmd
        self.reset()

    def reset(self) -> None:
        self.last_phi: float | None = None
        self.last_theta: float | None = None
        self.last_u1 = self.model.hover_thrust_n
        self.last_thrust = self.model.thrust_cmd(self.model.hover_thrust_n)
        self.rate_limited = False
        self.thrust_saturated = False

    def prime(self, phi_rad: float, theta_rad: float) -> None:
        """Start the rate limiter from the measured attitude (first tick after a reset)."""
        if self.last_phi is None:
            self.last_phi = _clip_half_pi(phi_rad) if _isfinite(phi_rad) else 0.0
            self.last_theta = _clip_half_pi(theta_rad) if _isfinite(theta_rad) else 0.0

    def yaw_rate(self, yaw_rad: float, reference: Reference, flags: list[str]) -> float:
        """ψ̇_d = ψ̇_ref + kp·wrap(ψ_ref − ψ), limited; CCW-positive rad/s."""
        # wrap_pi, spelled out
        r = reference.yaw_rate_radps + self.yaw_kp * (
            (reference.yaw_rad - yaw_rad + _PI) % _TWO_PI - _PI
        )
        lim = self.yaw_max_radps
        if r > lim:
            flags.append(FLAG_YAW_RATE)
            return lim
        if r < -lim:
            flags.append(FLAG_YAW_RATE)
            return -lim
        return r

    def emit(
        self,
        phi_rad: float,
        theta_rad: float,
        yaw_rate_radps: float,
        u1_n: float,
        dt_s: float,
        flags: list[str],
        u1_lo: float | None = None,
        u1_hi: float | None = None,
        hold: bool = False,
    ) -> Command:
        """The command for desired angles (rad, RH) and thrust (N); limits applied here.

        A non-finite value that got this far (huge but finite inputs can overflow) gives the
        :meth:`safe` command and reports saturation, so no channel adapts on it.
        """
        if not _isfinite(phi_rad + theta_rad + yaw_rate_radps + u1_n):
            self.rate_limited = True
            self.thrust_saturated = True
            return self.safe(hold)
        rate = self.max_rate_radps
        limited = False
        lp = self.last_phi
        if rate > 0.0 and lp is not None:
            step = rate * dt_s
            lt = self.last_theta if self.last_theta is not None else 0.0
            if phi_rad > lp + step:
                phi_rad, limited = lp + step, True
            elif phi_rad < lp - step:
                phi_rad, limited = lp - step, True
            if theta_rad > lt + step:
                theta_rad, limited = lt + step, True
            elif theta_rad < lt - step:
                theta_rad, limited = lt - step, True
            if limited:
                flags.append(FLAG_RATE)
        self.rate_limited = limited
        lo = self.u1_min if u1_lo is None else u1_lo
        hi = self.u1_max if u1_hi is None else u1_hi
        self.thrust_saturated = False
        if u1_n > hi:
            u1_n = hi
            self.thrust_saturated = True
            flags.append(FLAG_THRUST_MAX)
        elif u1_n < lo:
            u1_n = lo
            self.thrust_saturated = True
            flags.append(FLAG_THRUST_MIN)
        self.last_phi = phi_rad
        self.last_theta = theta_rad
        self.last_u1 = u1_n
        # VehicleModel.thrust_cmd, with the model's constants taken once
        if not _isfinite(u1_n) or u1_n <= 0.0:
            thrust = 0
        else:
            thrust = round(u1_n / self._newtons_per_cmd)
            if self._cap_cmd < thrust:  # min(cap, thrust)
                thrust = self._cap_cmd
        self.last_thrust = thrust
        return Command(
            _degrees(phi_rad),
            _degrees(theta_rad),
            -_degrees(yaw_rate_radps),  # RPYT yaw rate is clockwise-positive
            thrust,
            frozenset(flags) if flags else _EMPTY,
        )

    def safe(self, hold: bool) -> Command:
        """The defined output for unusable inputs: never NaN.

        ``hold=False`` (free flight): level, no yaw rate, nominal hover thrust. ``hold=True``
        (perch): repeat the last good angles and thrust, since levelling on the wall drops the
        vehicle. Either way the safety envelope sees the flags and applies its own policy.
        """
        flags = frozenset((FLAG_NONFINITE, FLAG_SAFE))
        if hold and self.last_phi is not None:
            phi = self.last_phi
            theta = self.last_theta if self.last_theta is not None else 0.0
            return Command(_degrees(phi), _degrees(theta), 0.0, int(self.last_thrust), flags)
        self.last_phi = 0.0
        self.last_theta = 0.0
        self.last_u1 = self.model.hover_thrust_n
        self.last_thrust = self.model.thrust_cmd(self.last_u1)
        return Command(0.0, 0.0, 0.0, self.last_thrust, flags)


def internals_record(
    name: str, channels: dict[str, dict[str, Any]], u1_n: float, phi_rad: float, theta_rad: float
) -> dict[str, Any]:
    """The top-level internals dict, with every float made JSON-safe (:func:`clean`)."""
    return {
        "controller": name,
        "channels": channels,
        "u1_n": float(u1_n) if _isfinite(u1_n) else 0.0,
        "phi_d_rad": float(phi_rad) if _isfinite(phi_rad) else 0.0,
        "theta_d_rad": float(theta_rad) if _isfinite(theta_rad) else 0.0,
    }
