"""The criteria's records carry their rule's direction and unit, and read in a pilot's
units (no flight: the records are built as the criteria build them)."""

from __future__ import annotations

import json
import math

import pytest

from groundstation.criteria import Criterion, Op, Unit
from groundstation.criteria.display import CM, DEG, criterion_text
from groundstation.criteria.steps import HOLD_SLACK_S, CriterionResult


@pytest.mark.parametrize(("op", "value", "limit", "slack", "ok"), [
    (Op.LE, 0.05, 0.05, 0.0, True), (Op.LE, 0.0501, 0.05, 0.0, False),
    (Op.LT, 0.07, 0.07, 0.0, False), (Op.GE, 4.99, 5.0, 0.02, True),
    (Op.GE, 4.97, 5.0, 0.02, False), (Op.GT, 5.0, 5.0, 0.0, False),
    (Op.EQ, 1.01, 1.0, 0.02, True), (Op.EQ, 1.03, 1.0, 0.02, False),
])
def test_the_verdict_is_the_rule_its_record_states(op, value, limit, slack, ok):
    rec = CriterionResult.judge(op, value, limit, Unit.S, slack)
    assert rec.ok is ok and rec.op is op
    d = json.loads(json.dumps(rec.as_dict()))  # as `fly --json` carries it
    assert Op(d["op"]) is op and Unit(d["unit"]) is Unit.S and d["ok"] is ok


def test_a_hold_reads_at_least_and_errors_read_as_errors():
    hold = CriterionResult.judge(Op.GE, 4.9901, 5.0, Unit.S, HOLD_SLACK_S).as_dict()
    assert criterion_text(Criterion.PERCHED_HOLD, hold) == \
        "held 4.99 s ≥ 5 s ✓ (within its 0.02 s slack)"
    short = CriterionResult.judge(Op.GE, 3.1, 5.0, Unit.S, HOLD_SLACK_S).as_dict()
    assert criterion_text(Criterion.PERCHED_HOLD, short) == "held 3.10 s ≥ 5 s ✗"
    height = CriterionResult.judge(Op.LE, 0.024, 0.05, Unit.M).as_dict()
    assert criterion_text(Criterion.HEIGHT, height) == "height error 2.4 cm ≤ 5 cm ✓"
    theta = CriterionResult.judge(Op.LT, 0.0275, 0.1, Unit.RAD).as_dict()
    assert criterion_text(Criterion.THETA, theta) == "θ error 1.6° < 5.7° ✓"
    landed = CriterionResult.judge(Op.LT, 0.09, 0.07, Unit.M).as_dict()
    assert criterion_text(Criterion.LANDED, landed) == "landed height 9.0 cm < 7 cm ✗"


def test_display_units():
    assert CM(-0.123, signed=True) == "−12.3 cm" and CM(0.0, signed=True) == "+0.0 cm"
    assert DEG(1.0) == "57.3°" and CM(None) == "-" and CM(math.nan) == "-"
    assert {c.label for c in Criterion} >= {"height error", "held", "θ error"}
