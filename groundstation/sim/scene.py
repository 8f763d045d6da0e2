"""The world around the vehicle: floor, wall, wall material, wind."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FrictionProfile:
    """Static and kinetic friction of the contact pad on the wall material."""

    name: str
    mu_static: float
    mu_kinetic: float


FRICTION_PROFILES: dict[str, FrictionProfile] = {
    "rubber": FrictionProfile("rubber", 0.8, 0.6),
    "plastic": FrictionProfile("plastic", 0.35, 0.25),
    "wet": FrictionProfile("wet", 0.3, 0.25),
}


@dataclass(frozen=True)
class Wind:
    """Constant wind plus random gusts (world frame, m/s).

    Gusts are a first-order Gauss–Markov process per axis with the given standard deviation
    and correlation time, so they are smooth, bounded in practice and reproducible for a seed.
    """

    mean_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std_mps: float = 0.0
    gust_tau_s: float = 1.0


@dataclass(frozen=True)
class Scene:
    """Where the wall is and what it is made of. The wall is the solid half-space x ≥ wall_x_m."""

    wall_x_m: float | None = 1.05
    friction: FrictionProfile = FRICTION_PROFILES["rubber"]
    wind: Wind = Wind()
    contact_stiffness_npm: float = 400.0
    contact_damping_nspm: float = 5.0
    tangential_stiffness_npm: float = 400.0
    tangential_damping_nspm: float = 2.0


def friction_from(value: str | float) -> FrictionProfile:
    """A named friction profile, or a bare μ (kinetic taken as 0.8 μ)."""
    if isinstance(value, str) and value in FRICTION_PROFILES:
        return FRICTION_PROFILES[value]
    try:
        mu = float(value)
    except (TypeError, ValueError):
        raise ValueError(
            f"friction must be one of {', '.join(FRICTION_PROFILES)} or a number, got {value!r}"
        ) from None
    if not 0.0 <= mu <= 3.0:
        raise ValueError(f"friction coefficient {mu} out of range 0..3")
    return FrictionProfile(f"mu={mu:g}", mu, 0.8 * mu)
