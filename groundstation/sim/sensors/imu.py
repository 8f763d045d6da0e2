"""The BMI088 IMU's error model (docs/fake-crazyflie.md, the sensors)."""

from __future__ import annotations

import random

from groundstation.sim.sensors.conventions import Vec3


class Imu:
    """BMI088 accelerometer (g) and gyro (deg/s): white noise and a constant bias.

    The bias is drawn once per instance (a given airframe keeps its offsets for a flight)
    from the rng passed to the constructor. The samples themselves are taken at 500 Hz in
    the compiled inner loop (``groundstation.sim.inner_loop.run_ticks``), which reads these
    parameters: acc = specific force / g + bias + noise (resting on the floor +1 g on z, in
    free fall 0), gyro = body rate in deg/s + bias + noise.
    """

    __slots__ = ("_acc_bias_g", "_acc_noise_g", "_gyro_bias_dps", "_gyro_noise_dps")

    def __init__(
        self,
        rng: random.Random,
        acc_noise_g: float = 0.005,
        acc_bias_std_g: float = 0.002,
        gyro_noise_dps: float = 0.1,
        gyro_bias_std_dps: float = 0.05,
        noise_scale: float = 1.0,
    ) -> None:
        """``noise_scale`` multiplies both white-noise levels (not the biases); 1 = nominal."""
        g = rng.gauss
        self._acc_bias_g: Vec3 = (
            g(0.0, acc_bias_std_g),
            g(0.0, acc_bias_std_g),
            g(0.0, acc_bias_std_g),
        )
        self._gyro_bias_dps: Vec3 = (
            g(0.0, gyro_bias_std_dps),
            g(0.0, gyro_bias_std_dps),
            g(0.0, gyro_bias_std_dps),
        )
        self._acc_noise_g = acc_noise_g * noise_scale
        self._gyro_noise_dps = gyro_noise_dps * noise_scale

    @property
    def acc_bias_g(self) -> Vec3:
        """The constant accelerometer bias of this instance (for tests and diagnostics)."""
        return self._acc_bias_g

    @property
    def gyro_bias_dps(self) -> Vec3:
        """The constant gyro bias of this instance (for tests and diagnostics)."""
        return self._gyro_bias_dps

    @property
    def acc_noise_g(self) -> float:
        """White-noise standard deviation of each accelerometer axis (g)."""
        return self._acc_noise_g

    @property
    def gyro_noise_dps(self) -> float:
        """White-noise standard deviation of each gyro axis (deg/s)."""
        return self._gyro_noise_dps
