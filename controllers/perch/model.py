"""The planar pivot model: the vehicle pitching about its bumper tips on the wall.

One small model that the perch's law (:mod:`controllers.perch.pivot`), the feasibility check
(:func:`assess`, used by ``check``, the preflight and ``evaluate``) and their tests share. Frames
and signs are docs/frames.md's: x toward the wall, z up, θ > 0 nose toward the wall; the wall's
normal is −x. docs/perch-physics.md derives every line.

**Geometry.** The tips that touch the wall are the front prop guards' at body (a, ±0.0325, h),
a = :data:`TIP_X_M` ahead of the centre of mass, h = :data:`TIP_Z_M` above it. At pitch θ the tip
sits ``a·cos θ + h·sin θ`` ahead of the CoM (the weight's lever about it, and the CoM's stand-off
from the wall) and ``h·cos θ − a·sin θ`` above it.

**Dynamics about a stuck tip.** With the tip stuck, the wall's forces act at the pivot and have
no moment about it; the thrust T (along body z, through the CoM) has the lever a, the weight W
the lever above, and the mixer's pitch couple k_τ·u adds directly:

    I_tip·θ̈ = a·T − W·(a·cos θ + h·sin θ) + k_τ·u        I_tip = J_y + m·(a² + h²)

**Statics: the friction window.** Pressed on the wall with the thrust tilted θ toward it, the
normal force is T·sin θ and friction must carry W − T·cos θ, so the tip sticks while
W/(cos θ + μ·sin θ) ≤ T ≤ W/(cos θ − μ·sin θ) (no upper bound when μ·sin θ ≥ cos θ).

Every force here is in the controller's thrust units: W is the weight the free flight carried
(the thrust that held it, so a thrust-map error cancels), the cap is the RPYT cap's thrust.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from controllers.types import VehicleModel

TIP_X_M = 0.0559
"""Body x of the wall-touching bumper tips (ahead of the CoM), m: arm/√2 plus the rotor radius."""
TIP_Z_M = 0.035
"""Body z of the bumper tips (above the CoM), m."""
MIXER_FULL_SCALE = 65535.0
"""The motors' 16-bit command range."""
COUPLE_MARGIN = 1000.0
"""Margin kept below the mixer's headroom 2·(65535 − thrust), firmware units, so that a couple
never makes the mixer lower the collective."""
COUPLE_MAX = 30000.0
"""Largest pitch couple the perch asks of the firmware's rate loop, firmware units: under the
int16 bound (32767) at which the firmware clips its PID's output."""
_PEAK_LEVER_M = math.hypot(TIP_X_M, TIP_Z_M)
"""The weight's largest lever about the tip (at θ = atan(h/a) ≈ 0.56 rad), m."""
FIRMWARE_TUMBLE_RAD = math.acos(0.5)
"""The firmware's tumble rule trips when the accelerometer's body z stays under 0.5 g for 1 s:
still on the wall acc.z = cos φ·cos θ, so at 60° of tilt."""


def couple_limit(thrust_cmd: float) -> float:
    """The largest pitch couple (firmware units) that the legacy mixer allows at this
    collective command (it adds ±u/2 to each motor): no motor above full scale, which would
    lower all four, nor below zero, which would lose the couple; within :data:`COUPLE_MAX`."""
    head = MIXER_FULL_SCALE - thrust_cmd
    head = head if head < thrust_cmd else thrust_cmd
    u = 2.0 * head - COUPLE_MARGIN
    u = u if u > 0.0 else 0.0
    return u if u < COUPLE_MAX else COUPLE_MAX


def friction_window(weight_n: float, theta_rad: float, mu: float) -> tuple[float, float]:
    """[T_min, T_max] (N): the thrust range that keeps a thrust-pressed tip stuck at pitch θ
    on a wall of static friction μ (T_max is inf where pressing harder cannot slide it up)."""
    c = math.cos(theta_rad)
    s = math.sin(abs(theta_rad))
    lo_den = c + mu * s
    hi_den = c - mu * s
    t_min = weight_n / lo_den if lo_den > 0.0 else math.inf
    t_max = weight_n / hi_den if hi_den > 0.0 else math.inf
    return t_min, t_max


def tip_lever_m(theta_rad: float) -> float:
    """The tip's horizontal offset ahead of the CoM at pitch θ, m: the weight's lever about
    the pivot, and the CoM's stand-off from the wall."""
    return TIP_X_M * math.cos(theta_rad) + TIP_Z_M * math.sin(theta_rad)


def com_rise_m(theta0_rad: float, theta1_rad: float) -> float:
    """How much the CoM rises pivoting about a stuck tip from θ0 to θ1, m (6.3 cm from level
    to 1 rad)."""
    def below(th: float) -> float:  # CoM height above the tip
        return TIP_X_M * math.sin(th) - TIP_Z_M * math.cos(th)
    return below(theta1_rad) - below(theta0_rad)


