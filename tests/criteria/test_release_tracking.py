"""The post-release x/y tracking: which ticks it covers and what it measures."""

from __future__ import annotations

import math

import pytest

from groundstation.criteria import FlightTrace
from groundstation.criteria.tracking import release_ticks, release_tracking, trace_figures
from groundstation.mission import loader
from tests.criteria.test_criteria import MISSION, _add, _truth


def _flight(with_truth: bool = True) -> FlightTrace:
    """ground 2 ticks, free 3, perch 3, free 4 (the release), ground 2; the estimate is off
    the reference by (0.03, -0.04) after the release, the truth by (0.10, 0.0) at its first
    free tick and (0.10, 0.02) afterwards."""
    tr = FlightTrace()
    t = 0.0
    rows = (["ground"] * 2 + ["free"] * 3 + ["perch"] * 3 + ["free"] * 4 + ["ground"] * 2)
    k_free_after = 0
    for i, phase in enumerate(rows):
        after = phase == "free" and i > 7
        pos = (1.03, 0.46, 1.0) if after else (1.5, 0.5, 1.0)  # before: off by 0.5 in x
        truth = None
        if with_truth:
            ty = 0.5 if k_free_after == 0 else 0.52
            truth = _truth(x_m=1.1 if after else 9.0, y_m=ty if after else 9.0, z_m=1.0)
        if after:
            k_free_after += 1
        _add(tr, t, 0, phase, pos=pos, ref=(1.0, 0.5, 1.0),
             truth=truth if with_truth else None)
        t += 0.01
    return tr


def test_the_release_is_the_free_run_after_the_last_perch_tick():
    tr = _flight()
    assert release_ticks(tr).tolist() == [8, 9, 10, 11]


def test_estimate_and_truth_against_the_reference_after_the_release():
    r = release_tracking(_flight())
    assert r.rmse_x_m == pytest.approx(0.03)
    assert r.rmse_y_m == pytest.approx(0.04)
    assert r.rmse_xy_m == pytest.approx(0.05)
    # truth − reference: (0.1, 0.0) once, then (0.1, 0.02) three times
    assert r.truth_rmse_xy_m == pytest.approx(math.sqrt(0.01 + 3 * 0.0004 / 4))
    # less the truth − estimate offset at the first free tick, (0.07, 0.04): the swing is
    # (0.03, -0.04) once and (0.03, -0.02) three times
    assert r.truth_swing_xy_m == pytest.approx(
        math.sqrt(0.0009 + (0.0016 + 3 * 0.0004) / 4))
    assert r.duration_s == pytest.approx(0.03)


def test_no_truth_no_truth_figures_and_no_release_no_figures():
    r = release_tracking(_flight(with_truth=False))
    assert r.truth_rmse_xy_m is None and r.truth_swing_xy_m is None
    tr = FlightTrace()
    for i in range(5):
        _add(tr, i * 0.01, 0, "free")
    assert release_tracking(tr) is None
    perch_to_ground = FlightTrace()
    for i, phase in enumerate(["free", "perch", "ground"]):
        _add(perch_to_ground, i * 0.01, 0, phase)
    assert release_tracking(perch_to_ground) is None


def test_the_figures_carry_it_under_the_evaluations_keys():
    d = trace_figures(loader.load(MISSION), _flight()).as_dict()
    assert d["release_rmse_xy_m"] == pytest.approx(0.05)
    assert {"release_rmse_x_m", "release_rmse_y_m", "truth_release_rmse_xy_m",
            "truth_release_swing_xy_m"} <= d.keys()
    assert "release_rmse_xy_m" not in trace_figures(
        loader.load(MISSION), _no_release()).as_dict()


def _no_release() -> FlightTrace:
    tr = FlightTrace()
    for i in range(4):
        _add(tr, i * 0.01, 0, "free", truth=_truth())
    return tr


