"""The controllers closing the loop on the fake Crazyflie through the real cflib stack:
telemetry from log blocks, RPYT setpoints, lockstep at 100 Hz.

Profile ``paper`` (40 g) against the controllers' nominal 32 g: a 25 % mass error that plain
feedback linearisation cannot see and the Chebyshev network must learn.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from cflib.crazyflie.log import LogConfig

import groundstation.sim as gsim
from controllers import Reference, VehicleModel, VehicleState, make_controller
from groundstation.link.conventions import rpy_from_firmware_deg
from groundstation.sim import registry
from tests.conftest import connected, unique_uri

DT_S = 0.01
CLIMB_S = 2.5


def _min_jerk(t: float, duration: float) -> tuple[float, float, float]:
    s = min(max(t / duration, 0.0), 1.0)
    p = 10 * s**3 - 15 * s**4 + 6 * s**5
    v = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    a = (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    return p, v, a


def _fly(kind: str, seconds: float, target=(0.0, 0.0, 1.0), seed: int = 7):
    """Take off and climb 1 m on a minimum-jerk reference, then hold; returns per-tick
    (t, reference z, estimated z, true z, true x) and the controller."""
    uri = unique_uri(f"speed=lockstep&seed={seed}&profile=paper&wall_x=none")
    ctl = make_controller(kind, None, VehicleModel(mass_kg=0.032))
    trace = []
    with connected(uri) as scf:
        v = gsim.get_vehicle(uri)
        latest: dict = {}
        blocks = (
            ("stateEstimate.x", "stateEstimate.y", "stateEstimate.z", "stateEstimate.vx",
             "stateEstimate.vy", "stateEstimate.vz"),
            ("stateEstimate.roll", "stateEstimate.pitch", "stateEstimate.yaw"),
        )
        for i, names in enumerate(blocks):
            lc = LogConfig(f"cl{i}", 10)
            for name in names:
                lc.add_variable(name)
            lc.data_received_cb.add_callback(lambda ts, d, c: latest.update(d))
            scf.cf.log.add_config(lc)
            lc.start()
        cf = scf.cf
        cf.commander.send_setpoint(0, 0, 0, 0)  # unlock
        for _ in range(30):
            v.advance(DT_S)
            if len(latest) == 9:
                break
        z0 = latest["stateEstimate.z"]
        start = np.array([latest["stateEstimate.x"], latest["stateEstimate.y"], z0])
        goal = np.array(target)
        for k in range(int(seconds / DT_S)):
            t = k * DT_S
            p, dp, ddp = _min_jerk(t, CLIMB_S)
            ref = Reference(
                pos_m=start + (goal - start) * p, vel_mps=(goal - start) * dp,
                acc_mps2=(goal - start) * ddp,
            )
            state = VehicleState(
                t_s=t,
                pos_m=[latest[f"stateEstimate.{a}"] for a in "xyz"],
                vel_mps=[latest[f"stateEstimate.v{a}"] for a in "xyz"],
                rpy_rad=rpy_from_firmware_deg(
                    latest["stateEstimate.roll"], latest["stateEstimate.pitch"],
                    latest["stateEstimate.yaw"],
                ),
            )
            cmd = ctl.update(state, ref, DT_S)
            assert all(math.isfinite(x) for x in cmd.as_setpoint())
            assert 0 <= cmd.thrust <= 60000
            cf.commander.send_setpoint(*cmd.as_setpoint())
            v.advance(DT_S)
            truth = v.truth()
            trace.append((t, float(ref.pos_m[2]), latest["stateEstimate.z"], truth.z_m,
                          truth.x_m))
    registry.remove(uri)
    return np.array(trace), ctl


def _steady_error_m(trace: np.ndarray, t_from: float, t_to: float) -> float:
    sel = (trace[:, 0] >= t_from) & (trace[:, 0] < t_to)
    return float(np.mean(trace[sel, 1] - trace[sel, 2]))


@pytest.fixture(scope="module")
def chnn_flight():
    return _fly("chnn", CLIMB_S + 6.0)


@pytest.fixture(scope="module")
def fl_flight():
    return _fly("fl", CLIMB_S + 6.0)


def test_chnn_learns_the_25_percent_mass_error_within_5s_of_the_climb(chnn_flight):
    trace, ctl = chnn_flight
    error = _steady_error_m(trace, CLIMB_S + 4.0, CLIMB_S + 5.0)
    assert abs(error) < 0.01, f"steady altitude error {error * 100:.1f} cm"
    z = ctl.internals()["channels"]["z"]
    assert z["f_hat"] < -1.0  # it learned a missing upward acceleration (40 g vs 32 g)


def test_plain_feedback_linearisation_keeps_the_mass_error_as_an_offset(fl_flight):
    trace, _ = fl_flight
    error = _steady_error_m(trace, CLIMB_S + 4.0, CLIMB_S + 5.0)
    assert error > 0.03, f"FL+PD steady error only {error * 100:.1f} cm"


def test_the_truth_agrees_with_what_the_controller_regulated(chnn_flight):
    trace, _ = chnn_flight
    sel = trace[:, 0] >= CLIMB_S + 4.0
    assert np.mean(np.abs(trace[sel, 2] - trace[sel, 3])) < 0.02  # ToF-based z estimate


def test_a_plus_x_reference_moves_the_fake_toward_plus_x():
    """The sign chain controller → cflib → firmware → physics, end to end."""
    trace, _ = _fly("chnn", CLIMB_S + 3.0, target=(0.5, 0.0, 1.0))
    assert trace[-1, 4] > 0.3
