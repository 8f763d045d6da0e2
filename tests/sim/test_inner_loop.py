"""The compiled inner loop: the IMU it samples, the motors it drives, the rate it runs at."""

from __future__ import annotations

import statistics

import pytest

from groundstation.sim import inner_loop as il
from groundstation.sim.config import parse_sim_uri
from groundstation.sim.vehicle import SimVehicle


def _vehicle(query: str = "") -> SimVehicle:
    return SimVehicle(parse_sim_uri(f"sim://il?speed=lockstep&seed=6{query}")[1])


def test_imu_at_rest_reads_one_g_plus_its_bias_with_the_configured_noise():
    v = _vehicle()
    acc_z, gyro_x = [], []
    for _ in range(2000):
        v.advance(0.002, sync=False)
        acc_z.append(v.acc_g[2])
        gyro_x.append(v.gyro_dps[0])
    assert statistics.fmean(acc_z) == pytest.approx(1.0 + v.imu.acc_bias_g[2], abs=0.001)
    assert statistics.stdev(acc_z) == pytest.approx(v.imu.acc_noise_g, rel=0.1)
    assert statistics.fmean(gyro_x) == pytest.approx(v.imu.gyro_bias_dps[0], abs=0.01)
    assert statistics.stdev(gyro_x) == pytest.approx(v.imu.gyro_noise_dps, rel=0.1)


def _imu_sample(s_setup) -> tuple[list[float], list[float]]:
    """One compiled IMU sample for a crafted physics state, with zero noise."""
    v = _vehicle()
    s = v.physics.s.copy()
    s_setup(s)
    imu = v._imu.copy()
    imu[il.IMU_ACC_STD] = imu[il.IMU_GYRO_STD] = 0.0
    imu[il.IMU_ACC_BIAS : il.IMU_ACC_BIAS + 6] = 0.0
    mot = v._mot.copy()
    mot[il.MOT_ALLOWED] = 0.0
    ctl = v.controller.ctl.copy()
    il.run_ticks(
        1, 2, s, v.physics.p, v.physics.contacts, v.physics.anchors.copy(), 0.0, 0.0, 0.0,
        ctl, v.controller.gains, v._sp, v._att, imu, v._noise, v._noise_at.copy(), mot,
    )
    return imu[il.IMU_ACC : il.IMU_ACC + 3].tolist(), imu[il.IMU_GYRO : il.IMU_GYRO + 3].tolist()


def test_imu_in_free_fall_reads_zero():
    def airborne_still(s):
        s[2] = 2.0
        s[17:20] = 0.0

    acc, _ = _imu_sample(airborne_still)
    assert acc == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)


def test_imu_gyro_reports_deg_per_s():
    def spinning(s):
        s[10], s[11], s[12] = 1.0, 0.0, -0.5

    _, gyro = _imu_sample(spinning)
    assert gyro == pytest.approx([57.2958, 0.0, -28.6479], abs=1e-3)


def test_imu_is_sampled_at_500_hz_and_averaged_for_the_estimator():
    v = _vehicle()
    v.advance(0.009, sync=False)
    assert v._imu[il.IMU_N] == 4  # ticks 2, 4, 6, 8
    v.advance(0.001, sync=False)  # tick 10: the 100 Hz loop consumed the sums first
    assert v._imu[il.IMU_N] == 1


def test_mixer_caps_the_highest_motor_and_keeps_the_torque():
    v = _vehicle()
    ctl, mot = v.controller.ctl, v._mot
    ctl[il.CTL_OUT_THRUST] = 60000.0
    ctl[il.CTL_OUT_PITCH] = 20000.0  # legacy pitch: front motors up
    il._motors(ctl, mot)
    cmd = mot[il.MOT_CMD : il.MOT_CMD + 4].tolist()
    assert max(cmd) == 65535.0
    assert cmd[0] - cmd[1] == pytest.approx(20000.0)  # M1 front vs M2 back: torque kept
    assert cmd[0] == cmd[3] and cmd[1] == cmd[2]


def test_thrust_map_is_the_compensated_linear_one_with_the_minimum_cut():
    v = _vehicle()
    ctl, mot = v.controller.ctl, v._mot
    ctl[il.CTL_OUT_THRUST] = 32767.5
    il._motors(ctl, mot)
    assert mot[il.MOT_FORCE] == pytest.approx(0.06, rel=1e-6)  # half of 0.12 N
    ctl[il.CTL_OUT_THRUST] = 5000.0  # 0.0092 N < THRUST_MIN 0.0128 N
    il._motors(ctl, mot)
    assert mot[il.MOT_FORCE] == 0.0


def test_locked_motors_stay_off_whatever_the_controller_asks():
    v = _vehicle()
    v.host_packet(0x9D, b"\x03")  # emergency stop
    v.controller.ctl[il.CTL_OUT_THRUST] = 50000.0
    v.advance(0.05, sync=False)
    assert v.motor_cmd == [0, 0, 0, 0] and v._force_req == (0.0, 0.0, 0.0, 0.0)


def test_firmware_100hz_is_the_flow_battery_and_estimator_steps_in_one_call():
    """The merged 100 Hz kernel leaves every array and returns what the two kernels it
    replaces do, bit for bit, for a vehicle that has flown a while (flow valid, noise drawn)."""
    from groundstation.sim import estimator_kernel as ek
    from groundstation.sim import sensors_kernel as sk

    v = _vehicle()
    v.place(0.0, 0.0, 0.4, motor_thrust_n=0.075)
    v.advance(0.205, sync=False)  # IMU sums pending, not at a 100 Hz tick
    ph, bat, st = v.physics, v.battery, v._rng_sensors
    st.ensure(sk.DRAWS_100HZ)
    arrays = (ph.s, ph.p, v.flow_sensor.f, bat.b, st.z, st.at, v.estimator.e, v._imu, v._att)
    a = [x.copy() for x in arrays]
    b = [x.copy() for x in arrays]
    flow = sk.sensors_100hz(a[0], a[1], a[2], a[3], a[4], a[5], False, 0.0)
    outlier = ek.step_100hz(a[6], a[7], flow[0], flow[1], flow[3], a[8])
    merged = il.firmware_100hz(b[0], b[1], b[2], b[3], b[4], b[5], False, 0.0, b[6], b[7], b[8])
    assert merged == (*flow, outlier)
    assert flow[3] != 0  # a valid frame: the flow update ran
    for x, y in zip(a, b, strict=True):
        assert x.tobytes() == y.tobytes()
    assert a[6].tobytes() != v.estimator.e.tobytes()  # the step did change the estimate
