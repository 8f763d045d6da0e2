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

Runs at 100 Hz (predict with the mean of ten 1 kHz IMU samples). Hot-path methods use
plain floats and ``math`` and allocate only small tuples/lists.
"""

from __future__ import annotations

import math

from groundstation.sim.estimator.attitude import (
    calibrate_gyro,
    normalised_attitude,
    quaternion_from_rpy,
)
from groundstation.sim.estimator.axis_filter import (
    PP,
    VV,
    P,
    V,
    kf_position_update,
    kf_predict,
    kf_velocity_update,
)
from groundstation.sim.estimator.output import EstimatorOutput
from groundstation.sim.sensors import (
    FLOW_MODEL_MIN_HEIGHT_M,
    FLOW_NPIX,
    FLOW_RES,
    FLOW_STD_COUNTS,
    FLOW_THETAPIX_RAD,
    GRAVITY_MPS2,
    Rotation,
    range_noise_std_m,
)

__all__ = ["OnboardEstimator"]

Vec3 = tuple[float, float, float]

_DEG_TO_RAD = math.pi / 180.0
_TOF_MAX_MM = 5000
"""mm_tof / zranger2: readings at or above this are outliers and never reach the EKF."""
_TOF_MIN_R22 = 0.1
"""mm_tof skips the update unless R22 > 0.1 (tilt below about 84 deg)."""
_TOF_CONE_HALF_RAD = math.radians(7.5)
"""Half of the ranger's 15 deg cone: the closest point of the cone is what it reports."""
_FLOW_OUTLIER_COUNTS = 100
"""flowdeck_v1v2.c drops readings with |accpx| or |accpy| >= 100 counts."""
_FLOW_MIN_R22 = 0.1
"""Below this R22 the inverse flow model divides by ~0: skip, like the ToF update."""
_ACC_GATE_LO_G2 = 0.9 * 0.9
_ACC_GATE_HI_G2 = 1.1 * 1.1
_ACC_LIN_TAU_S = 0.2
"""Low-pass time constant of the achieved-acceleration estimate that gates tilt fusion."""
_STILL_MAX_RATE2_RAD_S = math.radians(5.0) ** 2
"""Still: bias-corrected rotation rate below 5 deg/s..."""
_STILL_LO_G2 = 0.95 * 0.95
_STILL_HI_G2 = 1.05 * 1.05
_STILL_TIME_S = 1.0
"""...and |acc| within 5 % of 1 g, both for this long."""
_REALIGN_COS = math.cos(math.radians(20.0))
"""A still drone whose estimated "up" is off gravity by more than this is re-aligned."""
_FLOW_RECENT_S = 0.5
"""Flow older than this no longer vouches for the velocity (and its derivative)."""
_FLOW_TILT_MAX_ACC_MPS2 = 2.0
"""Largest velocity correction rate the velocity-aided tilt correction will act on."""


