"""The typed trace and the criteria on synthetic flights (no simulator)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from groundstation.criteria import Criterion, FlightTrace, Op, StepOutcome, TruthCondition, Unit
from groundstation.criteria.steps import (
    perch_holds,
    perch_step_index,
    perch_target,
    step_criteria,
    step_spans,
)
from groundstation.criteria.tracking import free_rmse_m, trace_figures
from groundstation.criteria.truth import (
    TruthPerchCheck,
    TruthPerchNotReached,
    bridge_gaps,
    longest_window,
    truth_perch_check,
)
from groundstation.mission import loader

MISSION = Path(__file__).resolve().parents[2] / "missions" / "perch_fixed.yaml"


def _truth(**kw: float) -> SimpleNamespace:
    base = dict(x_m=0.0, y_m=0.0, z_m=0.0, vx_mps=0.0, vy_mps=0.0, vz_mps=0.0, roll_rad=0.0,
                pitch_rad=0.0, yaw_rad=0.0, wall_normal_n=0.0, wall_friction_n=0.0,
                wall_contact=False, wall_sliding=False, on_floor=False)
    base.update(kw)
    return SimpleNamespace(**base)


def _add(trace: FlightTrace, t: float, step: int, phase: str, pos=(0.0, 0.0, 0.0),
         ref=(0.0, 0.0, 0.0), pitch: float = 0.0, perched: bool = False, thrust: int = 30000,
         truth: SimpleNamespace | None = None) -> None:
    m = SimpleNamespace(pos_m=pos, rpy_rad=(0.0, pitch, 0.0))
    out = SimpleNamespace(step_index=step, phase=phase,
                          reference=SimpleNamespace(pos_m=ref, phase=phase, theta_d_rad=1.0))
    trace.add(t, m, out, SimpleNamespace(thrust=thrust), SimpleNamespace(perched=perched),
              truth)


def test_the_trace_grows_and_names_its_columns():
    tr = FlightTrace()
    for k in range(10_000):  # past the initial buffer: it doubles
        _add(tr, k * 0.01, k // 5000, "free" if k % 2 else "ground", pos=(k, 2.0 * k, 3.0),
             truth=_truth(z_m=float(k), on_floor=k == 0))
    assert len(tr) == 10_000 and tr.has_truth
    assert tr.pos[1234].tolist() == [1234.0, 2468.0, 3.0]
    assert tr.step[-1] == 1 and tr.t_s[-1] == pytest.approx(99.99)
    assert list(tr.phase[:3]) == ["ground", "free", "ground"]
    assert int(tr.in_phase("free").sum()) == 5000
    assert tr.truth["z"][9999] == 9999.0 and tr.truth["on_floor"][0]
    assert not FlightTrace().has_truth


def test_the_criteria_names_keep_their_text():
    assert [str(c) for c in Criterion] == ["height", "position", "perched_hold", "theta",
                                           "position_yz", "landed"]
    assert TruthCondition.THETA == "|θ-θd| < 0.1" and f"{TruthCondition.TILT}" == "tilt < 60°"
    assert StepOutcome.NOT_REACHED == "not reached" and StepOutcome.GUARD.ok
    assert not StepOutcome.TIMEOUT.ok


def test_windows_and_gaps():
    t = np.arange(10) * 0.01
    ok = np.array([1, 1, 0, 1, 1, 1, 1, 0, 1, 1], bool)
    assert longest_window(ok, t) == (pytest.approx(0.03), 6)
    assert longest_window(np.zeros(3, bool), t[:3]) == (0.0, -1)
    pressed = np.array([0, 1, 0, 0, 1, 0, 0, 0, 1, 0], bool)
    # interior gaps up to 2 ticks are bridged; the leading and trailing ones are not
    assert bridge_gaps(pressed, 2).tolist() == [0, 1, 1, 1, 1, 0, 0, 0, 1, 0]


def _perch_flight(perch_s: float = 3.0, on_target: bool = True
                  ) -> tuple[FlightTrace, object, int]:
    """A take-off, then the perch step perched for ``perch_s`` at θd (on its target's y and
    z, or 20 cm high)."""
    mission = loader.load(MISSION)
    i_perch = perch_step_index(mission)
    ty, tz = perch_target(mission, i_perch)
    tr = FlightTrace()
    t = 0.0
    for k in range(100):
        _add(tr, t, 0, "free", pos=(0.0, 0.0, 0.01 * k), ref=(0.0, 0.0, 0.01 * k),
             truth=_truth(z_m=0.01 * k))
        t += 0.01
    z = tz if on_target else tz + 0.2
    for _ in range(round(perch_s / 0.01)):
        _add(tr, t, i_perch, "perch", pos=(1.0, ty, z), ref=(1.0, ty, tz), pitch=1.0,
             perched=True, truth=_truth(x_m=1.0, y_m=ty, z_m=z, pitch_rad=1.0, wall_normal_n=0.3,
                                        wall_contact=True))
        t += 0.01
    return tr, mission, i_perch


def test_step_criteria_and_the_truth_check_of_a_held_perch():
    tr, mission, i = _perch_flight()
    holds = perch_holds(tr)
    assert holds[i] == pytest.approx(2.99)
    crit = step_criteria(mission, tr, i, holds)
    assert crit[Criterion.THETA].ok and crit[Criterion.POSITION_YZ].ok
    assert crit[Criterion.THETA].as_dict() == {"ok": True, "value": 0.0, "op": "<",
                                               "limit": 0.1, "unit": "rad", "slack": 0.0}
    hold = crit[Criterion.PERCHED_HOLD]  # 2.99 s against the mission's 5 s: short
    assert (hold.op, hold.unit, hold.limit, hold.ok) == (Op.GE, Unit.S, 5.0, False)
    check = truth_perch_check(mission, tr, vehicle=None)
    assert isinstance(check, TruthPerchCheck)
    assert check.perched and check.hold_s == pytest.approx(2.99)
    assert check.fraction_of_perch_phase[TruthCondition.CONTACT] == 1.0
    assert list(check.as_dict())[:4] == ["perched", "hold_s", "perched_but_y", "hold_but_y_s"]
    figures = trace_figures(mission, tr)
    assert figures is not None and figures.perch_truth is not None
    assert figures.perch_truth.contact_fraction == 1.0
    assert figures.as_dict()["rmse_free_m"] == free_rmse_m(tr) == 0.0


def test_an_off_target_perch_fails_its_position():
    tr, mission, i = _perch_flight(on_target=False)
    crit = step_criteria(mission, tr, i, perch_holds(tr))
    assert not crit[Criterion.POSITION_YZ].ok
    check = truth_perch_check(mission, tr, vehicle=None)
    assert isinstance(check, TruthPerchCheck) and not check.perched
    assert check.fraction_of_perch_phase[TruthCondition.Z] == 0.0


def test_a_flight_that_never_reached_the_perch():
    mission = loader.load(MISSION)
    tr = FlightTrace()
    _add(tr, 0.0, 0, "free", truth=_truth(on_floor=True))
    check = truth_perch_check(mission, tr, vehicle=None)
    assert check == TruthPerchNotReached(landed_on_floor=True)
    assert check.as_dict() == {"perched": False, "hold_s": 0.0, "reached": False,
                               "landed_on_floor": True}
    assert truth_perch_check(mission, FlightTrace(), vehicle=None) is None


def test_step_spans_from_the_mission_events():
    spans = step_spans([{"t_s": 0.0, "event": "start", "step_index": 0},
                        {"t_s": 3.0, "event": "complete", "step_index": 0},
                        {"t_s": 3.0, "event": "start", "step_index": 1},
                        {"t_s": 9.0, "event": "timeout", "step_index": 1},
                        {"t_s": 9.0, "event": "start", "step_index": 2},
                        {"t_s": 9.5, "event": "failsafe"}])
    assert [s.outcome for s in spans.values()] == [StepOutcome.COMPLETE, StepOutcome.TIMEOUT,
                                                   StepOutcome.INTERRUPTED]
    assert spans[1].start_s == 3.0 and spans[1].end_s == 9.0 and spans[2].end_s is None
