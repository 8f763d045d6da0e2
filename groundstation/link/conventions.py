"""Sign and unit conversions at the cflib boundary, written once (docs/frames.md).

Inside the project: SI units, radians, right-handed angles (roll > 0 right side down,
pitch > 0 nose down, yaw > 0 counter-clockwise). The Crazyflie logs ``stateEstimate.roll/
pitch/yaw`` in degrees with the firmware's *legacy* pitch sign (> 0 nose up), and
``send_setpoint`` takes degrees with pitch > 0 nose down and yaw rate > 0 clockwise; the
controllers' ``Command`` already carries those setpoint units.
"""

from __future__ import annotations

import math


def rpy_from_firmware_deg(
    roll_deg: float, pitch_legacy_deg: float, yaw_deg: float
) -> tuple[float, float, float]:
    """Logged attitude (deg, legacy pitch) → right-handed (roll, pitch, yaw) in rad."""
    return math.radians(roll_deg), -math.radians(pitch_legacy_deg), math.radians(yaw_deg)


def body_rates_from_firmware_dps(
    gyro_x_dps: float, gyro_y_dps: float, gyro_z_dps: float
) -> tuple[float, float, float]:
    """``gyro.x/y/z`` (deg/s, right-handed body axes) → (p, q, r) in rad/s."""
    return math.radians(gyro_x_dps), math.radians(gyro_y_dps), math.radians(gyro_z_dps)


def rate_integrals_from_firmware(
    roll_out_i: float, pitch_out_i_legacy: float
) -> tuple[float, float]:
    """``pid_rate.roll_outI`` / ``pitch_outI`` (the rate PIDs' integral outputs, mixer units;
    the pitch PID runs on the legacy sign, measured = −gyro.y) → right-handed (roll, pitch)
    couples: > 0 right side down, > 0 nose down."""
    return roll_out_i, -pitch_out_i_legacy
