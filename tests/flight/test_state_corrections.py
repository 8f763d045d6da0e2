"""A tick's corrections in one view: ``StateCorrector.correct`` gives the floats, bit for
bit, and the events of the successive copies (the bridge's view, then re-anchoring's on it),
over an approach, a glitch, a touch and a leave that engage all of them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.stages import Stage
from groundstation.flight.estimation import (
    Bridging,
    CorrectionContext,
    Reanchoring,
    StateCorrector,
)
from groundstation.flight.state import ATT, POS, VEL, Measured, measure
from groundstation.flight.telemetry_store import TelemetrySnapshot
from groundstation.mission.detection import Telemetry

DT_S = 0.01


def _measured(t_s: float, pos: tuple[float, float, float], vx: float, pitch_rad: float,
              front_m: float | None) -> Measured:
    p = np.array(pos, dtype=float)
    v = np.array((vx, -0.0, 0.05))
    rpy = np.array((0.0, pitch_rad, 0.0))
    tel = Telemetry(t_s, p, v, rpy, front_m, (0.0, 0.0, 1.0), 3.9)
    return Measured(tel, p, v, rpy, np.zeros(3), True, True)


def _ctx(stage: Stage, free: bool, touch: tuple[float, float, float] | None) -> CorrectionContext:
    tx, ty, tz = touch if touch is not None else (None, None, None)
    return CorrectionContext(True, stage, "perch" if not free else "free", free, tx, ty, tz,
                             1.0, 0.1)


def _flight():
    """(measured, ctx) per tick: closing on a wall at x = 2 m (the front ranger's 10 Hz
    readings, a nose-up brake that puts the down ranger on the wall), on it, and off."""
    for k in range(400):
        t = k * DT_S
        x = min(1.2 + 0.4 * t, 1.98)
        pitch = -math.radians(15.0) if 1.5 <= t < 1.8 else 0.0
        z = 0.3 if 1.55 <= t < 1.9 else 1.0  # the ranger on the wall: the estimate reads low
        front = round(2.0 - x, 2) + 0.001 * (k // 10 % 3)  # changes at 10 Hz
        stage = Stage.NONE
        touch = None
        if 2.0 <= t < 3.0:
            stage, touch = Stage.CONTACT_HOLD, (1.97, 0.05, 1.0)
        elif t >= 3.0:
            touch = (1.97, 0.05, 1.0)
        drift = 0.002 * k if t >= 2.0 else 0.0  # the flow estimate drifts on the wall
        yield (_measured(t, (x - drift, 0.01 + drift, z), 0.4, pitch, front),
               _ctx(stage, t < 2.0, touch))


def _bits(m: Measured) -> tuple:
    tel = m.telemetry
    return (m.pos_m.tobytes(), m.vel_mps.tobytes(),
            None if tel is None else (np.asarray(tel.pos_m).tobytes(),
                                      np.asarray(tel.vel_mps).tobytes(), tel.t_s))


def test_one_pass_equals_the_successive_copies_bit_for_bit():
    one_notes: list[dict] = []
    two_notes: list[dict] = []
    one = StateCorrector(one_notes.append)
    bridging, reanchoring = Bridging(two_notes.append), Reanchoring(two_notes.append)
    changed = bridged = 0
    for m, ctx in _flight():
        before = _bits(m)
        a = one.correct(m, ctx)
        b = reanchoring.correct(bridging.correct(m, ctx), ctx)
        assert _bits(a) == _bits(b)
        assert _bits(m) == before  # the measured view is left as it was
        changed += a is not m
        bridged += bridging.bridge.bridging
    assert one_notes == two_notes
    events = {n["event"] for n in one_notes}
    assert events == {"estimate_bridge", "wall_aiding", "reanchor"}, one_notes
    assert changed > 100 and bridged > 5


@pytest.mark.parametrize("dx, dvx, still", [(0.0, 0.0, True), (-0.0, 0.0, False),
                                            (0.25, 0.0, False), (0.0, -0.1, False),
                                            (math.nan, 0.0, False)])
def test_corrected_is_shifted_then_with_height(dx, dvx, still):
    m = _measured(1.0, (-0.0, 0.5, -0.0), -0.0, 0.1, 0.3)
    ref = m.shifted(np.array([dx, 0.0, 0.0]), still, np.array([dvx, 0.0, 0.0]))
    assert _bits(m.corrected(dx, 0.0, dvx, still, None)) == _bits(ref)
    assert (m.corrected(dx, 0.0, dvx, still, None) is m) == (ref is m)
    assert _bits(m.corrected(dx, 0.0, dvx, still, (0.7, 0.2))) == _bits(ref.with_height(0.7, 0.2))


def _snapshot(**values: float) -> TelemetrySnapshot:
    v = dict.fromkeys(POS + VEL + ATT, 0.5)
    v.update(values)
    return TelemetrySnapshot(v, {}, 1, 0)


def test_measure_flags_a_non_finite_state_and_builds_fresh_arrays():
    assert measure(_snapshot(), 0.0).finite
    bad = measure(_snapshot(**{"stateEstimate.pitch": math.inf}), 0.0)
    assert not bad.finite and bad.complete and bad.telemetry is None
    assert not measure(_snapshot(**{"stateEstimate.vz": math.nan}), 0.0).finite
    a, b = measure(_snapshot(), 0.0), measure(_snapshot(), 0.0)
    assert a.pos_m is not b.pos_m and a.rates_radps is not b.rates_radps
    incomplete = measure(TelemetrySnapshot({}, {}, 0, 0), 0.0)
    assert not incomplete.complete and not incomplete.finite


def test_measuring_with_the_corrections_in_place_equals_correcting_a_copy():
    """``StateCorrector.measure`` writes the corrections into the view it has just built;
    the floats and events are those of ``correct(measure(...))``."""
    in_place_notes: list[dict] = []
    copy_notes: list[dict] = []
    in_place, copying = StateCorrector(in_place_notes.append), StateCorrector(copy_notes.append)
    for m, ctx in _flight():
        tel = m.telemetry
        assert tel is not None and tel.front_range_m is not None
        values = dict(zip(POS + VEL, m.pos_m.tolist() + m.vel_mps.tolist(), strict=True))
        values.update(zip(ATT, (0.0, -math.degrees(m.rpy_rad[1]), 0.0), strict=True))
        values["range.front"] = tel.front_range_m * 1000.0
        snap = TelemetrySnapshot(values, {}, 1, 0)
        a = in_place.measure(snap, tel.t_s, ctx)
        b = copying.correct(measure(snap, tel.t_s), ctx)
        assert _bits(a) == _bits(b)
    assert in_place_notes == copy_notes and len(in_place_notes) >= 3


@pytest.mark.parametrize("dx, dvx, still, height", [(0.0, 0.0, True, None),
                                                    (-0.0, 0.0, False, (0.7, 0.2)),
                                                    (0.25, -0.1, False, None),
                                                    (math.nan, 0.0, False, (0.7, -0.0))])
def test_correct_in_place_writes_what_corrected_builds(dx, dvx, still, height):
    m = _measured(1.0, (-0.0, 0.5, -0.0), -0.0, 0.1, 0.3)
    ref = m.corrected(dx, 0.0, dvx, still, height)
    m.correct_in_place(dx, 0.0, dvx, still, height)
    assert _bits(m) == _bits(ref)


def test_measured_with_height_replaces_z_and_vz_only():
    m = Measured(None, np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 0.3]), np.zeros(3),
                 np.zeros(3), True, True)
    h = m.with_height(1.5, 0.0)
    assert h.pos_m.tolist() == [1.0, 2.0, 1.5] and h.vel_mps.tolist() == [0.1, 0.2, 0.0]
    assert m.pos_m.tolist() == [1.0, 2.0, 3.0]  # the original is untouched
