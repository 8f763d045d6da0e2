"""The scenario knobs of the evaluation: thrust-map, drag and sensor-noise scales.

Each key parses (and rejects nonsense with the key named), reaches the physics or the sensors,
and changes nothing at its default of 1.
"""

from __future__ import annotations

import random
import struct

import pytest

from groundstation.sim import inner_loop as il
from groundstation.sim import physics_kernel as pk
from groundstation.sim.config import KEYS, from_mapping, parse_sim_uri
from groundstation.sim.sensors import FlowSensor, Imu, MultiRanger, ZRanger
from groundstation.sim.vehicle import SimVehicle

LEVEL = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


def test_the_keys_are_documented_and_parse():
    for key in ("thrust_scale", "drag_scale", "noise_scale"):
        assert KEYS.get(key)
    _, cfg = parse_sim_uri("sim://k?thrust_scale=1.15&drag_scale=2&noise_scale=3")
    assert cfg.profile.thrust_scale == 1.15
    assert cfg.profile.drag_scale == 2.0
    assert cfg.sensor_noise_scale == 3.0
    default = from_mapping({})
    assert default.profile.thrust_scale == default.profile.drag_scale == 1.0
    assert default.sensor_noise_scale == 1.0


def test_a_profile_key_after_the_scales_keeps_them():
    _, cfg = parse_sim_uri("sim://k?thrust_scale=0.9&drag_scale=0.5&profile=paper&mass_kg=0.05")
    assert cfg.profile.name == "paper" and cfg.profile.mass_kg == 0.05
    assert cfg.profile.thrust_scale == 0.9 and cfg.profile.drag_scale == 0.5


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("thrust_scale", "2", "thrust_scale 2 out of range"),
        ("thrust_scale", "x", "thrust_scale must be a number"),
        ("drag_scale", "-1", "drag_scale -1 out of range"),
        ("noise_scale", "-0.5", "noise_scale must be >= 0"),
        ("noise_scale", "11", "noise_scale 11 out of range"),
    ],
)
def test_bad_values_name_the_key(key, value, match):
    with pytest.raises(ValueError, match=match):
        from_mapping({key: value})


def test_thrust_scale_reaches_the_motors():
    nominal = SimVehicle(from_mapping({"speed": "lockstep"}))
    scaled = SimVehicle(from_mapping({"speed": "lockstep", "thrust_scale": 1.15}))
    for i in (il.MOT_N_PER_CMD, il.MOT_F_MIN, il.MOT_F_AVAIL):
        assert scaled._mot[i] == pytest.approx(1.15 * nominal._mot[i])
    # the firmware's belief (the profile's map) is unchanged
    assert scaled.profile.thrust_max_per_motor_n == nominal.profile.thrust_max_per_motor_n


def _climb(query: str) -> float:
    """Height after 1.5 s of the same open-loop RPYT thrust, no onboard position control."""
    v = SimVehicle(parse_sim_uri(f"sim://c?speed=lockstep&seed=2&{query}")[1])
    v.host_packet(0x30, struct.pack("<fffH", 0.0, 0.0, 0.0, 0))  # release the thrust lock
    for _ in range(150):
        v.host_packet(0x30, struct.pack("<fffH", 0.0, 0.0, 0.0, 44000))
        v.advance(0.01)
    return v.truth().z_m


def test_more_thrust_per_command_climbs_higher():
    assert _climb("thrust_scale=1.1") > _climb("thrust_scale=1") + 0.05


def test_drag_scale_reaches_the_physics():
    nominal = SimVehicle(from_mapping({"speed": "lockstep"}))
    scaled = SimVehicle(from_mapping({"speed": "lockstep", "drag_scale": 2.0}))
    p0, p1 = nominal.physics.p, scaled.physics.p
    assert p1[pk.PARAM_KXY] == pytest.approx(2.0 * p0[pk.PARAM_KXY])
    assert p1[pk.PARAM_KZ] == pytest.approx(2.0 * p0[pk.PARAM_KZ])
    assert p1[pk.PARAM_KROT] == p0[pk.PARAM_KROT]


def test_noise_scale_reaches_every_sensor():
    v = SimVehicle(from_mapping({"speed": "lockstep", "noise_scale": 2.5}))
    nominal = SimVehicle(from_mapping({"speed": "lockstep"}))
    assert v.imu.acc_noise_g == pytest.approx(2.5 * nominal.imu.acc_noise_g)
    assert v.imu.gyro_noise_dps == pytest.approx(2.5 * nominal.imu.gyro_noise_dps)
    assert v._imu[il.IMU_ACC_STD] == pytest.approx(2.5 * nominal._imu[il.IMU_ACC_STD])
    assert v.battery._noise_v == pytest.approx(2.5 * nominal.battery._noise_v)
    assert v.imu.acc_bias_g == nominal.imu.acc_bias_g  # the biases are not noise


def _spread(samples: list[float]) -> float:
    m = sum(samples) / len(samples)
    return (sum((s - m) ** 2 for s in samples) / len(samples)) ** 0.5


@pytest.mark.parametrize("scale", [0.0, 3.0])
def test_noise_scale_scales_the_ranger_and_flow_noise(scale):
    def rangers(k: float) -> tuple[float, float, float]:
        rng = random.Random(5)
        z, mr, fl = ZRanger(noise_scale=k), MultiRanger(noise_scale=k), FlowSensor(noise_scale=k)
        down = [z.measure(0.0, 0.0, 1.0, LEVEL, None, rng, False) for _ in range(2000)]
        front = [mr.measure(0.0, 0.0, 1.0, LEVEL, 1.0, rng, False)[0] for _ in range(2000)]
        flow = [fl.measure((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0, LEVEL, 0.01, rng, False)[0]
                for _ in range(2000)]
        return _spread(down), _spread(front), _spread(flow)

    nominal, scaled = rangers(1.0), rangers(scale)
    for n, s in zip(nominal, scaled, strict=True):
        assert n > 0.5
        if scale == 0.0:
            assert s == 0.0
        else:
            assert s == pytest.approx(scale * n, rel=0.15)


def test_defaults_change_nothing():
    """Scales of exactly 1 give bit-identical flights to no scale keys at all."""

    def run(query: str) -> tuple:
        v = SimVehicle(parse_sim_uri(f"sim://d?speed=lockstep&seed=4&gust=0.3{query}")[1])
        v.host_packet(0x80, bytes([7, 0]) + struct.pack("<ff?f", 1.0, 0.0, True, 2.0))
        v.advance(3.0)
        t = v.truth()
        return (t.x_m, t.y_m, t.z_m, v.est.x, v.est.z, v.battery.vbat_v, tuple(v.ranges_mm))

    assert run("") == run("&thrust_scale=1&drag_scale=1&noise_scale=1")
    assert run("") != run("&noise_scale=2")
    assert Imu(random.Random(1)).acc_noise_g == Imu(random.Random(1), noise_scale=1.0).acc_noise_g
