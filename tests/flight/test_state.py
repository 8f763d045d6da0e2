"""From a telemetry snapshot to the controllers' state: what reaches them, in their units."""

from __future__ import annotations

import math

from groundstation.flight.state import ACC, ATT, POS, VEL, measure
from groundstation.flight.telemetry_store import TelemetrySnapshot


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
