"""The records built every tick (``VehicleState``, ``Reference``, ``Command``): their own
``__init__`` keeps the dataclass contract (fields, defaults, conversion, equality, frozen)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controllers.stages import Phase, Stage
from controllers.types import Command, Reference, VehicleState, trusted_reference


def test_a_float64_3_vector_is_taken_as_it_is_and_anything_else_converted() -> None:
    p = np.array([1.0, 2.0, 3.0])
    s = VehicleState(0.0, p, [0, 0, 1], (0.1, 0.2, 0.3))
    assert s.pos_m is p  # what np.asarray(p, dtype=float) returns too
    assert s.vel_mps.dtype == np.float64 and s.vel_mps.tolist() == [0.0, 0.0, 1.0]
    assert s.rates_radps.tolist() == [0.0, 0.0, 0.0]
    assert VehicleState(0.0, p, p, p).rates_radps is not VehicleState(0.0, p, p, p).rates_radps
    for bad in ([1.0, 2.0], np.zeros((3, 1)), np.zeros(3, dtype=np.float32)[:2]):
        with pytest.raises(ValueError, match="pos_m must have shape"):
            VehicleState(0.0, bad, p, p)
    i32 = np.array([1, 2, 3], dtype=np.int32)
    assert Reference(i32).pos_m.dtype == np.float64


def test_keywords_defaults_and_text_members_work_as_before() -> None:
    r = Reference(pos_m=[1, 2, 3], phase="perch", theta_d_rad=1.0, stage="contact-hold")
    assert r.phase is Phase.PERCH and r.stage is Stage.CONTACT_HOLD
    assert r.vel_mps.tolist() == [0.0, 0.0, 0.0] and r.acc_mps2.tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="Reference: 'x' is not a valid Phase"):
        Reference([0, 0, 0], phase="x")
    s = VehicleState(t_s=1.0, pos_m=[0, 0, 0], vel_mps=[0, 0, 0], rpy_rad=[0, 0, 0],
                     contact=True, front_range_m=0.1, acc_z_g=0.9)
    assert (s.contact, s.front_range_m, s.rate_loop, s.acc_z_g) == (True, 0.1, None, 0.9)
    assert [f.name for f in dataclasses.fields(Command)] == [
        "roll_deg", "pitch_deg", "yawrate_dps", "thrust", "flags", "rate_mode"]


def test_the_records_stay_frozen_comparable_and_replaceable() -> None:
    c = Command(1.0, 2.0, 3.0, 30000)
    assert c == Command(1.0, 2.0, 3.0, 30000, frozenset(), False)
    assert hash(c) == hash(Command(1.0, 2.0, 3.0, 30000))
    assert c != Command(1.0, 2.0, 3.0, 30000, rate_mode=True)
    assert dataclasses.replace(c, thrust=1).thrust == 1
    s = VehicleState(0.0, [0, 0, 0], [0, 0, 0], [0, 0, 0])
    r = Reference([0, 0, 0])
    for rec, name in ((c, "thrust"), (s, "t_s"), (r, "yaw_rad")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(rec, name, 0)
    assert dataclasses.replace(s, t_s=2.0).t_s == 2.0
    assert repr(c).startswith("Command(roll_deg=1.0, pitch_deg=2.0")


def test_the_trusted_reference_is_the_reference_the_checked_init_makes() -> None:
    pos, vel, acc = np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 0.3]), np.zeros(3)
    args = (pos, vel, acc, 0.5, 0.0, Phase.PERCH, 1.0, Stage.CONTACT_HOLD)
    fast, checked = trusted_reference(*args), Reference(*args)
    assert type(fast) is Reference
    for f in dataclasses.fields(Reference):
        assert getattr(fast, f.name) is getattr(checked, f.name)
    assert fast == checked and repr(fast) == repr(checked)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.yaw_rad = 0.0  # type: ignore[misc]