@dataclass(frozen=True, slots=True)
class PivotModel:
    """The vehicle about its bumper tips: weight, thrust cap, inertia and the mixer's couple.

    ``weight_n`` and ``cap_n`` in the same thrust units (the controller's); ``couple_per_unit``
    is the pitch couple (N m) per firmware unit of the rate loop's output (the legacy mixer adds
    ±u/2 to each motor's command: 2·F_max·(arm/√2)/65535); ``newtons_per_cmd`` the collective
    per unit of the 16-bit thrust command.
    """

    weight_n: float
    cap_n: float
    inertia_y_kgm2: float
    couple_per_unit: float
    newtons_per_cmd: float
    g_mps2: float = 9.81

    @property
    def mass_kg(self) -> float:
        return self.weight_n / self.g_mps2

    @property
    def thrust_to_weight(self) -> float:
        return self.cap_n / self.weight_n

    @property
    def inertia_tip_kgm2(self) -> float:
        """J_y + m·(a² + h²): the inertia about the tip, kg m²."""
        return self.inertia_y_kgm2 + self.mass_kg * (TIP_X_M * TIP_X_M + TIP_Z_M * TIP_Z_M)

    def couple_max_nm(self, thrust_n: float) -> float:
        """The largest pitch couple (N m, either sign) at this collective."""
        return couple_limit(thrust_n / self.newtons_per_cmd) * self.couple_per_unit

    def weight_moment_nm(self, theta_rad: float) -> float:
        """The weight's moment about the tip at pitch θ, N m: against the pitch-up (toward
        level)."""
        return self.weight_n * tip_lever_m(theta_rad)

    def balance_thrust_n(self, theta_rad: float) -> float:
        """The thrust whose moment about the tip balances the weight's at θ (no couple), N."""
        return self.weight_n * tip_lever_m(theta_rad) / TIP_X_M

    def accel_radps2(self, theta_rad: float, thrust_n: float, couple_nm: float = 0.0) -> float:
        """θ̈ about a stuck tip for this thrust and couple, rad/s²."""
        m = TIP_X_M * thrust_n - self.weight_moment_nm(theta_rad) + couple_nm
        return m / self.inertia_tip_kgm2

    def max_accel_radps2(self, theta_rad: float) -> float:
        """The fastest pitch-up acceleration at θ: the cap and its couple, rad/s²."""
        return self.accel_radps2(theta_rad, self.cap_n, self.couple_max_nm(self.cap_n))

    def max_brake_radps2(self, theta_rad: float, floor_n: float) -> float:
        """The strongest braking (≥ 0, rad/s²) at θ with the thrust no lower than ``floor_n``
        (the tip's stick floor) and the full couple against the pitch-up."""
        t = min(floor_n, self.cap_n)
        return max(0.0, -self.accel_radps2(theta_rad, t, -self.couple_max_nm(t)))

    def hold_thrust_n(self, theta_rad: float, mu: float, margin: float = 0.0) -> float | None:
        """The thrust that holds θ still on a wall of friction ``mu``: the moment balance,
        moved into the friction window (``margin`` inside its ends) where the couple can make
        up the difference; None if no thrust within the cap both sticks and balances."""
        t_min, t_max = friction_window(self.weight_n, theta_rad, mu)
        lo = t_min * (1.0 + margin)
        hi = min(self.cap_n, t_max * (1.0 - margin))
        if lo > hi:
            return None
        t = min(max(self.balance_thrust_n(theta_rad), lo), hi)
        residual = self.weight_moment_nm(theta_rad) - TIP_X_M * t
        if abs(residual) > self.couple_max_nm(t):
            return None
        return t

    def pitch_up_energy_j(self, theta0_rad: float, theta1_rad: float, steps: int = 200) -> float:
        """The least kinetic energy (J) along a pitch-up from rest at θ0 toward θ1 with the
        cap and its couple all the way: min over the path of ∫ (a·T + k_τ·u − W·lever) dθ.
        Negative: the vehicle cannot carry itself over the weight's peak lever (≈ 0.56 rad)."""
        lo = math.inf
        e = 0.0
        d = (theta1_rad - theta0_rad) / steps
        inertia = self.inertia_tip_kgm2
        m0 = self.max_accel_radps2(theta0_rad) * inertia
        for k in range(1, steps + 1):
            m1 = self.max_accel_radps2(theta0_rad + k * d) * inertia
            e += 0.5 * (m0 + m1) * d  # the trapezoid of the net moment's work
            lo = min(lo, e)
            m0 = m1
        return lo


