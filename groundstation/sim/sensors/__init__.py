"""Sensor models for the simulated Crazyflie 2.1 (docs/fake-crazyflie.md, the sensors).

Everything here runs inside the 1 kHz simulation loop, which must run about 200x faster
than real time in CPython. That is why the hot paths use plain floats and ``math`` (no
numpy), return tuples instead of records, and draw randomness only from a
``random.Random`` passed in by the caller (same seed, same numbers).

Frames (project-wide): world x toward the wall, y left, z up; the floor is the plane
z = 0 and free space is z > 0. Body frame x forward, y left, z up. A wall is the solid
half-space x >= wall_x (``wall_x is None``: no wall). Orientation is the body->world
rotation matrix R as a row-major 9-tuple, so ``world = R @ body`` and the columns of R
are the body axes expressed in the world frame.

One module per device: ``rangers`` (the VL53L1x rays: Multi-ranger and the down ranger),
``flow`` (PMW3901), ``imu`` (BMI088's error model), ``battery`` (the cell and ``pm.state``);
``conventions`` holds the rotation type and gravity they share.
"""

from groundstation.sim.sensors.battery import (
    PM_BATTERY,
    PM_CRITICAL_V,
    PM_LOW_POWER,
    PM_LOW_VOLTAGE_V,
    PM_SHUTDOWN,
    Battery,
)
from groundstation.sim.sensors.conventions import GRAVITY_MPS2, Rotation, Vec3
from groundstation.sim.sensors.flow import (
    FLOW_MIN_WORKING_DISTANCE_M,
    FLOW_MODEL_MIN_HEIGHT_M,
    FLOW_MOTION_VALID,
    FLOW_NPIX,
    FLOW_RES,
    FLOW_STD_COUNTS,
    FLOW_THETAPIX_RAD,
    FLOW_WALL_MIN_M,
    FlowSensor,
)
from groundstation.sim.sensors.imu import Imu
from groundstation.sim.sensors.rangers import (
    MULTIRANGER_INVALID_MM,
    RANGE_MAX_M,
    RANGE_MIN_M,
    ZRANGER_CONE_HALF_RAD,
    ZRANGER_NO_TARGET_MM,
    MultiRanger,
    ZRanger,
    down_ray_hits_m,
    range_noise_std_m,
    raycast_m,
    zranger_distance_m,
)

__all__ = [
    "FLOW_MIN_WORKING_DISTANCE_M",
    "FLOW_MODEL_MIN_HEIGHT_M",
    "FLOW_MOTION_VALID",
    "FLOW_NPIX",
    "FLOW_RES",
    "FLOW_STD_COUNTS",
    "FLOW_THETAPIX_RAD",
    "FLOW_WALL_MIN_M",
    "GRAVITY_MPS2",
    "MULTIRANGER_INVALID_MM",
    "PM_BATTERY",
    "PM_CRITICAL_V",
    "PM_LOW_POWER",
    "PM_LOW_VOLTAGE_V",
    "PM_SHUTDOWN",
    "RANGE_MAX_M",
    "RANGE_MIN_M",
    "ZRANGER_CONE_HALF_RAD",
    "ZRANGER_NO_TARGET_MM",
    "Battery",
    "FlowSensor",
    "Imu",
    "MultiRanger",
    "Rotation",
    "Vec3",
    "ZRanger",
    "down_ray_hits_m",
    "range_noise_std_m",
    "raycast_m",
    "zranger_distance_m",
]
