"""The onboard estimator, fed only by the simulated sensors, against a kinematic truth."""

from __future__ import annotations

import math
import random
import statistics
from collections.abc import Callable
from dataclasses import dataclass, fields

import pytest

from groundstation.sim.estimator import EstimatorOutput, OnboardEstimator
from groundstation.sim.sensors import (
    FLOW_MOTION_VALID,
    GRAVITY_MPS2,
    FlowSensor,
    Imu,
    Rotation,
    ZRanger,
    down_ray_hits_m,
)

G = GRAVITY_MPS2


@dataclass
class Truth:
    """Kinematic truth in the x-z plane: velocity, acceleration and pitch (nose down +)."""

    vx_mps: float
    ax_mps2: float
    vz_mps: float
    az_mps2: float
    pitch_rad: float


TruthFn = Callable[[float], Truth]


def rot_pitch(pitch_rad: float) -> Rotation:
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    return (c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)


def blend(t: float, t0: float, t1: float, v0: float, v1: float) -> tuple[float, float]:
    """Cosine blend from v0 to v1 over [t0, t1]: (value, rate), smooth at both ends."""
    if t <= t0:
        return v0, 0.0
    if t >= t1:
        return v1, 0.0
    u = (t - t0) / (t1 - t0)
    return (
        v0 + (v1 - v0) * (0.5 - 0.5 * math.cos(math.pi * u)),
        (v1 - v0) * 0.5 * math.pi / (t1 - t0) * math.sin(math.pi * u),
    )


def quad_pitch(ax_mps2: float, az_mps2: float) -> float:
    """The pitch a quadrotor needs so that its thrust gives this acceleration."""
    return math.atan2(ax_mps2, G + az_mps2)


@dataclass
class Run:
    t_s: list[float]
    x_err_m: list[float]
    vx_err_mps: list[float]
    z_err_m: list[float]
    out: list[EstimatorOutput]
    flow_frames_used: int
    est: OnboardEstimator


def imu_sample(imu: Imu, sf_body: tuple, omega_body: tuple, rng: random.Random) -> tuple:
    """The IMU model of the compiled inner loop (inner_loop.run_ticks), for this kinematic
    harness: specific force / g and body rate in deg/s, plus the instance's bias and noise."""
    acc = tuple(
        f / G + b + rng.gauss(0.0, imu.acc_noise_g)
        for f, b in zip(sf_body, imu.acc_bias_g, strict=True)
    )
    gyro = tuple(
        math.degrees(w) + b + rng.gauss(0.0, imu.gyro_noise_dps)
        for w, b in zip(omega_body, imu.gyro_bias_dps, strict=True)
    )
    return acc, gyro


