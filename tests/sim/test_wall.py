"""The wall: Multi-ranger readings, stick–slip friction at the 1 rad perch, tumble on the wall."""

from __future__ import annotations

import math

import pytest
from cflib.utils.multiranger import Multiranger

import groundstation.sim as gsim
from groundstation.sim import registry
from groundstation.sim.firmware import supervisor as sv
from tests.conftest import connected, set_param_sync, unique_uri

PERCH_PITCH_RAD = 1.0


def _bumper_reach_m(profile, pitch_rad: float) -> float:
    """How far ahead of the centre of mass the bumpers reach (world x) at a pitch."""
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    return max(c * p.x_m + s * p.z_m for p in profile.contact_points)


def test_multiranger_reads_the_wall_half_a_metre_ahead():
    uri = unique_uri("speed=lockstep&seed=5&wall_x=0.5")
    with connected(uri) as scf:
        v = gsim.get_vehicle(uri)
        scf.cf.high_level_commander.takeoff(1.5, 3.0)
        v.advance(5.0)
        with Multiranger(scf) as mr:
            for _ in range(50):  # the log block starts asynchronously on cflib's threads
                v.advance(0.1)
                if mr.front is not None:
                    break
            v.advance(0.2)
            truth = v.truth()
            assert truth.z_m == pytest.approx(1.5, abs=0.15)
            expected = 0.5 - truth.x_m
            assert mr.front == pytest.approx(expected, abs=0.02)
            assert expected == pytest.approx(0.5, abs=0.1)
            assert mr.back is None and mr.left is None and mr.right is None
            assert mr.up is None
            assert mr.down == pytest.approx(truth.z_m, abs=0.02)
    registry.remove(uri)


def _perch(friction: str, pitch_rad: float = PERCH_PITCH_RAD, seconds: float = 3.5):
    """Paper mass, placed just off the wall at the perch pitch, then pressed with full
    RPYT thrust; returns the vehicle and the truth once contact settled and at the end."""
    wall_x = 1.05
    uri = unique_uri(f"speed=lockstep&seed=3&profile=paper&wall_x={wall_x}&friction={friction}")
    with connected(uri) as scf:
        v = gsim.get_vehicle(uri)
        cf = scf.cf
        cf.commander.send_setpoint(0, 0, 0, 0)
        x = wall_x - _bumper_reach_m(v.profile, pitch_rad) - 0.005  # 5 mm off the wall
        v.place(x, 0.5, 1.5, pitch_rad=pitch_rad, motor_thrust_n=0.1)
        states = []
        for _i in range(int(seconds * 100)):
            cf.commander.send_setpoint(0, pitch_rad * 57.29578, 0, 60000)
            v.advance(0.01)
            states.append(v.truth())
        bits = v.supervisor_bits()
    registry.remove(uri)
    return v, states, bits


def test_rubber_at_1rad_with_paper_mass_sticks():
    v, states, _ = _perch("rubber")
    settled, end = states[50], states[-1]
    assert settled.wall_contact and end.wall_contact
    assert not end.wall_sliding
    assert abs(end.z_m - settled.z_m) < 0.01  # < 1 cm slide over 3 s
    assert end.pitch_rad == pytest.approx(PERCH_PITCH_RAD, abs=0.1)
    assert end.wall_normal_n > 0.05
    assert v.supervisor.state == sv.SupervisorState.FLYING  # acc.z = cos(1) = 0.54 > 0.5: no tumble


def test_wet_wall_mu_0_3_slides_down():
    _, states, _ = _perch("wet", seconds=2.0)
    settled, end = states[30], states[-1]
    assert end.z_m < settled.z_m - 0.1
    assert any(s.wall_sliding for s in states[30:])


def test_accelerometer_reads_cos_tilt_when_perched():
    v, _states, _ = _perch("rubber", seconds=2.0)
    assert v.acc_g[2] == pytest.approx(0.54, abs=0.05)


def test_perch_beyond_60_degrees_trips_the_tumble_check():
    v, _states, bits = _perch("rubber", pitch_rad=1.15, seconds=2.5)
    assert v.supervisor.state == sv.SupervisorState.CRASHED
    assert bits & sv.BIT_CRASHED


def _fly_in_and_perch(friction: str) -> list:
    """Paper drone: HL hover 20 cm off the wall, hand over to RPYT (a zero-thrust packet
    unlocks it, as on the real firmware), ramp the pitch to 1 rad in 0.4 s while raising
    the thrust to hold height; on contact switch roll and pitch to rate mode and press with
    a bounded pitch-rate correction (an angle command against a stuck airframe winds up the
    firmware's attitude integrators until the motors saturate and the stick breaks)."""
    uri = unique_uri(
        f"speed=lockstep&seed=3&profile=paper&wall_x=1.05&friction={friction}&x=0.85"
    )
    with connected(uri) as scf:
        v = gsim.get_vehicle(uri)
        cf = scf.cf
        cf.high_level_commander.takeoff(1.5, 3.0)
        v.advance(4.5)
        cf.commander.send_setpoint(0, 0, 0, 0)
        v.advance(0.01)
        hover = v.profile.hover_thrust_cmd
        states = []
        rate_mode = False
        for i in range(400):
            if not rate_mode and states and states[-1].wall_contact:
                set_param_sync(scf, "flightmode.stabModeRoll", 0)
                set_param_sync(scf, "flightmode.stabModePitch", 0)
                rate_mode = True
            if rate_mode:
                # on the true pitch: this is a test of the contact model, not of the
                # estimator (a few hundredths of estimate error move it on the lever's flat top)
                err = PERCH_PITCH_RAD - v.truth().pitch_rad
                q = max(-60.0, min(60.0, math.degrees(6.0 * err)))
                cf.commander.send_setpoint(0, q, 0, 60000)
            else:
                k = min(1.0, (i + 1) / 40)
                thrust = min(60000, int(hover / max(0.3, math.cos(k * PERCH_PITCH_RAD))))
                cf.commander.send_setpoint(0, math.degrees(k * PERCH_PITCH_RAD), 0, thrust)
            v.advance(0.01)
            states.append(v.truth())
    registry.remove(uri)
    return states


def test_flown_into_the_wall_and_pitched_up_the_paper_drone_perches_on_rubber():
    states = _fly_in_and_perch("rubber")
    first_contact = next(i for i, s in enumerate(states) if s.wall_contact)
    held = states[first_contact + 50 :]
    assert all(s.wall_contact for s in held)
    assert max(s.z_m for s in held) - min(s.z_m for s in held) < 0.02
    assert held[-1].pitch_rad == pytest.approx(PERCH_PITCH_RAD, abs=0.05)
    assert abs(held[-1].vx_mps) < 0.05 and abs(held[-1].vz_mps) < 0.05


def test_flown_into_a_plastic_wall_the_paper_drone_slides_down():
    """μs 0.35 is below the 0.42 that 40 g needs at the RPYT thrust cap (docs/perch-physics.md,
    the friction window)."""
    states = _fly_in_and_perch("plastic")
    first_contact = next(i for i, s in enumerate(states) if s.wall_contact)
    assert states[-1].z_m < states[first_contact].z_m - 0.3