class OnboardEstimator:
    """Firmware-EKF-like estimator: gyro/acc attitude, flow + ToF aided p/v filters.

    The public methods mirror the firmware's estimator interface: ``predict`` at 100 Hz
    with averaged IMU, ``update_flow`` with each valid flow frame, ``update_tof`` with
    each zrange reading, and fast ``attitude_rad``/``rotation`` for the 500 Hz attitude
    loop (cached at predict time, so they cost an attribute read).
    """

    __slots__ = (
        "_acc_lin_mps2",
        "_acc_world_g",
        "_align_pending",
        "_bias_rad_s",
        "_calib",
        "_flow_tilt_gain",
        "_inv_acc_fade_mps2",
        "_kx",
        "_ky",
        "_kz",
        "_q",
        "_q_xy",
        "_q_z",
        "_rot",
        "_rpy",
        "_since_flow_s",
        "_still_s",
        "_tilt_gain",
        "_tilt_int_gain",
        "_v_prev_xy",
    )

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
        self._tilt_gain = tilt_gain_rad_s_per_rad
        self._tilt_int_gain = tilt_integral_gain_per_s2
        self._flow_tilt_gain = flow_tilt_gain_per_s
        self._inv_acc_fade_mps2 = 1.0 / acc_fade_mps2
        self._align_pending = True
        self._q_xy = proc_noise_acc_xy_mps2 * proc_noise_acc_xy_mps2
        self._q_z = proc_noise_acc_z_mps2 * proc_noise_acc_z_mps2
        self._q: list[float] = [1.0, 0.0, 0.0, 0.0]
        self._bias_rad_s: list[float] = [0.0, 0.0, 0.0]
        # Running sums for the boot gyro calibration; None once the bias is found.
        self._calib: list[float] | None = [0.0] * 7
        self._kx: list[float] = []
        self._ky: list[float] = []
        self._kz: list[float] = []
        self._rot: Rotation = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        self._rpy: Vec3 = (0.0, 0.0, 0.0)
        self._acc_world_g: Vec3 = (0.0, 0.0, 0.0)
        self._acc_lin_mps2: tuple[float, float] = (0.0, 0.0)
        self._v_prev_xy: tuple[float, float] = (0.0, 0.0)
        self._still_s = 0.0
        self._since_flow_s = math.inf
        self.reset()

    def reset(self, x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw_rad: float = 0.0) -> None:
        """Restart at a known position and yaw, at rest (``kalman.resetEstimation``).

        Roll and pitch start level and are set from the first accelerometer sample
        (``set_attitude`` instead, if the caller knows them). Variances start like the
        firmware's: velocity 0.01^2, z 1 m^2; x/y start small (0.01 m^2) because the
        caller supplies the start position, and then grow slowly since nothing measures
        them. The gyro bias is kept: it belongs to the airframe, not to the flight.
        """
        half = 0.5 * yaw_rad
        self._q = [math.cos(half), 0.0, 0.0, math.sin(half)]
        self._kx = [x, 0.0, 0.01, 0.0, 1e-4]
        self._ky = [y, 0.0, 0.01, 0.0, 1e-4]
        self._kz = [z, 0.0, 1.0, 0.0, 1e-4]
        self._acc_world_g = (0.0, 0.0, 0.0)
        self._acc_lin_mps2 = (0.0, 0.0)
        self._v_prev_xy = (0.0, 0.0)
        self._still_s = 0.0
        self._since_flow_s = math.inf
        self._align_pending = True
        self._refresh_attitude()

    def _align_to_gravity(self, ux: float, uy: float, uz: float) -> None:
        """Set roll/pitch so the unit specific force (body) maps to world up; keep yaw."""
        self._align_pending = False
        roll = math.atan2(uy, uz)
        pitch = math.atan2(-ux, math.sqrt(uy * uy + uz * uz))
        self._q = quaternion_from_rpy(roll, pitch, self._rpy[2])
        self._refresh_attitude()

    def _refresh_attitude(self) -> None:
        """Normalise q and cache R and Euler angles for the fast accessors."""
        self._q, self._rot, self._rpy = normalised_attitude(self._q)

    def predict(self, gyro_dps: Vec3, acc_g: Vec3, dt_s: float) -> None:
        """Propagate attitude with the gyro and p/v with the rotated accelerometer.

        Inputs are the mean IMU over the last dt (deg/s and g, body frame).
        """
        ax, ay, az = acc_g
        n2 = ax * ax + ay * ay + az * az
        kx = self._kx
        ky = self._ky
        # Horizontal acceleration actually achieved (prediction plus flow corrections
        # since the last predict), low-passed; it gates the tilt correction below.
        inv_dt = 1.0 / dt_s
        alpha = dt_s / (dt_s + _ACC_LIN_TAU_S)
        alx, aly = self._acc_lin_mps2
        alx += alpha * ((kx[V] - self._v_prev_xy[0]) * inv_dt - alx)
        aly += alpha * ((ky[V] - self._v_prev_xy[1]) * inv_dt - aly)
        self._acc_lin_mps2 = (alx, aly)
        if self._calib is not None:
            acc_ok = _ACC_GATE_LO_G2 < n2 < _ACC_GATE_HI_G2
            bias = calibrate_gyro(self._calib, gyro_dps, acc_ok)
            if bias is not None:
                self._bias_rad_s = bias
                self._calib = None
        bias = self._bias_rad_s
        wx = gyro_dps[0] * _DEG_TO_RAD - bias[0]
        wy = gyro_dps[1] * _DEG_TO_RAD - bias[1]
        wz = gyro_dps[2] * _DEG_TO_RAD - bias[2]
        r = self._rot
        # Stillness: no rotation and |acc| within 5 % of 1 g, continuously.
        if (
            wx * wx + wy * wy + wz * wz < _STILL_MAX_RATE2_RAD_S
            and _STILL_LO_G2 < n2 < _STILL_HI_G2
        ):
            self._still_s += dt_s
        else:
            self._still_s = 0.0
        self._since_flow_s += dt_s
        if _ACC_GATE_LO_G2 < n2 < _ACC_GATE_HI_G2:
            inv_n = 1.0 / math.sqrt(n2)
            ux = ax * inv_n
            uy = ay * inv_n
            uz = az * inv_n
            still = self._still_s >= _STILL_TIME_S
            if self._align_pending or (still and ux * r[6] + uy * r[7] + uz * r[8] < _REALIGN_COS):
                # Coarse alignment: the first IMU sample after a reset (taken at rest,
                # as cflib's reset_estimator is) sets roll and pitch from gravity. So
                # does a still drone whose estimate disagrees with gravity by > 20 deg
                # (after a crash or a teleport by the simulator): no acceleration can
                # fake that while |acc| stays within 5 % of 1 g without rotating.
                self._align_to_gravity(ux, uy, uz)
                self._acc_lin_mps2 = (0.0, 0.0)
                r = self._rot
            # The accelerometer only shows gravity when unaccelerated, and |acc| ~ 1 g
            # does not prove that (a tilted hover-thrust drone accelerates at
            # g*tan(tilt) with |acc| = 1/cos(tilt)). Fade the correction out as the
            # estimated horizontal acceleration grows, so a sustained manoeuvre does not
            # drag the attitude toward "level". That acceleration is the low-passed rate
            # of change of the flow-corrected velocity, not the rotated accelerometer,
            # so a tilt error at rest (which the flow keeps cancelling) is still fixed.
            # Without recent flow the velocity (hence that acceleration) is pure
            # dead reckoning and cannot vouch for anything: a still drone then gets
            # the full correction.
            if still and self._since_flow_s > _FLOW_RECENT_S:
                weight = 1.0
            else:
                alx, aly = self._acc_lin_mps2
                weight = 1.0 - math.sqrt(alx * alx + aly * aly) * self._inv_acc_fade_mps2
            if weight > 0.0:
                # Error between measured "up" (specific force at rest) and estimated
                # world-up in body axes (third row of R); Mahony's e = a x v.
                vx, vy, vz = r[6], r[7], r[8]
                ex = (uy * vz - uz * vy) * weight
                ey = (uz * vx - ux * vz) * weight
                ez = (ux * vy - uy * vx) * weight
                ki_dt = self._tilt_int_gain * dt_s
                bias[0] -= ki_dt * ex
                bias[1] -= ki_dt * ey
                bias[2] -= ki_dt * ez
                kp = self._tilt_gain
                wx += kp * ex
                wy += kp * ey
                wz += kp * ez
        # Exact quaternion increment for a constant body rate over dt: q <- q * dq.
        rate = math.sqrt(wx * wx + wy * wy + wz * wz)
        half_angle = 0.5 * rate * dt_s
        if half_angle > 1e-9:
            sc = math.sin(half_angle) / rate
            dw = math.cos(half_angle)
        else:
            sc = 0.5 * dt_s
            dw = 1.0
        dx = wx * sc
        dy = wy * sc
        dz = wz * sc
        qw, qx, qy, qz = self._q
        self._q = [
            qw * dw - qx * dx - qy * dy - qz * dz,
            qw * dx + qx * dw + qy * dz - qz * dy,
            qw * dy - qx * dz + qy * dw + qz * dx,
            qw * dz + qx * dy - qy * dx + qz * dw,
        ]
        self._refresh_attitude()
        r = self._rot
        # World-frame acceleration without gravity, in g and in m/s^2.
        awx = r[0] * ax + r[1] * ay + r[2] * az
        awy = r[3] * ax + r[4] * ay + r[5] * az
        awz = r[6] * ax + r[7] * ay + r[8] * az - 1.0
        self._acc_world_g = (awx, awy, awz)
        dt2 = dt_s * dt_s
        qxy = self._q_xy
        qz_ = self._q_z
        q_pp = 0.25 * dt2 * dt2
        q_pv = 0.5 * dt2 * dt_s
        kf_predict(kx, awx * GRAVITY_MPS2, dt_s, qxy * q_pp, qxy * q_pv, qxy * dt2)
        kf_predict(ky, awy * GRAVITY_MPS2, dt_s, qxy * q_pp, qxy * q_pv, qxy * dt2)
        self._v_prev_xy = (kx[V] - awx * GRAVITY_MPS2 * dt_s, ky[V] - awy * GRAVITY_MPS2 * dt_s)
        kf_predict(self._kz, awz * GRAVITY_MPS2, dt_s, qz_ * q_pp, qz_ * q_pv, qz_ * dt2)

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
        accpx = -delta_y
        accpy = -delta_x
        if (
            accpx >= _FLOW_OUTLIER_COUNTS
            or accpx <= -_FLOW_OUTLIER_COUNTS
            or accpy >= _FLOW_OUTLIER_COUNTS
            or accpy <= -_FLOW_OUTLIER_COUNTS
        ):
            return False
        r00, r01, _r02, r10, r11, _r12, r20, r21, r22 = self._rot
        if r22 <= _FLOW_MIN_R22:
            return False
        bias = self._bias_rad_s
        wx = gyro_dps[0] * _DEG_TO_RAD - bias[0]
        wy = gyro_dps[1] * _DEG_TO_RAD - bias[1]
        kx = self._kx
        ky = self._ky
        z = self._kz[P]
        h = z if z > FLOW_MODEL_MIN_HEIGHT_M else FLOW_MODEL_MIN_HEIGHT_M
        counts_to_rad = FLOW_RES * FLOW_THETAPIX_RAD / (dt_s * FLOW_NPIX)
        scale = h / r22
        std_mps = FLOW_STD_COUNTS * counts_to_rad * scale
        var_meas = std_mps * std_mps
        vz = self._kz[V]
        vx0 = kx[V]
        vy0 = ky[V]
        # Body x: v_bx = r00*vx + r10*vy + r20*vz (columns of R are the body axes).
        meas = (accpx * counts_to_rad + wy) * scale
        innovation = meas - (r00 * kx[V] + r10 * ky[V] + r20 * vz)
        inv_s = 1.0 / (r00 * r00 * kx[VV] + r10 * r10 * ky[VV] + var_meas)
        kf_velocity_update(kx, r00, innovation, inv_s)
        kf_velocity_update(ky, r10, innovation, inv_s)
        # Body y: v_by = r01*vx + r11*vy + r21*vz.
        meas = (accpy * counts_to_rad - wx) * scale
        innovation = meas - (r01 * kx[V] + r11 * ky[V] + r21 * vz)
        inv_s = 1.0 / (r01 * r01 * kx[VV] + r11 * r11 * ky[VV] + var_meas)
        kf_velocity_update(kx, r01, innovation, inv_s)
        kf_velocity_update(ky, r11, innovation, inv_s)
        self._since_flow_s = 0.0
        k_c = self._flow_tilt_gain
        if k_c > 0.0:
            # Velocity-aided tilt correction (what the EKF's attitude/velocity coupling
            # does): a tilt error phi (world, small angles) makes the rotated
            # accelerometer predict an extra (g*phi_y, -g*phi_x) of horizontal
            # acceleration, which flow keeps correcting away. Rotate the attitude
            # against the corrections: this keeps the tilt right in accelerated flight,
            # where the accelerometer correction is misled. Each correction is clipped
            # (to 2 m/s^2 worth) so that a big velocity reset, e.g. when flow returns
            # after a crash, is not read as a big tilt error.
            k = 0.5 * k_c / GRAVITY_MPS2
            lim = _FLOW_TILT_MAX_ACC_MPS2 * dt_s
            dvx = kx[V] - vx0
            dvy = ky[V] - vy0
            dvx = -lim if dvx < -lim else (lim if dvx > lim else dvx)
            dvy = -lim if dvy < -lim else (lim if dvy > lim else dvy)
            hx = -k * dvy
            hy = k * dvx
            qw, qx, qy, qz = self._q
            # q <- dq * q with dq = (1, hx, hy, 0): a small rotation about world x, y.
            self._q = [
                qw - hx * qx - hy * qy,
                qx + hx * qw + hy * qz,
                qy + hy * qw - hx * qz,
                qz + hx * qy - hy * qx,
            ]
            self._refresh_attitude()
        return True

    def update_tof(self, zrange_mm: int) -> bool:
        """Fuse one down-ranger reading into z with the firmware's cone model; True if used.

        predicted = z / cos(max(0, tilt - 7.5 deg)); readings >= 5000 mm and R22 <= 0.1
        are skipped as in mm_tof.c. The measurement std is the VL53L1x noise curve at the
        measured distance, as zranger2.c computes it.
        """
        if zrange_mm >= _TOF_MAX_MM:
            return False
        r22 = self._rot[8]
        if r22 <= _TOF_MIN_R22:
            return False
        cone = math.acos(r22 if r22 < 1.0 else 1.0) - _TOF_CONE_HALF_RAD
        h = 1.0 / math.cos(cone) if cone > 0.0 else 1.0
        meas_m = zrange_mm * 0.001
        std_m = range_noise_std_m(meas_m)
        kf_position_update(self._kz, h, meas_m, std_m)
        return True

    def set_attitude(self, roll_rad: float, pitch_rad: float, yaw_rad: float) -> None:
        """Force the attitude estimate (test placement in the simulator: truth = estimate)."""
        self._q = quaternion_from_rpy(roll_rad, pitch_rad, yaw_rad)
        # The attitude is now known: no coarse alignment to the next accelerometer
        # sample (which, mid-air with thrust on, would not show gravity).
        self._align_pending = False
        self._refresh_attitude()

    def attitude_rad(self) -> Vec3:
        """(roll, pitch, yaw) in right-handed radians, cached at the last predict."""
        return self._rpy

    def rotation(self) -> Rotation:
        """Estimated body->world rotation matrix, row-major, cached at the last predict."""
        return self._rot

    @property
    def gyro_bias_dps(self) -> Vec3:
        """Gyro bias learned by the tilt-correction integral (deg/s; yaw stays ~0)."""
        b = self._bias_rad_s
        k = 1.0 / _DEG_TO_RAD
        return (b[0] * k, b[1] * k, b[2] * k)

    def output(self) -> EstimatorOutput:
        """Full snapshot for logging (allocates; called at 100 Hz)."""
        kx = self._kx
        ky = self._ky
        kz = self._kz
        roll, pitch, yaw = self._rpy
        qw, qx, qy, qz = self._q
        ax, ay, az = self._acc_world_g
        return EstimatorOutput(
            x=kx[P],
            y=ky[P],
            z=kz[P],
            vx=kx[V],
            vy=ky[V],
            vz=kz[V],
            ax=ax,
            ay=ay,
            az=az,
            roll=roll,
            pitch=pitch,
            yaw=yaw,
            qx=qx,
            qy=qy,
            qz=qz,
            qw=qw,
            var_px=kx[PP],
            var_py=ky[PP],
            var_pz=kz[PP],
        )
