"""Range-aided x near the wall (groundstation.flight.estimation.wall_aiding): pure, no simulator."""

from __future__ import annotations

import itertools
import math

import pytest

from groundstation.flight.estimation.wall_aiding import WallAiding, WallAidingConfig

DT = 0.01
WALL = 1.06


def fly(aid: WallAiding, t0: float, t1: float, x_true, x_est, vx_est, *, drop=(),
        ranger_dt: float = 0.1, noise_mm: float = 0.0):
    """Tick at 100 Hz; the ranger reads every ``ranger_dt`` (held in between, like the
    telemetry), in mm; returns [(t, aided x, aided vx, truth x)]."""
    out = []
    n0, n1 = round(t0 / DT), round(t1 / DT)
    held = None
    for k in range(n0, n1):
        t = k * DT
        if k % round(ranger_dt / DT) == 0 and not any(a <= t < b for a, b in drop):
            mm = round((WALL - x_true(t)) * 1000 + noise_mm * math.sin(37.0 * t))
            held = mm / 1000.0
        elif any(a <= t < b for a, b in drop):
            held = None
        a = aid.update(t, x_est(t), vx_est(t), held, 0.0)
        out.append((t, x_est(t) + a.dx_m, vx_est(t) + a.dvx_mps, x_true(t), a))
    return out


def test_starts_continuous_with_the_estimate():
    aid = WallAiding()
    # far from the wall: nothing; the first reading in range fixes the wall, correction 0
    rows = fly(aid, 0.0, 2.5, lambda t: 0.3 + 0.1 * t, lambda t: 0.25 + 0.1 * t, lambda t: 0.1)
    first = next(r for r in rows if r[4].active)
    assert first[0] > 1.55  # range 0.76 → 0.6 m at t = 1.6 s
    assert first[1] == pytest.approx(0.25 + 0.1 * first[0], abs=1e-9)
    assert aid.x_wall_m == pytest.approx(WALL - 0.05, abs=2e-3)  # in the estimate's frame
    xs = [r[1] for r in rows]
    assert max(abs(b - a) for a, b in itertools.pairwise(xs)) < 0.005  # no step


def test_follows_a_moving_range_when_the_estimate_stalls():
    aid = WallAiding()
    # the estimate reads stopped while the vehicle closes at 0.1 m/s (the traced failure)
    rows = fly(aid, 0.0, 3.0, lambda t: 0.5 + 0.1 * t, lambda t: 0.5, lambda t: 0.0)
    late = [r for r in rows if r[0] > 2.0]
    offset = aid.x_wall_m - WALL  # the aided frame is the estimate's at the start
    for _t, x, vx, xt, _a in late:
        assert x - offset == pytest.approx(xt, abs=0.01)
        assert vx == pytest.approx(0.1, abs=0.02)


def test_extrapolates_between_readings():
    aid = WallAiding()
    rows = fly(aid, 0.0, 3.0, lambda t: 0.5 + 0.08 * t, lambda t: 0.5 + 0.04 * t,
               lambda t: 0.04)
    offset = aid.x_wall_m - WALL
    late = [r for r in rows if r[0] > 2.0]
    # between two readings (0.1 s) the aided x keeps moving at the true speed
    err = [abs(x - offset - xt) for _t, x, _vx, xt, _a in late]
    assert max(err) < 0.004
    xs = [r[1] for r in late]
    steps = [b - a for a, b in itertools.pairwise(xs)]
    assert min(steps) > 0.0  # monotonic: no staircase at 10 Hz


def test_a_dropped_reading_is_bridged_and_a_long_gap_freezes():
    cfg = WallAidingConfig()
    aid = WallAiding(cfg)
    rows = fly(aid, 0.0, 4.0, lambda t: 0.5 + 0.1 * t, lambda t: 0.5, lambda t: 0.0,
               drop=[(2.0, 2.1), (3.0, 3.8)])  # one reading, then 8
    offset = aid.x_wall_m - WALL
    bridged = [r for r in rows if 2.0 <= r[0] < 2.4]
    assert all(r[4].active for r in bridged)
    assert all(abs(r[1] - offset - r[3]) < 0.01 for r in bridged)
    frozen = [r for r in rows if 3.0 + cfg.hold_s + 0.05 < r[0] < 3.8]
    assert frozen and not any(r[4].active for r in frozen)
    assert len({round(r[4].dx_m, 9) for r in frozen}) == 1  # offset kept, bias dropped
    assert all(r[4].dvx_mps == 0.0 for r in frozen)
    back = [r for r in rows if r[0] > 3.85]
    assert back and back[-1][4].active


def test_disabled_freezes_and_noise_stays_small():
    aid = WallAiding()
    rows = fly(aid, 0.0, 2.0, lambda t: 0.6 + 0.05 * t, lambda t: 0.6, lambda t: 0.0,
               noise_mm=3.0)
    vxs = [r[2] for r in rows if r[0] > 1.5]
    assert max(vxs) - min(vxs) < 0.05
    before = aid.last.dx_m
    a = aid.update(2.0, 0.6, 0.0, 0.3, 0.0, enabled=False)
    assert not a.active and a.dx_m == before and a.dvx_mps == 0.0


def test_resumed_off_the_wall_it_starts_at_the_pin_and_follows_the_ranger():
    aid = WallAiding()
    fly(aid, 0.0, 1.0, lambda t: 0.6, lambda t: 0.6, lambda t: 0.0)  # fixes the wall
    assert aid.x_wall_m == pytest.approx(0.6 + 0.46, abs=2e-3)
    aid.update(1.0, 0.6, 0.0, None, 0.0, enabled=False)  # on the wall: frozen
    # off the wall the estimate has drifted to x 3.0 with 0.25 m/s; the pin said 0.95; the
    # vehicle really backs away from 0.95 at 0.2 m/s
    out = aid.resume(2.0, 0.95, 3.0, 0.25)
    assert out.active and 3.0 + out.dx_m == pytest.approx(0.95)
    assert 0.25 + out.dvx_mps == pytest.approx(0.0)  # the pin's velocity: no step
    rows = fly(aid, 2.0, 4.0, lambda t: 0.95 - 0.2 * (t - 2.0), lambda t: 3.0 + 0.25 * (t - 2.0),
               lambda t: 0.25)
    xs = [r[1] for r in rows]
    # no jump: the readings pull it over in steps of 2ω·Δt of the error (the first 2 cm)
    assert max(abs(b - a) for a, b in itertools.pairwise(xs)) < 0.02
    _t, x, vx, x_true, _ = rows[-1]
    assert x == pytest.approx(x_true, abs=0.01)
    assert vx == pytest.approx(-0.2, abs=0.05)
