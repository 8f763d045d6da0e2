"""Each scenario's feasibility, judged from the simulator's truth before it is flown.

A scenario's truth (:mod:`groundstation.evaluate.scenarios`): the true mass is the mission's
model mass × ``mass_scale``, the true thrust map ``thrust_scale`` × the model's, the wall's
static friction the scenario's ``mu_s`` (None: the mission's ``world.friction``). On those the
pivot model (:func:`groundstation.mission.feasibility.judge_mission`) decides whether the
vehicle can perch at the mission's pitches at all: hover, hold in the friction window, the
pitch-up about the bumper, the perch's tilt limit. ``evaluate`` reports its rates over the
feasible scenarios and lists the infeasible ones apart (docs/evaluate.md, Feasibility).
A mission without a perch step is not judged: every scenario counts as feasible.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypedDict

from groundstation.evaluate.scenarios import Scenario
from groundstation.mission.feasibility import Truth, Verdict, judge_mission
from groundstation.mission.model import Mission, friction_mu


class ScenarioFeasibility(TypedDict):
    """One scenario's verdict as the evaluation's JSON holds it: ``feasible``; ``reason`` the
    one-line :meth:`Verdict.describe`; ``judged`` False for a mission without a perch."""

    index: int
    feasible: bool
    judged: bool
    reason: str
    thrust_to_weight: float | None


def scenario_truth(mission: Mission, scenario: Scenario) -> Truth:
    """The simulator's truth of ``scenario`` flying ``mission``."""
    mu = (friction_mu(mission.world.friction) if scenario.mu_s is None
          else float(scenario.mu_s))
    return Truth(mass_kg=mission.vehicle.mass_kg * scenario.mass_scale,
                 thrust_scale=scenario.thrust_scale, mu=mu)


def judge_scenario(mission: Mission, scenario: Scenario) -> ScenarioFeasibility:
    """The pivot model's verdict on ``scenario``'s truth (:func:`scenario_truth`)."""
    truth = scenario_truth(mission, scenario)
    verdict: Verdict = judge_mission(mission, truth.mu, truth)
    f = verdict.feasibility
    return {"index": scenario.index, "feasible": verdict.ok, "judged": verdict.judged,
            "reason": verdict.describe(),
            "thrust_to_weight": round(f.thrust_to_weight, 4) if f is not None else None}


def judge_scenarios(mission: Mission, scenarios: Sequence[Scenario]
                    ) -> dict[int, ScenarioFeasibility]:
    """Every scenario's verdict, by index."""
    return {sc.index: judge_scenario(mission, sc) for sc in scenarios}
