"""Sensor models of the fake Crazyflie (docs/fake-crazyflie.md, the sensors), checked with
real numbers."""

from __future__ import annotations

import math
import random
import statistics

import pytest

from groundstation.sim.sensors import (
    FLOW_MOTION_VALID,
    GRAVITY_MPS2,
    MULTIRANGER_INVALID_MM,
    PM_BATTERY,
    PM_CRITICAL_V,
    PM_LOW_POWER,
    PM_LOW_VOLTAGE_V,
    PM_SHUTDOWN,
    ZRANGER_NO_TARGET_MM,
    Battery,
    FlowSensor,
    Imu,
    MultiRanger,
    Rotation,
    ZRanger,
    down_ray_hits_m,
    range_noise_std_m,
    raycast_m,
)

LEVEL: Rotation = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


def rot_pitch(pitch_rad: float) -> Rotation:
    """Body->world rotation for a right-handed pitch (positive = nose down)."""
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    return (c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)


def rot_roll(roll_rad: float) -> Rotation:
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    return (1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)


def rot_yaw(yaw_rad: float) -> Rotation:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return (c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)


def column(R: Rotation, i: int) -> tuple[float, float, float]:
    return R[i], R[3 + i], R[6 + i]


# --- noise curve and ray casting ----------------------------------------------------------


@pytest.mark.parametrize(
    ("distance_m", "std_m", "tol_m"),
    [
        (0.1, 0.0025, 0.0001),
        (1.5, 0.0026, 0.0001),
        (2.0, 0.0031, 0.0001),
        (2.5, 0.005, 1e-9),
        (3.0, 0.013, 0.0005),
        (3.5, 0.049, 0.001),
        (4.0, 0.2, 0.003),
    ],
)
def test_range_noise_std_follows_the_doc_table(distance_m: float, std_m: float, tol_m: float):
    assert range_noise_std_m(distance_m) == pytest.approx(std_m, abs=tol_m)


def test_range_noise_std_does_not_overflow_at_infinity():
    assert math.isfinite(range_noise_std_m(math.inf))


def test_raycast_front_ray_hits_the_wall_at_the_perch_geometry():
    # theta = 1 rad nose down, 5 cm from the wall, z = 1.5 m: 0.05 / cos(1) = 0.0925 m.
    R = rot_pitch(1.0)
    d = raycast_m(0.95, 0.0, 1.5, *column(R, 0), 1.0)
    assert d == pytest.approx(0.093, abs=0.001)


def test_raycast_up_ray_hits_the_wall_at_the_perch_geometry():
    R = rot_pitch(1.0)
    d = raycast_m(0.95, 0.0, 1.5, *column(R, 2), 1.0)
    assert d == pytest.approx(0.059, abs=0.001)


def test_raycast_down_ray_hits_the_floor_far_behind_at_the_perch():
    R = rot_pitch(1.0)
    dx, dy, dz = column(R, 2)
    d = raycast_m(0.95, 0.0, 1.5, -dx, -dy, -dz, 1.0)
    assert d == pytest.approx(1.5 / math.cos(1.0), abs=1e-9)  # 2.78 m


def test_raycast_returns_inf_when_nothing_is_hit():
    assert raycast_m(0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 2.0) == math.inf  # straight up
    assert raycast_m(0.0, 0.0, 1.0, 1.0, 0.0, 0.0, None) == math.inf  # no wall
    assert raycast_m(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 2.0) == math.inf  # away from the wall


def test_raycast_is_zero_from_inside_the_wall_or_below_the_floor():
    assert raycast_m(2.01, 0.0, 1.0, -1.0, 0.0, 0.0, 2.0) == 0.0
    assert raycast_m(0.0, 0.0, -0.01, 0.0, 0.0, 1.0, None) == 0.0


