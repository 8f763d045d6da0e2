"""Onboard-style state estimator for the simulated Crazyflie, fed only by simulated sensors.

The fake must not hand ground truth to its own controllers: a real Crazyflie flies on
its EKF, so drift, bias and the loss of flow at high tilt (the perch) have to show up in
the simulated ``stateEstimate.*`` and in what the onboard PID reacts to. This module is
a deliberately small stand-in for the firmware's Kalman filter, with the same
measurement models (``mm_flow.c``, ``mm_tof.c``) but a cheaper structure:

- Gyro bias: calibrated once while the drone sits still after boot (1 s of samples),
  like the firmware's processGyroBias; a slow Mahony integral tracks roll/pitch bias
  afterwards. Without this, a 0.05 deg/s bias tilts the estimate by ~0.1 deg, which is
  ~2 cm/s^2 of phantom acceleration and centimetres of drift per second at rest.
- Attitude: a quaternion integrated from the gyro, with a Mahony-style complementary
  correction toward the accelerometer's gravity direction. It runs only when
  | |acc| - 1 g | < 0.1 g, because in accelerated flight the accelerometer does not see
  gravity alone, and it also fades out with the estimated horizontal acceleration,
  because |acc| ~ 1 g does not exclude a gentle sustained acceleration (which would
  otherwise drag the attitude toward "level" and wreck the velocity estimate). The
  first sample after a reset aligns roll/pitch to gravity outright. A velocity-aided
  correction, the part of the EKF's attitude/velocity coupling that matters here,
  tilts the attitude against persistent flow corrections, so a tilt error is also
  removed in flight. Yaw has no absolute reference: it integrates the gyro, so any
  residual yaw bias drifts.
- Position/velocity: three decoupled two-state (p, v) Kalman filters, one per world
  axis, predicted with the rotated accelerometer minus gravity. Flow gives body-frame
  horizontal velocity (inverse of the firmware flow model) and updates x/y; the down
  ToF updates z through the firmware's cone model. x/y position is never measured, so
  its variance grows slowly and is capped below 100 m^2 as the firmware caps its
  covariance.

Runs at 100 Hz (predict with the mean of ten 1 kHz IMU samples). The arithmetic is compiled
(``groundstation.sim.estimator_kernel``) on one flat state array, ``OnboardEstimator.e``; this
class is its interface, and the fake's 100 Hz loop calls the kernel's ``step_100hz`` on the
same array.
"""

from __future__ import annotations

import math

from groundstation.sim import estimator_kernel as ek
from groundstation.sim.estimator.output import EstimatorOutput
from groundstation.sim.sensors import Rotation

__all__ = ["OnboardEstimator"]

Vec3 = tuple[float, float, float]

_DEG_TO_RAD = math.pi / 180.0