def simulate(
    seed: int, duration_s: float, truth: TruthFn, x0_m: float = 0.0, z0_m: float = 0.01
) -> Run:
    """The vehicle's sensor loop in miniature: IMU at 1 kHz (mean of 10 per predict),
    predict and flow at 100 Hz, ToF at 40 Hz; the estimator only ever sees sensors."""
    rng = random.Random(seed)
    imu = Imu(rng)
    flow = FlowSensor()
    zranger = ZRanger()
    est = OnboardEstimator()
    est.reset(x0_m, 0.0, z0_m)
    x, z = x0_m, z0_m
    run = Run([], [], [], [], [], 0, est)
    eps = 1e-4
    for k in range(round(duration_s * 100)):
        acc_sum = [0.0, 0.0, 0.0]
        gyro_sum = [0.0, 0.0, 0.0]
        for j in range(10):
            ms = k * 10 + j
            t = ms * 0.001
            tr = truth(t)
            R = rot_pitch(tr.pitch_rad)
            pitch_rate = (truth(t + eps).pitch_rad - truth(t - eps).pitch_rad) / (2 * eps)
            fx, fz = tr.ax_mps2, G + tr.az_mps2  # specific force in the world frame
            acc, gyro = imu_sample(
                imu, (R[0] * fx + R[6] * fz, 0.0, R[2] * fx + R[8] * fz), (0.0, pitch_rate, 0.0),
                rng,
            )
            for i in range(3):
                acc_sum[i] += acc[i]
                gyro_sum[i] += gyro[i]
            nxt = truth(t + 0.001)
            x += 0.5 * (tr.vx_mps + nxt.vx_mps) * 0.001
            z += 0.5 * (tr.vz_mps + nxt.vz_mps) * 0.001
            if ms % 25 == 24:
                t_end = t + 0.001
                zr = zranger.measure(x, 0.0, z, rot_pitch(truth(t_end).pitch_rad), None, rng, False)
                est.update_tof(zr)
        gyro_mean = (gyro_sum[0] / 10, gyro_sum[1] / 10, gyro_sum[2] / 10)
        est.predict(gyro_mean, (acc_sum[0] / 10, acc_sum[1] / 10, acc_sum[2] / 10), 0.01)
        t = (k + 1) * 0.01
        tr = truth(t)
        R = rot_pitch(tr.pitch_rad)
        pitch_rate = (truth(t + eps).pitch_rad - truth(t - eps).pitch_rad) / (2 * eps)
        v_body = (R[0] * tr.vx_mps + R[6] * tr.vz_mps, 0.0, R[2] * tr.vx_mps + R[8] * tr.vz_mps)
        height_m, wall_m = down_ray_hits_m(x, 0.0, z, R, None)
        dx, dy, _squal, motion = flow.measure(
            v_body, (0.0, pitch_rate, 0.0), height_m, R, 0.01, rng, False, wall_m
        )
        if motion == FLOW_MOTION_VALID and est.update_flow(dx, dy, 0.01, gyro_mean):
            run.flow_frames_used += 1
        o = est.output()
        run.t_s.append(t)
        run.x_err_m.append(o.x - x)
        run.vx_err_mps.append(o.vx - tr.vx_mps)
        run.z_err_m.append(o.z - z)
        run.out.append(o)
    return run


def at_rest(_t: float) -> Truth:
    return Truth(0.0, 0.0, 0.0, 0.0, 0.0)


def take_off_then_cruise(t: float) -> Truth:
    """2 s on the floor, climb to 1.0 m, hover, then 0.5 m/s along x from t = 6 s (1 s
    ramp, tilting like a quadrotor) and constant velocity from t = 7 s."""
    vz, az = blend(t, 2.0, 2.5, 0.0, 0.5)
    if t > 2.5:
        vz, az = blend(t, 3.5, 4.0, 0.5, 0.0)
    vx, ax = blend(t, 6.0, 7.0, 0.0, 0.5)
    return Truth(vx, ax, vz, az, quad_pitch(ax, az))


# --- resting on the floor -------------------------------------------------------------------


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_resting_on_the_floor_the_estimate_stays_put_for_10_s(seed: int):
    run = simulate(seed, 10.0, at_rest, z0_m=0.01)
    o = run.out[-1]
    assert abs(run.x_err_m[-1]) < 0.005
    assert abs(o.y) < 0.005
    assert abs(run.z_err_m[-1]) < 0.005
    assert abs(o.vx) < 0.01 and abs(o.vy) < 0.01
    assert abs(o.vz) < 0.05  # the ToF's 2.5 mm noise at 40 Hz makes vz the noisiest
    assert max(abs(e) for e in run.x_err_m) < 0.005
    assert abs(o.roll) < 0.01 and abs(o.pitch) < 0.01