def test_raycast_takes_the_nearest_of_floor_and_wall():
    s = math.sqrt(0.5)
    # 45 deg down toward a wall 0.5 m ahead at 1 m height: the wall (0.707 m) is nearer.
    assert raycast_m(0.0, 0.0, 1.0, s, 0.0, -s, 0.5) == pytest.approx(0.5 / s)
    # Wall 2 m ahead: the floor (1.414 m) is nearer.
    assert raycast_m(0.0, 0.0, 1.0, s, 0.0, -s, 2.0) == pytest.approx(1.0 / s)


def test_down_ray_hits_report_nearest_and_wall_distances():
    R = rot_pitch(-math.radians(60.0))  # nose up: the down ray points toward +x
    nearest, wall = down_ray_hits_m(0.9, 0.0, 1.5, R, 1.0)
    assert wall == pytest.approx(0.1 / math.sin(math.radians(60.0)))
    assert nearest == pytest.approx(wall)
    nearest, wall = down_ray_hits_m(0.0, 0.0, 1.0, LEVEL, None)
    assert (nearest, wall) == (pytest.approx(1.0), math.inf)


# --- Multi-ranger --------------------------------------------------------------------------


def test_multiranger_front_reads_500mm_half_a_metre_from_the_wall():
    rng = random.Random(1)
    mr = MultiRanger()
    fronts = [mr.measure(0.0, 0.0, 1.0, LEVEL, 0.5, rng, False)[0] for _ in range(500)]
    assert all(480 <= f <= 520 for f in fronts)
    assert statistics.fmean(fronts) == pytest.approx(500.0, abs=1.0)


def test_multiranger_open_space_reads_the_invalid_code():
    rng = random.Random(2)
    _front, back, up, left, right = MultiRanger().measure(0.0, 0.0, 1.0, LEVEL, 0.5, rng, False)
    assert back == up == left == right == MULTIRANGER_INVALID_MM == 32767


def test_multiranger_dropout_makes_every_reading_invalid():
    rng = random.Random(3)
    assert MultiRanger().measure(0.0, 0.0, 1.0, LEVEL, 0.5, rng, True) == (32767,) * 5


def test_multiranger_closer_than_4cm_or_beyond_4m_is_invalid():
    rng = random.Random(4)
    mr = MultiRanger()
    assert mr.measure(0.48, 0.0, 1.0, LEVEL, 0.5, rng, False)[0] == 32767  # 2 cm
    assert mr.measure(0.0, 0.0, 1.0, LEVEL, 4.5, rng, False)[0] == 32767  # 4.5 m


@pytest.mark.parametrize(
    ("R", "slot"),
    [
        (LEVEL, 0),
        (rot_yaw(math.pi), 1),
        (rot_pitch(math.pi / 2), 2),
        (rot_yaw(-math.pi / 2), 3),
        (rot_yaw(math.pi / 2), 4),
    ],
    ids=["front", "back", "up", "left", "right"],
)
def test_multiranger_tuple_order_is_front_back_up_left_right(R: Rotation, slot: int):
    # Only the ray that points at the wall (0.5 m along +x) reads it; z is high enough
    # that the rays that turn downward see no floor within 4 m, except the pitched front.
    rng = random.Random(5)
    readings = MultiRanger().measure(0.0, 0.0, 1.0, R, 0.5, rng, False)
    assert readings[slot] == pytest.approx(500, abs=20)
    others = [r for i, r in enumerate(readings) if i != slot and r != 32767]
    assert all(r == pytest.approx(1000, abs=20) for r in others)  # pitched front sees floor


def test_multiranger_reads_the_wall_at_the_perch_pose():
    rng = random.Random(6)
    front, back, up, _left, _right = MultiRanger().measure(
        0.95, 0.0, 1.5, rot_pitch(1.0), 1.0, rng, False
    )
    assert front == pytest.approx(93, abs=8)  # 3 sigma of the 2.5 mm noise
    assert up == pytest.approx(59, abs=8)
    assert back == 32767


# --- Z-ranger ------------------------------------------------------------------------------


def test_zranger_reads_height_when_level():
    rng = random.Random(7)
    zs = [ZRanger().measure(0.0, 0.0, 1.0, LEVEL, None, rng, False) for _ in range(200)]
    assert all(990 <= z <= 1010 for z in zs)


