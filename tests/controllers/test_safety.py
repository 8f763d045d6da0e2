"""Bad input never makes a bad command: NaN or inf anywhere → a defined safe output, flagged."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers import Command, Reference, VehicleState, make_controller

KINDS = ("chnn", "fl", "pid")
any_float = st.floats(allow_nan=True, allow_infinity=True)
sane = st.floats(-3.0, 3.0)


def _finite_command(cmd: Command) -> bool:
    return (
        all(math.isfinite(v) for v in (cmd.roll_deg, cmd.pitch_deg, cmd.yawrate_dps))
        and isinstance(cmd.thrust, int)
        and 0 <= cmd.thrust <= 60000
    )


@settings(max_examples=150, deadline=None)
@given(
    kind=st.sampled_from(KINDS),
    phase=st.sampled_from(("free", "perch")),
    values=st.lists(sane, min_size=18, max_size=18),
    bad_index=st.integers(0, 17),
    bad=st.sampled_from((math.nan, math.inf, -math.inf)),
)
def test_non_finite_state_or_reference_gives_the_safe_flagged_command(
    kind: str, phase: str, values: list[float], bad_index: int, bad: float
) -> None:
    ctrl = make_controller(kind, {})
    good = VehicleState(0.0, np.array([0.0, 0.0, 1.0]), np.zeros(3), np.zeros(3))
    ref_ok = Reference(np.array([0.2, 0.0, 1.0]), phase=phase, theta_d_rad=1.0)
    before = ctrl.update(good, ref_ok, 0.01)
    weights_before = json.dumps(ctrl.internals())
    values[bad_index] = bad
    v = np.array(values)
    state = VehicleState(0.01, v[0:3], v[3:6], v[6:9])
    ref = Reference(v[9:12], v[12:15], v[15:18], phase=phase, theta_d_rad=1.0)
    cmd = ctrl.update(state, ref, 0.01)
    assert _finite_command(cmd)
    assert {"nonfinite_input", "safe_output"} <= cmd.flags
    if phase == "free":
        assert (cmd.roll_deg, cmd.pitch_deg, cmd.yawrate_dps) == (0.0, 0.0, 0.0)
        assert cmd.thrust == 42860
    else:  # on the wall, levelling drops the vehicle: hold the last good command
        assert (cmd.pitch_deg, cmd.thrust) == (before.pitch_deg, before.thrust)
    internals = ctrl.internals()
    json.dumps(internals, allow_nan=False)
    # no adaptation on a bad tick
    assert [c["weights"] for c in internals["channels"].values()] == [
        c["weights"] for c in json.loads(weights_before)["channels"].values()
    ]


@settings(max_examples=150, deadline=None)
@given(
    kind=st.sampled_from(KINDS),
    phase=st.sampled_from(("free", "perch")),
    values=st.lists(any_float, min_size=22, max_size=22),
    contact=st.booleans(),
    dt=st.sampled_from((0.01, 0.0, -0.01, math.nan, math.inf)),
)
def test_any_floats_at_all_never_give_nan_out(
    kind: str, phase: str, values: list[float], contact: bool, dt: float
) -> None:
    ctrl = make_controller(kind, {})
    v = np.array(values)
    state = VehicleState(float(v[18]), v[0:3], v[3:6], v[6:9], v[19:22], contact=contact,
                         front_range_m=float(v[17]))
    ref = Reference(v[9:12], v[12:15], v[15:18], yaw_rad=float(v[16]), phase=phase,
                    theta_d_rad=float(v[15]))
    for _ in range(3):
        cmd = ctrl.update(state, ref, dt)
        assert _finite_command(cmd)
    json.dumps(ctrl.internals(), allow_nan=False)


@pytest.mark.parametrize("kind", KINDS)
def test_internals_have_exactly_the_agreed_shape_and_are_json_safe(kind: str) -> None:
    ctrl = make_controller(kind, {})
    state = VehicleState(0.0, np.array([0.0, 0.0, 1.0]), np.zeros(3), np.zeros(3))
    ctrl.update(state, Reference(np.array([0.5, 0.0, 1.2])), 0.01)
    internals = json.loads(json.dumps(ctrl.internals(), allow_nan=False))
    assert set(internals) == {"controller", "channels", "u1_n", "phi_d_rad", "theta_d_rad"}
    assert internals["controller"] == kind
    assert set(internals["channels"]) == {"x", "y", "z"}
    keys = {"e", "e_dot", "E", "f_hat", "w_norm", "weights", "u", "saturated", "frozen"}
    for channel in internals["channels"].values():
        assert set(channel) == keys
        assert isinstance(channel["saturated"], bool) and isinstance(channel["frozen"], bool)
        assert all(isinstance(channel[k], float) for k in keys - {"weights", "saturated",
                                                                  "frozen"})
    assert len(internals["channels"]["x"]["weights"]) == (7 if kind == "chnn" else 0)
