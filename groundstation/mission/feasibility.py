"""Can this mission's vehicle perch at all? The pivot model's verdict (:func:`controllers.perch.
model.assess`) on a mission's perch pitches, for ``check``, the preflight and ``evaluate``.

What is judged: every pitch the vehicle is asked to hold on the wall (each perch step's
``theta_d_rad`` and each pose-change target's), on a wall of static friction μ, against the
perch's own tilt limit (:data:`controllers.perch.MAX_TILT_DEG`: the host's tumble rule governs
the wall phase, so the perch's max tilt is the limit). A mission without a perch step is not
judged.

Who knows what:

- ``check`` knows the mission only: the controller's model (``vehicle:``, thrust map ×1) and
  the world's friction (the wall the mission describes).
- The preflight judges the controller's model too, with the friction the controller assumes
  (``controller.perch.mu``) on a real link and the simulated wall's on sim://. Not the
  simulator's true mass or thrust map: a model error is what the adaptive controller is
  there to absorb, and what ``evaluate`` measures; a flight is refused for what the ground
  station believes, as a real one would be.
- ``evaluate`` knows each scenario's truth before it flies it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from controllers.perch import MAX_TILT_DEG
from controllers.perch.model import Feasibility, assess, pivot_model
from controllers.types import VehicleModel
from groundstation.mission.model import Mission, StepKind, VehicleSection

TILT_LIMIT_RAD = math.radians(MAX_TILT_DEG)
"""The perch's max tilt (58°), the tilt limit a perched pitch must stay under."""


@dataclass(frozen=True, slots=True)
class Truth:
    """The vehicle and wall as they are (the simulator's, or a scenario's): ``mass_kg`` the
    true mass, ``thrust_scale`` the true thrust over the model's map (every motor's force is
    this times the model's), ``mu`` the wall's static friction."""

    mass_kg: float
    thrust_scale: float
    mu: float


@dataclass(frozen=True, slots=True)
class Verdict:
    """A mission's feasibility: the worst pitch's :class:`Feasibility` and where it is
    (``steps[2].perch.theta_d_rad``); ``feasibility`` is None for a mission without a perch."""

    where: str
    theta_d_rad: float
    feasibility: Feasibility | None

    @property
    def ok(self) -> bool:
        return self.feasibility is None or self.feasibility.ok

    @property
    def judged(self) -> bool:
        return self.feasibility is not None

    def describe(self) -> str:
        """One line: 'no perch', or the pitch and its verdict."""
        if self.feasibility is None:
            return "no perch in this mission"
        return f"{self.where} {self.theta_d_rad:g} rad: {self.feasibility.describe()}"


def sim_wall_mu(sim_vehicle: Any) -> float | None:
    """The static friction of a simulated vehicle's wall (sim:// only; None for no simulated
    vehicle). Read off the object, so that the flight imports no simulator."""
    if sim_vehicle is None:
        return None
    return float(sim_vehicle.scene.friction.mu_static)


def vehicle_model(section: VehicleSection) -> VehicleModel:
    """The controller's :class:`VehicleModel` of a mission's ``vehicle:`` section."""
    return VehicleModel(mass_kg=section.mass_kg, inertia_kgm2=section.inertia_kgm2,
                        arm_m=section.arm_m,
                        thrust_max_per_motor_n=section.thrust_max_per_motor_n,
                        thrust_cap_cmd=section.thrust_cap_cmd)


def judge(vehicle: VehicleModel, theta_d_rad: float, mu: float, mass_kg: float | None = None,
          thrust_scale: float = 1.0) -> Feasibility:
    """The pivot model's verdict on holding ``theta_d_rad`` on a wall of friction ``mu``:
    ``vehicle`` carrying ``mass_kg`` (default: its model mass) with a thrust map
    ``thrust_scale`` times its own (the thrust cap and the mixer's couple scale with it)."""
    m = vehicle.mass_kg if mass_kg is None else mass_kg
    model = pivot_model(vehicle, m * vehicle.g_mps2, thrust_scale)
    return assess(model, mu, theta_d_rad, TILT_LIMIT_RAD)


def perch_pitches(mission: Mission) -> list[tuple[str, float]]:
    """Every pitch held on the wall: (where, θ_d rad), perch steps and pose-change targets in
    mission order."""
    out: list[tuple[str, float]] = []
    for i, s in enumerate(mission.steps):
        if s.kind == StepKind.PERCH and s.theta_d_rad is not None:
            out.append((f"steps[{i}].perch.theta_d_rad", float(s.theta_d_rad)))
        for j, t in enumerate(s.targets):
            if t.theta_d_rad is not None:
                out.append((f"steps[{i}].pose_change.targets[{j}].theta_d_rad",
                            float(t.theta_d_rad)))
    return out


def judge_mission(mission: Mission, mu: float, truth: Truth | None = None) -> Verdict:
    """The mission's verdict: the first infeasible pitch, else the last one judged (feasible).
    Without ``truth`` the vehicle is the mission's model with its own thrust map on a wall of
    friction ``mu``; with it, the true mass and thrust scale on the truth's wall (``mu`` is
    then ignored)."""
    pitches = perch_pitches(mission)
    if not pitches:
        return Verdict("", 0.0, None)
    vehicle = vehicle_model(mission.vehicle)
    verdict: Verdict | None = None
    for where, theta in pitches:
        f = (judge(vehicle, theta, mu) if truth is None else
             judge(vehicle, theta, truth.mu, truth.mass_kg, truth.thrust_scale))
        verdict = Verdict(where, theta, f)
        if not f.ok:
            return verdict
    assert verdict is not None
    return verdict