def test_zranger_reads_the_nearest_floor_in_its_cone_when_tilted():
    """The firmware's cone model (mm_tof.c), which the EKF inverts without bias."""
    rng = random.Random(8)
    z = ZRanger().measure(0.0, 0.0, 1.0, rot_roll(math.radians(30.0)), None, rng, False)
    assert z == pytest.approx(1000.0 / math.cos(math.radians(30.0 - 7.5)), abs=10)
    perched = ZRanger().measure(0.0, 0.0, 1.5, rot_pitch(1.0), 1.06, rng, False)
    assert perched == pytest.approx(1500.0 / math.cos(1.0 - math.radians(7.5)), abs=15)


def test_zranger_sees_the_wall_when_it_is_nearer_than_the_floor():
    rng = random.Random(9)
    z = ZRanger().measure(0.9, 0.0, 1.5, rot_pitch(-math.radians(60.0)), 1.0, rng, False)
    assert z == pytest.approx(1000.0 * 0.1 / math.sin(math.radians(60.0)), abs=8)  # 115 mm


def test_zranger_no_return_beyond_4m_gives_8190():
    rng = random.Random(10)
    assert ZRanger().measure(0.0, 0.0, 4.5, LEVEL, None, rng, False) == 8190
    assert ZRanger().measure(0.0, 0.0, 1.0, rot_roll(math.pi), None, rng, False) == 8190


def test_zranger_dropout_gives_8190():
    rng = random.Random(11)
    assert ZRanger().measure(0.0, 0.0, 1.0, LEVEL, None, rng, True) == ZRANGER_NO_TARGET_MM


def test_zranger_never_reads_below_zero():
    rng = random.Random(12)
    zs = [ZRanger().measure(0.0, 0.0, 0.001, LEVEL, None, rng, False) for _ in range(500)]
    assert min(zs) == 0
    assert all(z >= 0 for z in zs)


# --- flow ---------------------------------------------------------------------------------


