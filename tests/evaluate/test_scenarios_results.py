"""The sampler, the Wilson interval and the failure classification (no flights)."""

from __future__ import annotations

from urllib.parse import parse_qsl, urlsplit

import pytest

from groundstation.criteria.criterion import TruthCondition
from groundstation.evaluate import results
from groundstation.evaluate.failure_modes import FailureMode, classify
from groundstation.evaluate.runner import make_tasks
from groundstation.evaluate.scenarios import RANGES, Scenario, draw, sample
from groundstation.sim.config import parse_sim_uri


def test_the_sampler_is_seeded_and_prefix_stable():
    a, b = sample(20, seed=7), sample(20, seed=7)
    assert a == b
    assert sample(5, seed=7) == a[:5]
    assert sample(20, seed=8) != a
    assert draw(7, 13) == a[13]


def test_samples_stay_in_the_issue_ranges():
    for sc in sample(300, seed=1):
        for key, (lo, hi) in RANGES.items():
            assert lo <= getattr(sc, key) <= hi, key
    drags = [sc.drag_scale for sc in sample(300, seed=1)]
    assert min(drags) < 0.6 and max(drags) > 1.7


def test_every_controller_flies_the_same_scenarios():
    scs = sample(3, seed=2)
    tasks = make_tasks("m.yaml", ["chnn", "fl", "pid"], scs)
    assert len(tasks) == 9
    by = {}
    for t in tasks:
        by.setdefault(t["controller"], []).append(t["scenario"])
    assert by["chnn"] == by["fl"] == by["pid"] == [s.to_dict() for s in scs]


def test_a_scenario_is_a_valid_sim_uri():
    sc = draw(3, 0)
    uri = sc.uri(0.032)
    q = dict(parse_qsl(urlsplit(uri).query))
    assert float(q["mass_kg"]) == pytest.approx(0.032 * sc.mass_scale, rel=1e-5)
    _, cfg = parse_sim_uri(uri)
    assert cfg.profile.thrust_scale == pytest.approx(sc.thrust_scale, rel=1e-5)
    assert cfg.profile.drag_scale == pytest.approx(sc.drag_scale, rel=1e-5)
    assert cfg.sensor_noise_scale == pytest.approx(sc.noise_scale, rel=1e-5)
    assert cfg.scene.friction.mu_static == pytest.approx(sc.mu_s, rel=1e-5)
    assert cfg.scene.wind.gust_std_mps == pytest.approx(sc.gust_mps, rel=1e-5)
    assert cfg.faults.uplink_loss == pytest.approx(sc.loss, rel=1e-5)
    assert cfg.faults.latency_ms == pytest.approx(sc.latency_ms, rel=1e-5)
    assert cfg.seed == sc.sim_seed
    assert Scenario.from_dict(sc.to_dict()) == sc
    assert "friction" not in Scenario.nominal().sim_settings(0.032)  # the mission's wall


