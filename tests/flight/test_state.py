"""From a telemetry snapshot to the controllers' state: what reaches them, in their units."""

from __future__ import annotations

import math

from groundstation.flight.state import (
    ACC,
    ATT,
    GYRO,
    POS,
    RATE_LOOP,
    VEL,
    _all_finite,
    measure,
)
from groundstation.flight.telemetry_store import TelemetrySnapshot
from groundstation.link.conventions import body_rates_from_firmware_dps, rpy_from_firmware_deg


def _snapshot(**extra: float) -> TelemetrySnapshot:
    values = dict.fromkeys(POS + VEL, 0.0)
    values.update(zip(ATT, (2.0, 57.3, 5.0), strict=True))  # deg, the legacy pitch sign
    values.update(extra)
    return TelemetrySnapshot(values=values, stamps={}, seq=1, taken_ns=0)


def test_the_accelerometer_z_reaches_the_controllers_in_g():
    """On the wall the perch hold reads its true tilt from acc.z (cos tilt at rest), the
    quantity the firmware's tumble rule watches; without an accelerometer it is None."""
    m = measure(_snapshot(**dict(zip(ACC, (-0.84, 0.01, 0.54), strict=True))), 1.0)
    state = m.vehicle_state(1.0, contact=True)
    assert state.acc_z_g == 0.54
    assert math.isclose(state.rpy_rad[0], math.radians(2.0))
    assert measure(_snapshot(), 1.0).vehicle_state(1.0, contact=True).acc_z_g is None
    nan = measure(_snapshot(**dict(zip(ACC, (0.0, 0.0, math.nan), strict=True))), 1.0)
    assert nan.vehicle_state(1.0, contact=True).acc_z_g is None


def test_the_views_arrays_hold_each_quantity_converted_and_apart():
    """One array behind the four views: each holds its own quantity, as the conventions
    convert it, and writing one (the corrections do) leaves the others as they were."""
    gyro = (10.0, -20.0, 30.0)
    snap = _snapshot(**{"stateEstimate.x": 1.5, "stateEstimate.vz": -0.25},
                     **dict(zip(GYRO, gyro, strict=True)))
    m = measure(snap, 1.0)
    assert m.pos_m.tolist() == [1.5, 0.0, 0.0]
    assert m.vel_mps.tolist() == [0.0, 0.0, -0.25]
    assert m.rpy_rad.tolist() == list(rpy_from_firmware_deg(2.0, 57.3, 5.0))
    assert m.rates_radps.tolist() == list(body_rates_from_firmware_dps(*gyro))
    m.pos_m[:] = 9.0
    m.vel_mps[0:2] = 7.0
    assert m.rpy_rad.tolist() == list(rpy_from_firmware_deg(2.0, 57.3, 5.0))
    assert m.vel_mps.tolist() == [7.0, 7.0, -0.25]
    assert m.rates_radps.tolist() == list(body_rates_from_firmware_dps(*gyro))
    vs = measure(_snapshot(**{"range.front": 250.0, "acc.x": 0.0, "acc.y": 0.0, "acc.z": 0.9,
                              **dict(zip(RATE_LOOP, (1.0, 2.0, 0.0), strict=True))}),
                 1.0).vehicle_state(3.0, contact=True)
    assert (vs.t_s, vs.contact, vs.front_range_m, vs.acc_z_g) == (3.0, True, 0.25, 0.9)
    assert vs.rate_loop is not None and vs.rate_loop.pitch_i_out == -2.0
    bad_gyro = measure(_snapshot(**dict(zip(GYRO, (0.0, math.nan, 0.0), strict=True))), 1.0)
    assert bad_gyro.finite and bad_gyro.rates_radps.tolist() == [0.0, 0.0, 0.0]


def test_finiteness_survives_a_sum_that_overflows():
    """The finiteness test goes through the values' sum; finite values whose sum overflows
    are still finite, a NaN or an infinity among them is not."""
    assert _all_finite((1e308, 1e308, 0.0))
    assert not _all_finite((1e308, math.inf, 0.0))
    assert not _all_finite((math.inf, -math.inf))
    assert not _all_finite((0.0, math.nan))
    big = measure(_snapshot(**{"stateEstimate.x": 1e308, "stateEstimate.y": 1e308}), 1.0)
    assert big.finite and big.telemetry is not None


def test_the_rate_loop_is_kept_only_when_finite_and_large_values_stay():
    """The firmware's integrals reach the controllers right-handed, the yaw in radians; a
    non-finite one drops the record; integrals far beyond the ilimit are still values."""
    ok = measure(_snapshot(**dict(zip(RATE_LOOP, (100.0, 200.0, 90.0), strict=True))), 1.0)
    assert ok.rate_loop is not None
    assert (ok.rate_loop.roll_i_out, ok.rate_loop.pitch_i_out) == (100.0, -200.0)
    assert ok.rate_loop.yaw_setpoint_rad == math.radians(90.0)
    bad = measure(_snapshot(**dict(zip(RATE_LOOP, (1.0, math.inf, 0.0), strict=True))), 1.0)
    assert bad.rate_loop is None
    big = measure(_snapshot(**dict(zip(RATE_LOOP, (1e308, -1e308, 0.0), strict=True))), 1.0)
    assert big.rate_loop is not None
    big_acc = measure(_snapshot(**dict(zip(ACC, (1e308, 1e308, 0.5), strict=True))), 1.0)
    assert big_acc.telemetry is not None and big_acc.telemetry.acc_g == (1e308, 1e308, 0.5)