def test_resting_with_ideal_inputs_does_not_drift_at_all():
    est = OnboardEstimator()
    est.reset(0.3, -0.2, 0.01, 0.5)
    for k in range(1000):
        est.predict((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.01)
        est.update_flow(0, 0, 0.01, (0.0, 0.0, 0.0))
        if k % 4 == 0:
            est.update_tof(10)
    o = est.output()
    assert (o.x, o.y, o.z) == pytest.approx((0.3, -0.2, 0.01), abs=1e-6)
    assert o.yaw == pytest.approx(0.5, abs=1e-9)
    assert (o.ax, o.ay, o.az) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_resting_variances_settle_as_cflib_reset_estimator_requires():
    """cflib's reset_estimator logs the variances every 0.5 s and waits until, over the
    last 10 samples, max - min < 0.001 for var_px, var_py and var_pz."""
    run = simulate(4, 10.0, at_rest, z0_m=0.01)
    samples = [(o.var_px, o.var_py, o.var_pz) for o in run.out[49::50]]  # every 0.5 s
    settled_at = None
    for i in range(9, len(samples)):
        window = samples[i - 9 : i + 1]
        if all(max(w[a] for w in window) - min(w[a] for w in window) < 0.001 for a in range(3)):
            settled_at = (i + 1) * 0.5
            break
    assert settled_at is not None and settled_at <= 5.5
    last = run.out[-1]
    assert last.var_pz < 0.01
    assert 0.0 < last.var_px < 100.0 and 0.0 < last.var_py < 100.0
    # Velocity-only measurements: x/y variance does grow, just slowly.
    assert run.out[-1].var_px > run.out[100].var_px


def test_xy_variance_stays_below_100_without_any_flow():
    est = OnboardEstimator()
    est.reset()
    prev = 0.0
    for _ in range(30_000):  # 300 s of prediction only
        est.predict((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.01)
        var_px = est.output().var_px
        assert var_px >= prev - 1e-12
        prev = var_px
    assert 50.0 < prev < 100.0


# --- flight -------------------------------------------------------------------------------


def test_constant_velocity_flight_at_0_5_mps_and_1_m_tracks_vx_and_x():
    """5 s after the start of the motion at 0.5 m/s and 1 m height.

    The flow noise (2 counts, 4.1 mm of displacement per frame at 1 m) sets the floor:
    summed over 500 frames it is ~9 cm of random walk, which the IMU halves. So x is
    checked over several seeds: each within 15 cm, RMS within 8 cm, no common bias;
    vx (mean error over the last second) within 0.05 m/s in every run.
    """
    x_errors = []
    for seed in range(10, 18):
        run = simulate(seed, 11.0, take_off_then_cruise)
        vx_err = statistics.fmean(abs(e) for e in run.vx_err_mps[-100:])
        assert vx_err < 0.05, (seed, vx_err)
        assert abs(run.x_err_m[-1]) < 0.15, (seed, run.x_err_m[-1])
        assert abs(run.z_err_m[-1]) < 0.02
        x_errors.append(run.x_err_m[-1])
    assert math.sqrt(statistics.fmean(e * e for e in x_errors)) < 0.08
    assert abs(statistics.fmean(x_errors)) < 0.05


def test_level_flight_with_flow_corrects_a_velocity_error():
    """Reset in flight at 0.5 m/s: the estimator starts believing it is at rest."""
    run = simulate(20, 5.0, lambda t: Truth(0.5, 0.0, 0.0, 0.0, 0.0), z0_m=1.0)
    assert run.flow_frames_used == 500
    assert statistics.fmean(abs(e) for e in run.vx_err_mps[-100:]) < 0.05


def test_at_60_deg_tilt_flow_is_lost_and_the_velocity_error_is_not_corrected():
    """Same reset in flight, but pitched 60 deg (held there, e.g. pressed on a wall, so
    the accelerometer reads 1 g): the flow sensor reports invalid frames, the estimator
    receives no flow at all and just keeps predicting, so the velocity error stays and
    x drifts away from the truth at 0.5 m/s."""
    pitched = math.radians(60.0)
    run = simulate(21, 5.0, lambda t: Truth(0.5, 0.0, 0.0, 0.0, pitched), z0_m=1.0)
    assert run.flow_frames_used == 0
    assert run.out[-1].pitch == pytest.approx(pitched, abs=0.02)
    assert all(abs(o.vx) < 0.05 for o in run.out)  # the dead-reckoned velocity: ~0
    assert run.x_err_m[-1] == pytest.approx(-2.5, abs=0.1)
    assert run.out[-1].var_px > 5 * simulate(21, 5.0, at_rest, z0_m=1.0).out[-1].var_px


# --- measurement updates --------------------------------------------------------------------


def _settled_at(
    pitch_rad: float, z_m: float, flow_tilt_gain_per_s: float = 0.3
) -> OnboardEstimator:
    est = OnboardEstimator(flow_tilt_gain_per_s=flow_tilt_gain_per_s)
    est.reset(0.0, 0.0, z_m)
    acc = (-math.sin(pitch_rad), 0.0, math.cos(pitch_rad))  # at rest, pitched
    for _ in range(10):
        est.predict((0.0, 0.0, 0.0), acc, 0.01)
    return est


def test_tof_updates_z_through_the_cone_model():
    tilt = math.radians(30.0)
    est = _settled_at(tilt, 0.5)
    reading = round(1000.0 * 1.2 / math.cos(tilt - math.radians(7.5)))
    for _ in range(40):
        assert est.update_tof(reading)
    assert est.output().z == pytest.approx(1.2, abs=0.005)
    assert est.output().var_pz < 0.01


def test_tof_ignores_readings_at_or_above_5000_mm():
    est = _settled_at(0.0, 0.5)
    before = est.output()
    assert not est.update_tof(5000)
    assert not est.update_tof(8190)
    assert est.output() == before


def test_tof_is_skipped_when_r22_is_at_most_0_1():
    est = _settled_at(math.radians(85.0), 0.5)
    assert est.rotation()[8] < 0.1
    assert not est.update_tof(800)
    assert est.output().z == 0.5


def test_flow_update_inverts_the_firmware_model():
    """accpx = 4.88 counts per frame at 1 m height means 1 m/s forward (body = world).

    A velocity that appears without any acceleration is not self-consistent, so the
    velocity-aided tilt correction (which would read it as a tilt error) is off here.
    """
    est = _settled_at(0.0, 1.0, flow_tilt_gain_per_s=0.0)
    for _ in range(500):  # 5 s of the 100 Hz loop; the accelerometer says "no change"
        est.predict((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.01)
        est.update_flow(0, -5, 0.01, (0.0, 0.0, 0.0))  # deltaY = -accpx
        est.update_tof(1000)
    assert est.output().vx == pytest.approx(5 / 4.8836, abs=0.02)
    assert est.output().vy == pytest.approx(0.0, abs=1e-6)


def test_flow_update_rotates_body_velocity_by_the_estimated_yaw():
    est = OnboardEstimator(flow_tilt_gain_per_s=0.0)
    est.reset(0.0, 0.0, 1.0, yaw_rad=math.pi / 2)  # body x points to world +y
    for _ in range(500):
        est.predict((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.01)
        est.update_flow(0, -5, 0.01, (0.0, 0.0, 0.0))
        est.update_tof(1000)
    assert est.output().vy == pytest.approx(5 / 4.8836, abs=0.02)
    assert est.output().vx == pytest.approx(0.0, abs=1e-6)


def test_flow_update_removes_the_rotation_part_using_the_gyro():
    """A pure pitch rate makes flow counts without any motion: the gyro cancels them."""
    est = _settled_at(0.0, 1.0, flow_tilt_gain_per_s=0.0)
    w_y = 1.0
    for _ in range(500):
        est.predict((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.01)
        est.update_flow(0, 5, 0.01, (0.0, math.degrees(w_y), 0.0))  # accpx = -4.88*w_y
        est.update_tof(1000)
    # 5 counts is the integer nearest to 4.88: only that rounding is left over.
    assert est.output().vx == pytest.approx(1.0 - 5 / 4.8836, abs=0.005)


def test_flow_update_drops_outliers_of_100_counts():
    est = _settled_at(0.0, 1.0)
    before = est.output()
    assert not est.update_flow(0, 100, 0.01, (0.0, 0.0, 0.0))
    assert not est.update_flow(-100, 0, 0.01, (0.0, 0.0, 0.0))
    assert est.output() == before
    assert est.update_flow(0, 99, 0.01, (0.0, 0.0, 0.0))


# --- attitude -----------------------------------------------------------------------------


def test_attitude_integrates_the_gyro_right_handed():
    est = _settled_at(0.0, 1.0)
    for _ in range(100):  # 1 s at 10 deg/s about +y, |acc| far from 1 g: gyro only
        est.predict((0.0, 10.0, 0.0), (0.0, 0.0, 1.5), 0.01)
    roll, pitch, yaw = est.attitude_rad()
    assert pitch == pytest.approx(math.radians(10.0), abs=1e-6)  # positive = nose down
    assert est.rotation()[6] == pytest.approx(-math.sin(math.radians(10.0)), abs=1e-6)
    assert roll == pytest.approx(0.0, abs=1e-9) and yaw == pytest.approx(0.0, abs=1e-9)


def test_yaw_has_no_absolute_reference_and_integrates_the_gyro():
    est = _settled_at(0.0, 1.0)
    for _ in range(200):  # still, |acc| = 1 g: the tilt correction runs, yaw is untouched
        est.predict((0.0, 0.0, 5.0), (0.0, 0.0, 1.0), 0.01)
    assert est.attitude_rad()[2] == pytest.approx(math.radians(10.0), abs=1e-6)
    for _ in range(200):
        est.predict((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.01)
    assert est.attitude_rad()[2] == pytest.approx(math.radians(10.0), abs=1e-6)


def test_first_sample_after_reset_aligns_roll_and_pitch_to_gravity():
    est = OnboardEstimator()
    est.reset(0.0, 0.0, 0.0, yaw_rad=1.0)
    roll, pitch = math.radians(4.0), math.radians(-3.0)
    acc = (-math.sin(pitch), math.sin(roll) * math.cos(pitch), math.cos(roll) * math.cos(pitch))
    est.predict((0.0, 0.0, 0.0), acc, 0.01)
    assert est.attitude_rad() == pytest.approx((roll, pitch, 1.0), abs=1e-9)


def test_tilt_correction_is_skipped_when_acc_is_not_near_1_g():
    est = _settled_at(0.0, 1.0)
    tilted = (-math.sin(0.1) * 1.3, 0.0, math.cos(0.1) * 1.3)  # 1.3 g, 0.1 rad off
    for _ in range(300):
        est.predict((0.0, 0.0, 0.0), tilted, 0.01)
    assert est.attitude_rad()[1] == pytest.approx(0.0, abs=1e-9)


def test_tilt_correction_pulls_toward_gravity_when_acc_is_1_g():
    est = _settled_at(0.0, 1.0)
    tilt = math.radians(3.0)
    acc = (-math.sin(tilt), 0.0, math.cos(tilt))
    pitches = []
    for _ in range(600):  # 6 s, flow says "not moving" so the fade does not engage
        est.predict((0.0, 0.0, 0.0), acc, 0.01)
        est.update_flow(0, 0, 0.01, (0.0, 0.0, 0.0))
        pitches.append(est.attitude_rad()[1])
    assert 0.0 < pitches[10] < pitches[100] < tilt  # gradual: a weak correction
    assert pitches[-1] == pytest.approx(tilt, abs=math.radians(0.5))


def test_a_still_drone_far_from_its_estimate_is_realigned():
    """After a crash (or a teleport by the simulator) the estimate can be wildly off;
    1 s of stillness at 1 g with > 20 deg disagreement re-aligns it."""
    est = _settled_at(0.0, 0.02)
    est.set_attitude(1.9, 0.9, 0.3)
    for _ in range(150):
        est.predict((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.01)
    roll, pitch, _yaw = est.attitude_rad()
    assert abs(roll) < 0.01 and abs(pitch) < 0.01


def test_gyro_bias_is_calibrated_while_still_after_boot():
    rng = random.Random(40)
    imu = Imu(rng)
    est = OnboardEstimator()
    est.reset()
    for _ in range(150):
        samples = [imu_sample(imu, (0.0, 0.0, G), (0.0, 0.0, 0.0), rng) for _ in range(10)]
        gyro = tuple(statistics.fmean(s[1][i] for s in samples) for i in range(3))
        acc = tuple(statistics.fmean(s[0][i] for s in samples) for i in range(3))
        est.predict(gyro, acc, 0.01)
    assert est.gyro_bias_dps == pytest.approx(imu.gyro_bias_dps, abs=0.01)


# --- API ----------------------------------------------------------------------------------


def test_output_has_the_documented_fields_and_a_unit_quaternion():
    names = [f.name for f in fields(EstimatorOutput)]
    assert names == [
        "x",
        "y",
        "z",
        "vx",
        "vy",
        "vz",
        "ax",
        "ay",
        "az",
        "roll",
        "pitch",
        "yaw",
        "qx",
        "qy",
        "qz",
        "qw",
        "var_px",
        "var_py",
        "var_pz",
    ]
    est = _settled_at(0.2, 1.0)
    o = est.output()
    assert o.qw**2 + o.qx**2 + o.qy**2 + o.qz**2 == pytest.approx(1.0, abs=1e-12)
    assert (o.roll, o.pitch, o.yaw) == est.attitude_rad()


def test_same_seed_gives_the_same_estimate():
    a = simulate(50, 3.0, take_off_then_cruise).out[-1]
    b = simulate(50, 3.0, take_off_then_cruise).out[-1]
    c = simulate(51, 3.0, take_off_then_cruise).out[-1]
    assert a == b
    assert a != c