def test_wilson_interval_numbers():
    # Wilson 1927, z = 1.96, computed by hand: centre ± half of (p + z²/2n)/(1 + z²/n)
    lo, hi = results.wilson(8, 10)
    assert (lo, hi) == (pytest.approx(0.4902, abs=1e-4), pytest.approx(0.9433, abs=1e-4))
    lo, hi = results.wilson(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = results.wilson(10, 10)
    assert lo == pytest.approx(0.7225, abs=1e-4) and hi == pytest.approx(1.0)
    lo, hi = results.wilson(190, 200)
    assert (lo, hi) == (pytest.approx(0.9104, abs=1e-4), pytest.approx(0.9726, abs=1e-4))
    assert results.wilson(0, 0) == (0.0, 1.0)
    # exact at the ends for every n (200 left 1.7e-18 before, and the figure's error bar
    # went negative): the 200-run evaluation's PID rows
    assert all(results.wilson(0, n)[0] == 0.0 and results.wilson(n, n)[1] == 1.0
               for n in range(1, 501))


def _run(**kw):
    base = {"ok": False, "reason": "mission failed", "failsafes": [], "estop": None,
            "steps": [], "truth": {}, "truth_fractions": {}, "metrics": {}}
    base.update(kw)
    return base


PERCH = {"perch_contact_fraction": 0.9, "perch_sliding_fraction": 0.0, "perch_z_drop_m": 0.0,
         "perch_thrust_cap_fraction": 0.0}
TOUCHED = {"peak_normal_n": 0.3, "perched_but_y": False}
FM = FailureMode


@pytest.mark.parametrize(
    ("summary", "mode"),
    [
        (_run(ok=True), FM.OK),
        (_run(error="Traceback"), FM.ERROR),
        (_run(failsafes=["geofence", "tumble"], estop={"source": "failsafe"}), FM.TUMBLE_CUT),
        (_run(reason="emergency stop (failsafe): failsafe tumble"), FM.TUMBLE_CUT),
        (_run(failsafes=["geofence"]), FM.GEOFENCE),
        (_run(failsafes=["link_loss"]), FM.WATCHDOG),
        (_run(reason="supervisor: setpoint watchdog"), FM.WATCHDOG),
        (_run(truth=TOUCHED, metrics={**PERCH, "perch_sliding_fraction": 0.5}), FM.SLIDE_DOWN),
        (_run(truth=TOUCHED, metrics={**PERCH, "perch_z_drop_m": 0.08}), FM.SLIDE_DOWN),
        (_run(truth=TOUCHED, metrics={**PERCH, "perch_contact_fraction": 0.2}), FM.BOUNCE_OFF),
        (_run(truth=TOUCHED, truth_fractions={TruthCondition.THETA: 0.0},
              metrics={**PERCH, "perch_thrust_cap_fraction": 0.6}), FM.THRUST_SATURATION),
        (_run(truth=TOUCHED, truth_fractions={TruthCondition.THETA: 0.0},
              metrics={**PERCH, "perch_thrust_cap_fraction": 0.1},
              steps=[{"outcome": "timeout"}]), FM.TIMEOUT),
        (_run(steps=[{"outcome": "complete"}, {"outcome": "timeout"}]), FM.TIMEOUT),
        (_run(reason="success criteria not met: 4:perch (position_yz)",
              truth={**TOUCHED, "perched_but_y": True}, metrics=PERCH), FM.CRITERIA),
        (_run(), FM.OTHER),
    ],
)
def test_failure_classification(summary, mode):
    assert classify(summary) == mode


def test_the_failure_modes_keep_their_text():
    # the tables and the JSON print the members' values
    assert [str(m) for m in FailureMode] == [
        "ok", "tumble cut", "geofence", "watchdog", "slide-down", "bounce-off",
        "thrust saturation", "timeout", "criteria", "error", "other"]
    assert TruthCondition.THETA == "|θ-θd| < 0.1"


def test_aggregate_counts_rates_and_modes():
    runs = [
        {"controller": "chnn", "index": 0, "ok": True, "failure": "ok",
         "truth": {"perched": True, "perched_but_y": True, "hold_but_y_s": 3.0},
         "perch_hold_s": 5.0, "metrics": {"rmse_z_m": 0.02}, "has_perch": True},
        {"controller": "chnn", "index": 1, "ok": False, "failure": "slide-down",
         "truth": {}, "perch_hold_s": 0.0, "metrics": {"rmse_z_m": 0.04}},
        {"controller": "fl", "index": 0, "ok": False, "failure": "timeout",
         "truth": {}, "metrics": {"rmse_z_m": 0.10}},
        {"controller": "fl", "index": 1, "ok": False, "failure": "timeout",
         "truth": {}, "metrics": {"rmse_z_m": 0.08}},
    ]
    st = results.aggregate(runs)
    assert st["chnn"]["mission_ok"]["k"] == 1 and st["chnn"]["mission_ok"]["n"] == 2
    assert st["chnn"]["failure_modes"] == {"ok": 1, "slide-down": 1}
    assert st["fl"]["failure_modes"] == {"timeout": 2}
    assert st["chnn"]["metrics"]["rmse_z_m"]["median"] == pytest.approx(0.03)
    pr = results.paired_ratio(runs, "rmse_z_m", "chnn", "fl")
    assert pr["n"] == 2 and pr["a_lower"] == 2
    assert pr["median_ratio"] == pytest.approx((0.2 + 0.5) / 2)
