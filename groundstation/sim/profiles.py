"""Vehicle profiles: the physical constants of the simulated airframe.

Numbers and their sources are in docs/perch-physics.md (the vehicle's constants). Two
profiles exist: ``cf21`` (what the team flies: CF2.1 + Flow deck v2 + Multi-ranger, ETH inertia)
and ``paper`` (the mass and inertia of Gupta & Behera, with the firmware's real arm length,
because the paper's 0.010 m arm is wrong).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import StrEnum


@dataclass(frozen=True)
class ContactPoint:
    """A body-fixed point that can touch the wall, in metres in the body frame."""

    x_m: float
    y_m: float
    z_m: float


BUMPER_HEIGHT_M = 0.035
"""Height above the centre of mass of the prop-guard bumpers that touch the wall.

At the 1 rad perch the wall's normal force and friction both act on the bumper, and their
moment about the centre of mass must stay within what the firmware's attitude loop can
produce (its int16-saturated mixer gives at most about 0.004 N m of pitch torque at full
thrust). Bumpers at the rotor plane (0.02 m) would leave a nose-down moment of about
0.006 N m at 40 g, which no onboard controller could hold; at 0.035 m the moment is about
0.001 N m. The perch geometry of a real airframe decides this too.
"""


def _rotor_tips(
    arm_axis_m: float, prop_radius_m: float, height_m: float
) -> tuple[ContactPoint, ...]:
    """Front tips of the four rotor discs plus the back ones: what touches a wall first."""
    pts = []
    for sx, sy in ((1, -1), (-1, -1), (-1, 1), (1, 1)):  # M1..M4
        pts.append(
            ContactPoint(sx * (arm_axis_m + prop_radius_m), sy * arm_axis_m, height_m)
        )
    return tuple(pts)


@dataclass(frozen=True)
class VehicleProfile:
    """Everything the physics needs to know about one airframe (SI units)."""

    name: str
    mass_kg: float
    inertia_kgm2: tuple[float, float, float]
    arm_m: float = 0.046
    """Centre to motor; the per-axis lever arm of the X frame is arm/√2."""
    thrust_max_per_motor_n: float = 0.12
    """Battery-compensated linear map: F = cmd/65535 · this (firmware ≥ 2025-10)."""
    thrust_min_per_motor_n: float = 0.012818
    thrust_to_torque_m: float = 0.0069929
    motor_tau_up_s: float = 0.05
    motor_tau_down_s: float = 0.06
    drag_xy_nspm: float = 0.010
    drag_z_nspm: float = 0.012
    rot_drag_nmsprad: float = 1e-5
    prop_radius_m: float = 0.0234
    motor_cubic: tuple[float, float, float, float] = (-0.024765, 0.065238, -0.026793, 0.0067768)
    """Thrust (N) per motor as a cubic in motor voltage (2.1+ props), for the compensation limit."""
    contact_points: tuple[ContactPoint, ...] = field(default=())
    landing_gear_height_m: float = 0.015
    """Height of the centre of mass above the floor when resting on it."""
    thrust_scale: float = 1.0
    """True thrust over the firmware's map (a thrust-map error): every force the motors make
    (the map, its idle floor and the battery-limited maximum) is this times the nominal one.
    The firmware and the paper's onboard laws keep the nominal map; 1 = no error."""
    drag_scale: float = 1.0
    """Multiplier of the translational drag coefficients ``drag_xy_nspm`` / ``drag_z_nspm``
    as the physics applies them; 1 = the nominal drag."""

    @property
    def arm_axis_m(self) -> float:
        return self.arm_m / math.sqrt(2.0)

    @property
    def hover_thrust_cmd(self) -> int:
        """Collective RPYT thrust that holds this mass in a hover (compensated map)."""
        per_motor = self.mass_kg * 9.81 / 4.0
        return round(per_motor / self.thrust_max_per_motor_n * 65535)

    def with_contacts(self) -> VehicleProfile:
        if self.contact_points:
            return self
        return replace(
            self, contact_points=_rotor_tips(self.arm_axis_m, self.prop_radius_m, BUMPER_HEIGHT_M)
        )


class ProfileName(StrEnum):
    """The airframes the fake can be (the ``profile`` setting, the mission's ``world.profile``)."""

    CF21 = "cf21"
    PAPER = "paper"


PROFILES: dict[ProfileName, VehicleProfile] = {
    ProfileName.CF21: VehicleProfile(
        name=ProfileName.CF21, mass_kg=0.033, inertia_kgm2=(16.6e-6, 16.7e-6, 29.3e-6)
    ).with_contacts(),
    ProfileName.PAPER: VehicleProfile(
        name=ProfileName.PAPER,
        mass_kg=0.040,
        inertia_kgm2=(1.112951e-5, 1.114361e-5, 2.162056e-5),
    ).with_contacts(),
}


def get_profile(name: str) -> VehicleProfile:
    """The profile called ``name``; ValueError naming the known ones otherwise."""
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError(
            f"unknown vehicle profile {name!r}; known: {', '.join(sorted(PROFILES))}"
        ) from None