class OnboardEstimator:
    """Firmware-EKF-like estimator: gyro/acc attitude, flow + ToF aided p/v filters.

    The public methods mirror the firmware's estimator interface: ``predict`` at 100 Hz
    with averaged IMU, ``update_flow`` with each valid flow frame, ``update_tof`` with
    each zrange reading, and ``attitude_rad``/``rotation`` (cached at the last update).
    The state is the array ``e`` (layout: ``estimator_kernel.E_*``), shared with the
    compiled 100 Hz loop.
    """

    __slots__ = ("e",)

    def __init__(
        self,
        tilt_gain_rad_s_per_rad: float = 0.5,
        tilt_integral_gain_per_s2: float = 0.05,
        proc_noise_acc_xy_mps2: float = 0.5,
        proc_noise_acc_z_mps2: float = 1.0,
        flow_tilt_gain_per_s: float = 0.3,
        acc_fade_mps2: float = 0.5,
    ) -> None:
        """Tuning; the defaults are tuned against the fake's own sensor noise.

        tilt_gain_rad_s_per_rad / tilt_integral_gain_per_s2: Mahony Kp and Ki of the
        accelerometer tilt correction. proc_noise_acc_*_mps2: white-acceleration process
        noise std of the p/v filters (the firmware's procNoiseAcc_xy = 0.5, _z = 1.0).
        flow_tilt_gain_per_s: rate of the velocity-aided tilt correction.
        acc_fade_mps2: estimated horizontal acceleration at which the accelerometer tilt
        correction has faded to zero.
        """
        self.e = ek.new_state(
            tilt_gain_rad_s_per_rad,
            tilt_integral_gain_per_s2,
            flow_tilt_gain_per_s,
            1.0 / acc_fade_mps2,
            proc_noise_acc_xy_mps2 * proc_noise_acc_xy_mps2,
            proc_noise_acc_z_mps2 * proc_noise_acc_z_mps2,
        )
        self.reset()

    def reset(self, x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw_rad: float = 0.0) -> None:
        """Restart at a known position and yaw, at rest (``kalman.resetEstimation``).

        Roll and pitch start level and are set from the first accelerometer sample
        (``set_attitude`` instead, if the caller knows them). Variances start like the
        firmware's: velocity 0.01^2, z 1 m^2; x/y start small (0.01 m^2) because the
        caller supplies the start position, and then grow slowly since nothing measures
        them. The gyro bias is kept: it belongs to the airframe, not to the flight.
        """
        ek.reset(self.e, float(x), float(y), float(z), float(yaw_rad))

    def predict(self, gyro_dps: Vec3, acc_g: Vec3, dt_s: float) -> None:
        """Propagate attitude with the gyro and p/v with the rotated accelerometer.

        Inputs are the mean IMU over the last dt (deg/s and g, body frame). Until the boot
        calibration has found the gyro bias (1 s still, |acc| near 1 g), each call feeds it.
        """
        g0, g1, g2 = gyro_dps
        a0, a1, a2 = acc_g
        ek.predict(self.e, float(g0), float(g1), float(g2), float(a0), float(a1), float(a2),
                   float(dt_s))

    def update_flow(self, delta_x: int, delta_y: int, dt_s: float, gyro_dps: Vec3) -> bool:
        """Fuse one valid flow frame as body-frame horizontal velocity; True if used.

        Inverse of the firmware model with accpx = -deltaY, accpy = -deltaX and the
        estimator's own height h = max(z, 0.1):
        v_bx = (accpx * RES * thetapix / (dt * Npix) + w_y) * h / R22, and likewise
        v_by with -w_x. Each body component is a scalar measurement of the world
        velocity through the estimated rotation (the yaw rotation when level), with std
        derived from flowStdFixed = 2 counts. Frames failing the driver's 100-count
        outlier gate, or at R22 <= 0.1, are dropped (returns False). An accepted frame
        also nudges the tilt against the velocity correction it caused (see the module
        docstring) and marks the flow as recent for the accelerometer-correction gate.
        """
        return bool(ek.update_flow(self.e, int(delta_x), int(delta_y), float(dt_s),
                                   float(gyro_dps[0]), float(gyro_dps[1])))

    def update_tof(self, zrange_mm: int) -> bool:
        """Fuse one down-ranger reading into z with the firmware's cone model; True if used.

        predicted = z / cos(max(0, tilt - 7.5 deg)); readings >= 5000 mm and R22 <= 0.1
        are skipped as in mm_tof.c. The measurement std is the VL53L1x noise curve at the
        measured distance, as zranger2.c computes it.
        """
        return bool(ek.update_tof(self.e, int(zrange_mm)))

    def set_attitude(self, roll_rad: float, pitch_rad: float, yaw_rad: float) -> None:
        """Force the attitude estimate (test placement in the simulator: truth = estimate).

        The attitude is then known: no coarse alignment to the next accelerometer sample
        (which, mid-air with thrust on, would not show gravity)."""
        ek.set_attitude(self.e, float(roll_rad), float(pitch_rad), float(yaw_rad))

    def attitude_rad(self) -> Vec3:
        """(roll, pitch, yaw) in right-handed radians, as of the last update."""
        r = self.e[ek.E_RPY : ek.E_RPY + 3].tolist()
        return (r[0], r[1], r[2])

    def rotation(self) -> Rotation:
        """Estimated body->world rotation matrix, row-major, as of the last update."""
        return tuple(self.e[ek.E_ROT : ek.E_ROT + 9].tolist())  # type: ignore[return-value]

    @property
    def gyro_bias_dps(self) -> Vec3:
        """Gyro bias learned by the boot calibration and the tilt-correction integral (deg/s;
        yaw stays ~0)."""
        b = self.e[ek.E_BIAS : ek.E_BIAS + 3].tolist()
        k = 1.0 / _DEG_TO_RAD
        return (b[0] * k, b[1] * k, b[2] * k)

    def output(self) -> EstimatorOutput:
        """Full snapshot for logging (allocates; called at 100 Hz)."""
        return EstimatorOutput(*self.e[ek.E_OUT : ek.E_OUT + ek.N_OUT].tolist())
