"""The trace's bounded window: a flight longer than it gives the figures of one that kept
every row (exact where groundstation.criteria.folded says so, the RMSEs to rounding)."""

from __future__ import annotations

import random
from pathlib import Path
from types import SimpleNamespace

import pytest

from groundstation.criteria import FlightTrace
from groundstation.criteria.steps import perch_holds, step_criteria
from groundstation.criteria.tracking import free_rmse_m, trace_figures
from groundstation.mission import loader
from groundstation.mission.model import StepKind

MISSION = Path(__file__).resolve().parents[2] / "missions" / "perch_fixed.yaml"
# (step, phase, ticks): take-off, two approaches, the perch, the release, the landing
PLAN = [(0, "free", 300), (1, "free", 400), (2, "free", 300), (3, "perch", 600),
        (4, "free", 200), (5, "free", 200)]


def _fly(*traces: FlightTrace, seed: int = 3) -> None:
    rng = random.Random(seed)
    t = 0.0
    for step, phase, n in PLAN:
        for _ in range(n):
            ref = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0, 1.5))
            pos = tuple(r + rng.gauss(0, 0.05) for r in ref)
            perched = phase == "perch" and rng.random() > 0.02
            m = SimpleNamespace(pos_m=pos, rpy_rad=(0.0, rng.gauss(1.0, 0.02), 0.0))
            out = SimpleNamespace(step_index=step, phase=phase, reference=SimpleNamespace(
                pos_m=ref, phase=phase, theta_d_rad=1.0))
            truth = SimpleNamespace(
                x_m=pos[0] + rng.gauss(0, 0.01), y_m=pos[1], z_m=pos[2] + rng.gauss(0, 0.01),
                vx_mps=0.0, vy_mps=0.0, vz_mps=0.0, roll_rad=rng.gauss(0, 0.1),
                pitch_rad=rng.gauss(0.3, 0.3), yaw_rad=0.0, wall_normal_n=rng.uniform(0, 0.4),
                wall_friction_n=0.0, wall_contact=True, wall_sliding=rng.random() < 0.1,
                on_floor=False)
            thrust = SimpleNamespace(thrust=rng.choice([30000, 59900, 60000, 45000]))
            for tr in traces:
                tr.add(t, m, out, thrust, SimpleNamespace(perched=perched), truth)
            t += 0.01


def test_a_flight_longer_than_the_window_keeps_its_figures():
    mission = loader.load(MISSION)
    whole, windowed = FlightTrace(), FlightTrace(window_ticks=700, fold_ticks=250)
    _fly(whole, windowed)
    assert whole.complete and not windowed.complete
    assert len(whole) == len(windowed) == sum(n for *_, n in PLAN)
    assert len(windowed.ticks) <= 700
    assert perch_holds(windowed) == perch_holds(whole)
    for i, step in enumerate(mission.steps):
        if step.kind in (StepKind.TAKEOFF, StepKind.APPROACH, StepKind.LAND):
            assert step_criteria(mission, windowed, i, {}) == step_criteria(mission, whole, i, {})
    a, b = trace_figures(mission, whole), trace_figures(mission, windowed)
    assert a is not None and b is not None
    da, db = a.as_dict(), b.as_dict()
    assert da.keys() == db.keys()
    for key, value in da.items():
        if "rmse" in key:
            assert db[key] == pytest.approx(value, rel=1e-12), key
        else:
            assert db[key] == value, key
    assert free_rmse_m(windowed) == pytest.approx(free_rmse_m(whole), rel=1e-12)


def test_a_flight_within_the_window_folds_nothing():
    tr = FlightTrace(window_ticks=5000, fold_ticks=1000)
    _fly(tr)
    assert tr.complete and len(tr.ticks) == len(tr) == 2000
    with pytest.raises(ValueError):
        FlightTrace(window_ticks=10, fold_ticks=20)


def test_each_tick_lands_in_its_named_columns():
    """The rows (made with the 3-vectors flattened) read back field by field as added, with
    numpy arrays and tuples alike, across a fold."""
    import numpy as np

    tr = FlightTrace(window_ticks=300, fold_ticks=100)
    rng = random.Random(5)
    added = []
    for k in range(450):
        pos = np.array([rng.uniform(-1, 1) for _ in range(3)])
        ref = tuple(rng.uniform(-1, 1) for _ in range(3))
        pitch, theta_d, thrust, perched = rng.gauss(0, 1), rng.gauss(0, 1), k * 7, k % 3 == 0
        m = SimpleNamespace(pos_m=pos, rpy_rad=np.array([0.0, pitch, 0.0]))
        out = SimpleNamespace(step_index=k // 100, phase="perch", reference=SimpleNamespace(
            pos_m=ref, phase="perch", theta_d_rad=theta_d))
        tr.add(0.01 * k, m, out, SimpleNamespace(thrust=thrust),
               SimpleNamespace(perched=perched), None)
        added.append((0.01 * k, k // 100, pos.tolist(), list(ref), pitch, theta_d, perched,
                      thrust))
    kept = added[-len(tr.ticks):]
    assert len(tr) == 450 and not tr.complete
    assert tr.t_s.tolist() == [a[0] for a in kept]
    assert tr.step.tolist() == [a[1] for a in kept]
    assert tr.pos.tolist() == [a[2] for a in kept]
    assert tr.ref.tolist() == [a[3] for a in kept]
    assert tr.pitch.tolist() == [a[4] for a in kept]
    assert tr.theta_d.tolist() == [a[5] for a in kept]
    assert tr.perched.tolist() == [a[6] for a in kept]
    assert tr.thrust.tolist() == [a[7] for a in kept]
    assert set(tr.phase.tolist()) == {"perch"}
