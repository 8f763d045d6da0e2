"""The failsafe monitor's rules on their own (pure: a mission, a measurement, a time)."""

from __future__ import annotations

import math

import numpy as np

from groundstation.flight.safety import FailsafeConfig, FailsafeMonitor, upright_cos
from groundstation.flight.state import Measured
from groundstation.mission import loader
from groundstation.mission.detection import Telemetry
from tests.flight.conftest import MISSIONS

MISSION = loader.load(MISSIONS / "perch_fixed.yaml")


def _measured(pos, rpy=(0.0, 0.0, 0.0), battery=4.0, finite=True):
    pos = np.asarray(pos, dtype=float)
    tel = Telemetry(0.0, pos, np.zeros(3), np.asarray(rpy), None, None, battery)
    return Measured(tel if finite else None, pos, np.zeros(3), np.asarray(rpy), np.zeros(3),
                    finite, True)


def test_outside_the_geofence_in_free_flight_lands():
    mon = FailsafeMonitor(MISSION)
    [fs] = mon.check(1.0, "free", _measured((2.0, 0.0, 1.0)), 0.0, None, True)
    assert (fs.cause, fs.policy) == ("geofence", "land")


def test_on_the_wall_only_the_height_is_fenced():
    """The flow deck is blind at the perch's tilt: x and y drift in the estimate there."""
    mon = FailsafeMonitor(MISSION)
    assert mon.check(1.0, "perch", _measured((2.0, 3.0, 1.5)), 0.0, None, True) == []
    [fs] = mon.check(1.1, "perch", _measured((1.0, 0.5, 3.0)), 0.0, None, True)
    assert fs.cause == "geofence"


def test_a_cause_fires_once_until_it_clears():
    mon = FailsafeMonitor(MISSION)
    assert len(mon.check(1.0, "free", _measured((0, 0, 1)), 0.5, None, True)) == 1
    assert mon.check(1.01, "free", _measured((0, 0, 1)), 0.5, None, True) == []
    assert mon.check(1.02, "free", _measured((0, 0, 1)), 0.0, None, True) == []  # cleared
    assert len(mon.check(1.03, "free", _measured((0, 0, 1)), 0.5, None, True)) == 1


def test_the_link_loss_policy_follows_the_phase():
    policies = {}
    for phase in ("ground", "free", "perch"):
        [fs] = FailsafeMonitor(MISSION).check(1.0, phase, _measured((0, 0, 1)), 0.2, None,
                                              True)
        policies[phase] = fs.policy
    assert policies == {"ground": "cut", "free": "land", "perch": "hold"}


def test_a_tumble_cuts_after_300_ms():
    mon = FailsafeMonitor(MISSION)
    tilted = _measured((0, 0, 1), rpy=(0.0, 1.4, 0.0))
    assert mon.check(1.0, "perch", tilted, 0.0, None, True) == []
    assert mon.check(1.2, "perch", tilted, 0.0, None, True) == []
    [fs] = mon.check(1.31, "perch", tilted, 0.0, None, True)
    assert (fs.cause, fs.policy) == ("tumble", "cut")


def test_upside_down_is_a_tumble_for_the_host_rule_in_every_phase():
    """What the firmware's masked rules covered during the wall phase, the host's covers: its
    upside-down rule (acc.z < −0.2 g still) is a tilt beyond 101.5°, so beyond 70°, whichever
    Euler angles the estimate reports it in (cos φ · cos θ is the body z's vertical
    component); the tilt rule (acc.z < 0.5 g still: 60°) is the host's at 70°. The host cuts
    0.3 s after the tilt passes 70°, where the firmware's upside-down rule waits 0.1 s from
    the moment acc.z fell under 0.5 g, i.e. from 60°."""
    upside_down = math.degrees(math.acos(-0.2))
    assert upside_down > FailsafeConfig().tumble_tilt_deg
    for rpy in ((math.pi, 0.0, 0.0), (0.0, math.radians(105.0), 0.0), (math.pi, 0.3, 1.0),
                (math.radians(120.0), math.radians(20.0), 0.0)):
        for phase in ("free", "perch"):
            mon = FailsafeMonitor(MISSION)
            m = _measured((1.0, 0.5, 1.5), rpy=rpy)
            assert mon.check(1.0, phase, m, 0.0, None, True) == []
            [fs] = mon.check(1.3, phase, m, 0.0, None, True)
            assert (fs.cause, fs.policy) == ("tumble", "cut"), (rpy, phase)


def test_repeated_overruns_land():
    mon = FailsafeMonitor(MISSION)
    for k in range(10):
        mon.note_overrun(1.0 + 0.05 * k)
    [fs] = mon.check(1.5, "free", _measured((0, 0, 1)), 0.0, None, True)
    assert (fs.cause, fs.policy) == ("overruns", "land")


def test_the_tumble_shortcut_agrees_with_the_exact_tilt_near_the_limit():
    """Above :func:`upright_cos` the check skips ``acos``: it may only do so where the exact
    tilt is within the limit, so the tumble decision is the same on every tick."""
    limit = FailsafeConfig().tumble_tilt_deg
    bound = upright_cos(limit)
    edge = math.radians(limit)
    for d in np.linspace(-1e-3, 1e-3, 4001):
        for roll, pitch in ((edge + d, 0.0), (0.0, edge + d), ((edge + d) / 2, (edge + d) / 2)):
            c = math.cos(roll) * math.cos(pitch)
            exact = math.degrees(math.acos(max(-1.0, min(1.0, c)))) > limit
            if c > bound:
                assert not exact
    assert upright_cos(0.0) == upright_cos(180.0) == 2.0  # no shortcut: always exact


def test_a_tumble_is_found_however_the_shortcut_falls():
    mon = FailsafeMonitor(MISSION)
    just_over = math.radians(FailsafeConfig().tumble_tilt_deg) + 1e-7
    tilted = _measured((0, 0, 1), rpy=(0.0, just_over, 0.0))
    assert mon.check(1.0, "perch", tilted, 0.0, None, True) == []
    [fs] = mon.check(1.31, "perch", tilted, 0.0, None, True)
    assert fs.cause == "tumble"
