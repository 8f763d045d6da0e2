"""What the onboard estimator publishes: one record a tick, read by the fake's firmware loops
and its ``stateEstimate`` log group."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(slots=True)
class EstimatorOutput:
    """Snapshot of the estimate, as the firmware's ``stateEstimate`` log group sees it.

    Position m and velocity m/s in the world frame, acceleration in g without gravity
    (world frame), Euler angles in right-handed radians (ZYX: yaw, pitch, roll; positive
    pitch is nose down), the body->world quaternion, and position variances in m^2.
    """

    x: float
    y: float
    z: float
    vx: float
    vy: float
    vz: float
    ax: float
    ay: float
    az: float
    roll: float
    pitch: float
    yaw: float
    qx: float
    qy: float
    qz: float
    qw: float
    var_px: float
    var_py: float
    var_pz: float
