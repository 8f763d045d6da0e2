"""Each scenario judged on its truth before it flies; the rates over the feasible ones, the
infeasible listed apart (the JSON, the Markdown), ``--skip-infeasible``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from groundstation.evaluate import report, results
from groundstation.evaluate.command import evaluate
from groundstation.evaluate.feasibility import judge_scenario, judge_scenarios, scenario_truth
from groundstation.evaluate.scenarios import Scenario, sample
from groundstation.mission.loader import load

ROOT = Path(__file__).resolve().parents[2]
PERCH = ROOT / "missions" / "perch_fixed.yaml"
HOVER = ROOT / "missions" / "hover.yaml"


@pytest.fixture(scope="module")
def perch():
    return load(PERCH)


def test_the_truth_of_a_scenario(perch):
    sc = Scenario(index=3, mass_scale=1.25, thrust_scale=0.9, mu_s=None)
    t = scenario_truth(perch, sc)
    assert t.mass_kg == pytest.approx(0.040)  # the 32 g model × 1.25
    assert t.thrust_scale == 0.9
    assert t.mu == 0.8  # the mission's rubber wall
    assert scenario_truth(perch, Scenario(mu_s=0.5)).mu == 0.5


def test_a_nominal_scenario_is_feasible_and_a_weak_one_not(perch):
    ok = judge_scenario(perch, Scenario(index=0, mass_scale=1.25))  # 40 g, T/W 1.12, μ 0.8
    assert ok["feasible"] and ok["judged"]
    assert ok["reason"] == "steps[3].perch.theta_d_rad 1 rad: feasible (T/W 1.12, hold at " \
                           "0.419 N)"
    weak = judge_scenario(perch, Scenario(index=1, mass_scale=1.25, thrust_scale=0.85))
    assert not weak["feasible"]
    assert weak["thrust_to_weight"] == pytest.approx(0.952, abs=0.001)
    assert "thrust-to-weight 0.952 < 1.05: cannot fly" in weak["reason"]
    slippery = judge_scenario(perch, Scenario(index=2, mass_scale=1.25, mu_s=0.3))
    assert not slippery["feasible"] and "cannot hold 1.00 rad at μ 0.30" in slippery["reason"]


def test_a_mission_without_a_perch_is_not_judged():
    v = judge_scenarios(load(HOVER), sample(3, 0))
    assert all(x["feasible"] and not x["judged"] for x in v.values())


def _run(index: int, controller: str, ok: bool, failure: str) -> dict:
    return {"index": index, "controller": controller, "ok": ok, "failure": failure,
            "truth": {"perched": ok}, "metrics": {}, "has_perch": True, "scenario": {}}


def test_the_report_keeps_the_infeasible_out_of_the_rates_and_lists_them(perch):
    scenarios = [Scenario(index=0, name="s0", mass_scale=1.0),
                 Scenario(index=1, name="s1", mass_scale=1.25, thrust_scale=0.85),
                 Scenario(index=2, name="s2", mass_scale=0.9)]
    verdicts = judge_scenarios(perch, scenarios)
    assert [verdicts[i]["feasible"] for i in range(3)] == [True, False, True]
    runs = [_run(0, "chnn", True, "ok"), _run(1, "chnn", False, "slide_down"),
            _run(2, "chnn", False, "tumble_cut")]
    feasible = [r for r in runs if verdicts[r["index"]]["feasible"]]
    stats = results.aggregate(feasible, ["chnn"])
    assert stats["chnn"]["mission_ok"]["k"] == 1 and stats["chnn"]["mission_ok"]["n"] == 2
    f = results.feasibility_stats({sc.index: sc.label() for sc in scenarios}, verdicts, runs,
                                  ["chnn"], skipped=False)
    assert (f["judged"], f["feasible"], f["infeasible"]) == (True, 2, 1)
    [apart] = f["infeasible_scenarios"]
    assert apart["index"] == 1 and apart["outcomes"] == {"chnn": "slide_down"}
    assert apart["reason"] == verdicts[1]["reason"]
    meta = {"command": "groundstation evaluate x", "runs": 3, "seed": 0, "wall_s": 1.0,
            "jobs": 1, "paired": {}, "feasibility": f}
    md = report.markdown(stats, meta)
    assert "2 feasible, 1 infeasible (flown, outside the rates)" in md
    assert "| chnn | 2 / 1 | 50 % (1/2; " in md
    assert f"- s1 ({scenarios[1].label()}): {verdicts[1]['reason']} — chnn slide_down" in md


def test_a_controller_with_only_infeasible_runs_keeps_its_row():
    stats = results.aggregate([], ["chnn", "fl"])
    assert list(stats) == ["chnn", "fl"]
    assert stats["chnn"]["runs"] == 0 and stats["chnn"]["mission_ok"]["rate"] is None


def test_skip_infeasible_flies_only_the_feasible(tmp_path, perch):
    """Seed 10: scenario 0 is infeasible on its truth, scenario 1 feasible; one flight."""
    v = judge_scenarios(perch, sample(2, 10))
    assert [v[0]["feasible"], v[1]["feasible"]] == [False, True]
    out = tmp_path / "ev"
    res = evaluate(PERCH, ["chnn"], 2, seed=10, jobs=1, out=out, record="none",
                   skip_infeasible=True)
    assert [r["index"] for r in res["runs"]] == [1]
    f = res["meta"]["feasibility"]
    assert (f["feasible"], f["infeasible"], f["skipped"]) == (1, 1, True)
    assert f["infeasible_scenarios"][0]["outcomes"] == {"chnn": results.NOT_FLOWN}
    assert res["controllers"]["chnn"]["runs"] == 1
    data = json.loads((out / "evaluation.json").read_text())
    assert data["meta"]["feasibility"] == f
    assert [x["feasible"] for x in data["feasibility"]] == [False, True]
    md = (out / "evaluation.md").read_text()
    assert "1 feasible, 1 infeasible (skipped)" in md and "- s0 (" in md
