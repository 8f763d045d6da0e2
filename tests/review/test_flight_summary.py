"""The end-of-flight text of the default perch flight: the criteria with their direction and
a pilot's units, the ground station's verdict apart from the simulator's truth, and why they
differ (the flight is the review's shared lockstep perch_fixed, seed 0)."""

from __future__ import annotations

import dataclasses
import json

from groundstation.criteria import truth
from groundstation.criteria.display import criterion_text
from groundstation.flight import summary_text
from groundstation.flight.status import FlightResult
from groundstation.flight.summary_text import format_summary


def test_the_perch_flight_reads_as_measured_then_as_true(case1_result: FlightResult):
    text = format_summary(case1_result)
    lines = text.splitlines()
    measured = next(i for i, ln in enumerate(lines) if ln.startswith("measured by the ground"))
    true = next(i for i, ln in enumerate(lines) if ln.startswith("simulator's truth"))
    assert measured < true and "decide the exit code, 0" in lines[measured]
    assert "not in the exit code" in lines[true]
    at = next(i for i, ln in enumerate(lines) if "4:perch" in ln)
    perch = " ".join(ln.strip() for ln in lines[at:at + 2])  # its criteria, whole, wrapped
    assert lines[at + 1].startswith(" " * 30) and all(len(ln) <= 100 for ln in lines[measured:true])
    assert "held " in perch and " ≥ 5 s ✓" in perch and "θ error " in perch and "°" in perch
    assert "height error " in text and " cm ≤ 5 cm ✓" in text
    assert " m ≤ " not in text and " rad" not in text  # cm, °, s throughout
    assert case1_result.ok
    # a perch on the wall off the target in y, unseen on board: the text says why
    off_in_y = dataclasses.replace(case1_result, truth={
        **case1_result.truth, "perched": False, "perched_but_y": True, "y_error_m": -0.075})
    lines = format_summary(off_in_y).splitlines()
    true = next(i for i, ln in enumerate(lines) if ln.startswith("simulator's truth"))
    assert lines[true + 1].startswith("  NOT perched (docs/perch-physics.md's check): on the "
                                      "wall, everything but y held")
    assert lines[true + 2].startswith("    at θ ") and " y −" in lines[true + 2]
    why = " ".join(ln.strip() for ln in lines[true + 3:true + 7])
    assert why.startswith("why they differ: nothing on board measures y")
    assert "flow deck" in why


def test_the_json_criteria_carry_op_and_unit(case1_result: FlightResult):
    d = json.loads(json.dumps(case1_result.to_dict(), default=str))
    crit = {k: c for s in d["steps"] for k, c in s["criteria"].items()}
    assert crit["perched_hold"]["op"] == "≥" and crit["perched_hold"]["unit"] == "s"
    assert crit["height"]["op"] == "≤" and crit["theta"]["unit"] == "rad"
    assert all({"ok", "value", "op", "limit", "unit"} <= set(c) for c in crit.values())
    back = FlightResult.from_dict(d)  # and read back, as the flight's parent does
    assert criterion_text("perched_hold", back.steps[3].criteria["perched_hold"]) == \
        criterion_text("perched_hold", crit["perched_hold"])


def test_the_text_knows_the_truth_checks_hold():
    assert summary_text.TRUTH_HOLD_S == truth.TRUTH_HOLD_S


def _perch_result(gs_ok: bool, truth_: dict) -> FlightResult:
    from groundstation.criteria import Op, Unit
    from groundstation.criteria.steps import CriterionResult
    from groundstation.flight.status import StepReport

    yz = CriterionResult.judge(Op.LE, 0.01 if gs_ok else 0.05, 0.03, Unit.M).as_dict()
    step = StepReport(3, "4:perch", "perch", "complete", 10.0, 16.0, {"position_yz": yz})
    return FlightResult(gs_ok, 0 if gs_ok else 1, "x", steps=[step], perched=True,
                        perch_hold_s=5.0, perch_position_error_m=yz["value"], truth=truth_)


def test_each_disagreement_gets_its_reason_and_agreement_none():
    truth_ok = {"perched": True, "hold_s": 5.0, "theta_rad": 1.0, "y_error_m": 0.01,
                "z_error_m": 0.0, "peak_normal_n": 0.3}
    text = format_summary(_perch_result(False, truth_ok))
    assert "why they differ: the vehicle did perch" in text and "(y, z) error" in text
    assert "why they differ" not in format_summary(_perch_result(True, truth_ok))
    slid = {"perched": False, "perched_but_y": False, "theta_rad": 0.9, "y_error_m": 0.0,
            "z_error_m": -0.2, "peak_normal_n": 0.3,
            "fraction_of_perch_phase": {"stick": 0.4, "contact N > 0.05 N": 0.9, "y ±0.05": 1.0}}
    text = format_summary(_perch_result(True, slid))
    assert "its conditions never held together for 2 s" in text
    assert "neither the wall's force nor the slip" in " ".join(text.split())
    assert "stick 40 %" in text and "y ±0.05" not in text
    never = format_summary(_perch_result(False, {"perched": False, "reached": False}))
    assert "the perch phase was never reached" in never and "why they differ" not in never