def test_flow_gain_is_4_88_counts_per_frame_at_1mps_and_1m():
    rng = random.Random(13)
    fs = FlowSensor()
    frames = [
        fs.measure((1.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0, LEVEL, 0.01, rng, False)
        for _ in range(4000)
    ]
    # accpx = +4.88 -> deltaY = -accpx; deltaX = -accpy ~ 0.
    assert statistics.fmean(-f[1] for f in frames) == pytest.approx(4.88, abs=0.1)
    assert statistics.fmean(f[0] for f in frames) == pytest.approx(0.0, abs=0.1)
    assert statistics.pstdev(f[1] for f in frames) == pytest.approx(2.0, abs=0.15)


def test_flow_reports_slow_motion_below_half_a_count_per_frame():
    """Sub-count motion carries over between frames (like a mouse sensor): 5 cm/s at 1.5 m
    is 0.16 counts a frame, which per-frame rounding reported as no motion at all."""
    rng = random.Random(21)
    fs = FlowSensor(noise_scale=0.0)
    frames = [
        fs.measure((0.05, 0.0, 0.0), (0.0, 0.0, 0.0), 1.5, LEVEL, 0.01, rng, False)
        for _ in range(1000)
    ]
    per_frame = 0.01 * 35.0 / (0.71674 * 0.1) * 0.05 / 1.5
    total = sum(-f[1] for f in frames)
    assert abs(total - 1000 * per_frame) <= 1.0  # nothing lost but the last fraction
    assert set(-f[1] for f in frames) == {0, 1}


def test_flow_body_y_velocity_shows_up_in_delta_x():
    rng = random.Random(14)
    fs = FlowSensor()
    frames = [
        fs.measure((0.0, 0.5, 0.0), (0.0, 0.0, 0.0), 0.5, LEVEL, 0.01, rng, False)
        for _ in range(4000)
    ]
    assert statistics.fmean(-f[0] for f in frames) == pytest.approx(4.88, abs=0.1)


def test_flow_sees_rotation_even_when_not_moving():
    # predNX = gain*(v/h - w_y): a pure pitch rate of 1 rad/s gives accpx = -4.88 counts.
    rng = random.Random(15)
    fs = FlowSensor()
    frames = [
        fs.measure((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 1.0, LEVEL, 0.01, rng, False)
        for _ in range(4000)
    ]
    assert statistics.fmean(-f[1] for f in frames) == pytest.approx(-4.88, abs=0.1)


def test_flow_valid_frame_has_motion_0xb0_and_squal_about_100():
    rng = random.Random(16)
    _dx, _dy, squal, motion = FlowSensor().measure(
        (0.2, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0, LEVEL, 0.01, rng, False
    )
    assert motion == FLOW_MOTION_VALID == 0xB0
    assert 85 <= squal <= 115


def test_flow_is_invalid_at_50_degrees_tilt():
    rng = random.Random(17)
    frame = FlowSensor().measure(
        (0.5, 0.0, 0.0), (0.0, 0.0, 0.0), 1.5, rot_pitch(math.radians(50.0)), 0.01, rng, False
    )
    assert frame == (0, 0, 0, 0)


def test_flow_is_valid_at_40_degrees_tilt():
    rng = random.Random(18)
    frame = FlowSensor().measure(
        (0.5, 0.0, 0.0), (0.0, 0.0, 0.0), 1.5, rot_pitch(math.radians(40.0)), 0.01, rng, False
    )
    assert frame[3] == 0xB0


def test_flow_is_invalid_when_the_wall_fills_the_view():
    rng = random.Random(19)
    frame = FlowSensor().measure(
        (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.05, LEVEL, 0.01, rng, False, wall_hit_m=0.05
    )
    assert frame == (0, 0, 0, 0)


def test_flow_on_the_floor_is_valid_with_near_zero_deltas_and_low_squal():
    rng = random.Random(20)
    fs = FlowSensor()
    frames = [
        fs.measure((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.01, LEVEL, 0.01, rng, False)
        for _ in range(1000)
    ]
    assert all(f[3] == 0xB0 for f in frames)
    assert all(abs(f[0]) <= 1 and abs(f[1]) <= 1 for f in frames)
    assert sum(f[0] != 0 or f[1] != 0 for f in frames) < 150
    assert max(f[2] for f in frames) < 50


def test_flow_dropout_is_invalid():
    rng = random.Random(21)
    frame = FlowSensor().measure((0.5, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0, LEVEL, 0.01, rng, True)
    assert frame == (0, 0, 0, 0)


def test_flow_deltas_clamp_to_int16():
    rng = random.Random(22)
    dx, dy, _, _ = FlowSensor().measure(
        (1e4, -1e4, 0.0), (0.0, 0.0, 0.0), 0.1, LEVEL, 0.01, rng, False
    )
    assert (dx, dy) == (32767, -32768)


# --- IMU ----------------------------------------------------------------------------------


def test_imu_bias_is_constant_per_instance_and_drawn_from_the_constructor_rng():
    imu_a = Imu(random.Random(26))
    imu_b = Imu(random.Random(26))
    assert imu_a.acc_bias_g == imu_b.acc_bias_g
    assert imu_a.gyro_bias_dps == imu_b.gyro_bias_dps
    assert imu_a.acc_bias_g != Imu(random.Random(27)).acc_bias_g
    assert all(abs(b) < 0.01 for b in imu_a.acc_bias_g)


# --- battery ------------------------------------------------------------------------------


def test_battery_sags_0_4_to_0_5_v_at_hover_for_33_g():
    bat = Battery(random.Random(30))
    hover_n = 0.033 * GRAVITY_MPS2
    sags = []
    for _ in range(1000):
        bat.step(hover_n, 0.001)
        sags.append(bat.ocv_v - bat.vbat_v)
    assert 0.4 <= statistics.fmean(sags) <= 0.5
    assert statistics.fmean(sags) == pytest.approx(0.18 * (0.24 + 7.4 * hover_n), abs=0.002)


@pytest.mark.parametrize(
    ("soc", "ocv_v"),
    [(1.0, 4.2), (0.95, 4.15), (0.9, 4.10), (0.5, 3.92), (0.15, 3.805), (0.0, 3.0)],
)
def test_battery_ocv_is_piecewise_linear_over_the_firmware_table(soc: float, ocv_v: float):
    assert Battery(random.Random(31), soc=soc).ocv_v == pytest.approx(ocv_v, abs=1e-9)


def test_battery_idle_current_when_motors_stop():
    bat = Battery(random.Random(32), noise_v=0.0)
    bat.step(0.0, 0.001)
    assert bat.ocv_v - bat.vbat_v == pytest.approx(0.18 * 0.05)


def test_battery_drains_soc_with_the_thrust_current():
    bat = Battery(random.Random(33))
    hover_n = 0.033 * GRAVITY_MPS2
    for _ in range(60_000):
        bat.step(hover_n, 0.001)
    current_a = 0.24 + 7.4 * hover_n
    assert bat.soc == pytest.approx(1.0 - current_a * 60.0 / (3600 * 0.25), abs=1e-6)


@pytest.mark.parametrize(
    ("voltage_v", "level"),
    [
        (2.9, 0),
        (2.999, 0),
        (3.001, 10),
        (3.5, 10),
        (3.779, 10),
        (3.80, 20),
        (3.931, 60),
        (4.05, 90),
        (4.2, 90),
    ],
)
def test_battery_level_uses_the_firmware_table_on_the_loaded_voltage(voltage_v: float, level: int):
    bat = Battery(random.Random(34), noise_v=0.0)
    # Idle draw 0.05 A through 0.18 ohm; extra sag puts the loaded voltage where we want.
    bat.step(0.0, 0.0, extra_sag_v=bat.ocv_v - 0.009 - voltage_v)
    assert bat.vbat_v == pytest.approx(voltage_v)
    assert bat.level_percent() == level


def test_pm_state_goes_low_power_after_5s_below_low_and_recovers():
    bat = Battery(random.Random(35), noise_v=0.0)
    t = 0.0
    states = []
    while t < 7.0:
        bat.step(0.3, 0.01, extra_sag_v=0.65)  # 4.2 - 0.44 - 0.65 = 3.11 V: low, not critical
        states.append((t, bat.pm_state(PM_LOW_VOLTAGE_V, PM_CRITICAL_V, t)))
        t += 0.01
    assert bat.vbat_v < PM_LOW_VOLTAGE_V and bat.vbat_v > PM_CRITICAL_V
    assert all(s == PM_BATTERY for ts, s in states if ts < 4.99)
    assert states[-1][1] == PM_LOW_POWER
    bat.step(0.0, 0.01)
    assert bat.pm_state(PM_LOW_VOLTAGE_V, PM_CRITICAL_V, t) == PM_BATTERY


def test_pm_state_shuts_down_after_5s_below_critical_and_stays_down():
    bat = Battery(random.Random(36), noise_v=0.0)
    t = 0.0
    while t < 5.2:
        bat.step(0.3, 0.01, extra_sag_v=1.5)
        state = bat.pm_state(PM_LOW_VOLTAGE_V, PM_CRITICAL_V, t)
        t += 0.01
    assert bat.vbat_v < PM_CRITICAL_V
    assert state == PM_SHUTDOWN
    bat.step(0.0, 0.01)
    assert bat.pm_state(PM_LOW_VOLTAGE_V, PM_CRITICAL_V, t) == PM_SHUTDOWN


def test_battery_noise_is_deterministic_per_seed():
    def run(seed: int) -> list[float]:
        bat = Battery(random.Random(seed))
        out = []
        for _ in range(5):
            bat.step(0.3, 0.001)
            out.append(bat.vbat_v)
        return out

    assert run(37) == run(37)
    assert statistics.pstdev(run(37)) > 0.0
