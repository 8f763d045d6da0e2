"""Contact and perched detection from telemetry alone."""

from __future__ import annotations

import math

import pytest

from groundstation.mission.detection import (
    ContactDetector,
    DetectionConfig,
    Telemetry,
    tilt_rad,
    world_x_accel_g,
)


def tel(t, *, x=1.0, z=1.5, theta=1.0, roll=0.0, rng=None, vel=(0.0, 0.0, 0.0), acc=None):
    return Telemetry(t_s=t, pos_m=(x, 0.0, z), vel_mps=vel, rpy_rad=(roll, theta, 0.0),
                     front_range_m=rng, acc_g=acc, battery_v=3.9)


PERCH_RANGE_M = 0.05 / math.cos(1.0)  # 0.093 m: the front ray at θ = 1 rad, 5 cm from the wall


def test_front_range_at_the_perch_pose_is_contact_but_the_standoff_is_not():
    d = ContactDetector()
    assert d.update(tel(0.0, theta=0.0, rng=0.2), 0.0) == []
    assert not d.contact
    evs = d.update(tel(0.01, rng=PERCH_RANGE_M), 1.0)
    assert [e.event for e in evs] == ["contact"]
    assert d.contact and d.evidence == "range"


def test_a_long_range_while_pitched_is_not_contact():
    d = ContactDetector()
    d.update(tel(0.0, rng=0.15 / math.cos(1.0)), 1.0)  # 15 cm from the wall, pitched up
    assert not d.contact


def test_an_x_deceleration_spike_while_pitched_is_contact():
    d = ContactDetector()
    # body specific force that is -0.8 g along world x at θ = 1 rad, plus gravity support
    th = 1.0
    fx_w, fz_w = -0.8, 1.0
    acc_body = (math.cos(th) * fx_w - math.sin(th) * fz_w, 0.0,
                math.sin(th) * fx_w + math.cos(th) * fz_w)
    assert world_x_accel_g((0.0, th, 0.0), acc_body) == pytest.approx(-0.8)
    evs = d.update(tel(0.0, rng=None, acc=acc_body), 1.0)
    assert [e.event for e in evs] == ["contact"] and d.evidence == "spike"


def test_a_deceleration_while_level_is_just_braking():
    d = ContactDetector()
    d.update(tel(0.0, theta=0.0, acc=(-0.8, 0.0, 1.0)), 0.0)
    assert not d.contact


def test_contact_survives_short_dropouts_and_is_lost_after_50_ms():
    d = ContactDetector()
    d.update(tel(0.00, rng=PERCH_RANGE_M), 1.0)
    assert d.update(tel(0.04, rng=None), 1.0) == []  # 40 ms gap: still in contact
    assert d.contact
    d.update(tel(0.05, rng=PERCH_RANGE_M), 1.0)  # evidence again
    assert d.update(tel(0.10, rng=None), 1.0) == []  # exactly 50 ms: not yet lost
    evs = d.update(tel(0.11, rng=None), 1.0)  # 60 ms without evidence
    assert [e.event for e in evs] == ["contact_lost"]
    assert not d.contact


def _hold(d, t0, t1, theta_d=1.0, sink_mps=0.0, **kw):
    """Perched samples every 10 ms; ``sink_mps``: the height estimate falls this fast."""
    events = []
    t = t0
    while t <= t1 + 1e-9:
        events += d.update(tel(t, rng=PERCH_RANGE_M, z=1.5 - sink_mps * t, **kw), theta_d)
        t = round(t + 0.01, 10)
    return events


def test_perched_after_2_s_and_not_before():
    d = ContactDetector()
    evs = _hold(d, 0.0, 1.98)
    assert [e.event for e in evs] == ["contact"]
    assert not d.perched
    evs = _hold(d, 1.99, 2.05)
    assert [e.event for e in evs] == ["perched"]
    assert evs[0].t_s == pytest.approx(2.0)
    assert d.perched


def test_any_broken_condition_restarts_the_perched_clock():
    d = ContactDetector()
    _hold(d, 0.0, 1.5)
    for k in range(30):  # sliding down at 0.2 m/s for 0.3 s
        d.update(tel(1.51 + 0.01 * k, rng=PERCH_RANGE_M, z=1.5 - 0.002 * (k + 1)), 1.0)
    assert d.conditions_since_s is None
    _hold(d, 1.81, 3.7)
    assert not d.perched
    _hold(d, 3.71, 4.4)
    assert d.perched


@pytest.mark.parametrize("kw,theta_d", [
    ({"theta": 0.85}, 1.0),  # |θ − θ_d| = 0.15
    ({"roll": 0.15}, 1.0),
    ({"sink_mps": 0.06}, 1.0),
    ({"theta": 1.1}, 1.1),  # tumble rule: 63° tilt
])
def test_not_perched_when_a_condition_fails(kw, theta_d):
    d = ContactDetector(DetectionConfig(contact_distance_m=0.2))
    _hold(d, 0.0, 3.0, theta_d=theta_d, **kw)
    assert d.contact and not d.perched


def test_a_swing_past_the_tumble_tilt_shorter_than_the_firmware_s_rule_keeps_the_perch():
    """The firmware's tumble rule is acc.z < 0.5 g (60° of tilt) held for 1 s: a hold that
    swings to 61° for half a second is still perched; held at 61° for 1 s, it is not."""
    d = ContactDetector()
    _hold(d, 0.0, 2.5)
    assert d.perched
    _hold(d, 2.51, 3.0, theta=math.radians(61.0))
    assert d.perched
    _hold(d, 3.01, 3.5)
    _hold(d, 3.51, 4.55, theta=math.radians(61.0))
    assert not d.perched and "tilt" in d.perched_conditions(
        tel(4.55, rng=PERCH_RANGE_M, theta=math.radians(61.0)), 1.0)


def test_a_noisy_vertical_speed_estimate_alone_does_not_end_the_perch():
    """On the wall the estimator's vz wanders by ±0.05 m/s while the height holds."""
    d = ContactDetector()
    _hold(d, 0.0, 2.5)
    assert d.perched
    _hold(d, 2.51, 2.6, vel=(0.0, 0.0, 0.07))
    assert d.perched


def test_perched_time_is_configurable():
    d = ContactDetector(DetectionConfig(perched_after_s=0.5))
    _hold(d, 0.0, 0.6)
    assert d.perched


def test_tilt():
    assert tilt_rad(0.0, 1.0) == pytest.approx(1.0)
    assert tilt_rad(0.0, 0.0) == 0.0