class Infeasible(StrEnum):
    """Why a vehicle cannot perch (:func:`assess`)."""

    HOVER = "hover"
    """The thrust cap does not lift the weight with a margin to climb and steer."""
    HOLD = "hold"
    """No thrust within the cap both keeps the tips stuck and balances the weight's moment at
    θ_d (too little friction or thrust)."""
    PITCH_UP = "pitch-up"
    """The cap and the couple cannot swing the vehicle from level to θ_d about the tips."""
    TUMBLE = "tumble"
    """θ_d is beyond the tilt the tumble rules allow."""


HOVER_MARGIN = 1.05
"""Least thrust-to-weight for free flight: hover plus a margin to climb and steer."""


@dataclass(frozen=True, slots=True)
class Feasibility:
    """The verdict of :func:`assess`: feasible, or the reasons why not (each with its figure)."""

    reasons: tuple[tuple[Infeasible, str], ...]
    thrust_to_weight: float
    hold_thrust_n: float | None

    @property
    def ok(self) -> bool:
        return not self.reasons

    def describe(self) -> str:
        """One line: 'feasible (T/W 1.31, hold at 0.41 N)' or the reasons."""
        if self.ok:
            hold = f", hold at {self.hold_thrust_n:.3f} N" if self.hold_thrust_n else ""
            return f"feasible (T/W {self.thrust_to_weight:.2f}{hold})"
        return "; ".join(text for _, text in self.reasons)


def assess(model: PivotModel, mu: float, theta_d_rad: float, tilt_limit_rad: float,
           margin: float = 0.0) -> Feasibility:
    """Can this vehicle perch at ``theta_d_rad`` on a wall of static friction ``mu``?

    From the physics alone: free flight needs T/W ≥ :data:`HOVER_MARGIN`; the hold needs a
    thrust inside the friction window (``margin`` inside its ends) and under the cap whose
    moment, with the couple, balances the weight's (:meth:`PivotModel.hold_thrust_n`); the
    pitch-up from level needs the cap's and the couple's work to exceed the weight's all the
    way (:meth:`PivotModel.pitch_up_energy_j`); θ_d must be under ``tilt_limit_rad`` (the
    tumble rule that governs the hold).
    """
    reasons: list[tuple[Infeasible, str]] = []
    tw = model.thrust_to_weight
    if tw < HOVER_MARGIN:
        reasons.append((Infeasible.HOVER,
                        f"thrust-to-weight {tw:.3f} < {HOVER_MARGIN:.2f}: cannot fly"))
    hold = model.hold_thrust_n(theta_d_rad, mu, margin)
    if hold is None:
        t_min, _ = friction_window(model.weight_n, theta_d_rad, mu)
        reasons.append((Infeasible.HOLD,
                        f"cannot hold {theta_d_rad:.2f} rad at μ {mu:.2f}: it needs "
                        f"≥ {t_min * (1.0 + margin):.3f} N to stick and "
                        f"≈ {model.balance_thrust_n(theta_d_rad):.3f} N to balance, "
                        f"cap {model.cap_n:.3f} N"))
    if model.pitch_up_energy_j(0.0, theta_d_rad) < 0.0:
        reasons.append((Infeasible.PITCH_UP,
                        f"cannot pitch up to {theta_d_rad:.2f} rad about the bumper: the "
                        f"weight's peak moment {model.weight_n * _PEAK_LEVER_M:.4f} N m "
                        f"outweighs the cap's and the couple's (T/W {tw:.2f})"))
    if theta_d_rad >= tilt_limit_rad:
        reasons.append((Infeasible.TUMBLE,
                        f"θ_d {math.degrees(theta_d_rad):.1f}° is at or beyond the "
                        f"{math.degrees(tilt_limit_rad):.1f}° tilt limit"))
    return Feasibility(tuple(reasons), tw, hold)


def pivot_model(vehicle: VehicleModel, weight_n: float, thrust_scale: float = 1.0) -> PivotModel:
    """The pivot model of ``vehicle`` carrying ``weight_n`` (N, in the thrust units of a map
    ``thrust_scale`` times the vehicle's: 1 for the controller's own view, the true scale for
    the simulator's truth)."""
    k = vehicle.newtons_per_cmd * thrust_scale
    return PivotModel(
        weight_n=weight_n,
        cap_n=vehicle.thrust_cap_cmd * k,
        inertia_y_kgm2=vehicle.inertia_kgm2[1],
        couple_per_unit=2.0 * vehicle.thrust_max_per_motor_n * thrust_scale
        * vehicle.lever_arm_m / MIXER_FULL_SCALE,
        newtons_per_cmd=k,
        g_mps2=vehicle.g_mps2,
    )
