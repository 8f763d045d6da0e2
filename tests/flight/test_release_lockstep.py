"""After the release, on a real lockstep flight: the post-release x/y tracking is measured,
carried in the result and printed, and leaving the wall does not kick the vehicle."""

from __future__ import annotations

import math

from groundstation.criteria.tracking import release_ticks, release_tracking
from groundstation.flight.summary_text import format_summary
from groundstation.mission.phases import MissionPhase


def test_the_release_is_measured_on_the_flights_own_trace(perch_flight):
    result, session = perch_flight
    m = result.metrics
    trace = session.trace
    rows = release_ticks(trace)
    assert rows is not None and len(rows) > 300  # back-off and landing: seconds of ticks
    phase = trace.phase
    assert phase[rows[0] - 1] == MissionPhase.PERCH and phase[rows[0]] == MissionPhase.FREE
    assert rows[-1] + 1 == len(phase) or phase[rows[-1] + 1] == MissionPhase.GROUND
    r = release_tracking(trace)
    assert m["release_rmse_xy_m"] == r.rmse_xy_m
    assert math.isclose(m["release_rmse_xy_m"] ** 2,
                        m["release_rmse_x_m"] ** 2 + m["release_rmse_y_m"] ** 2)
    assert m["truth_release_rmse_xy_m"] is not None  # sim://: the truth beside it
    text = format_summary(result)
    assert "after the release, to the touchdown" in text and "its swing" in text


def test_leaving_the_wall_does_not_swing_the_vehicle_in_x(perch_flight):
    # x is range-aided off the wall and the back-off starts from where the vehicle is: the
    # estimate's x tracks its reference within centimetres (y, which nothing measures, is
    # left to the flow estimate)
    result, _ = perch_flight
    assert result.metrics["release_rmse_x_m"] < 0.05
    assert result.metrics["release_rmse_xy_m"] < 0.12
