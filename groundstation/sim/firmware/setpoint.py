"""The commander's setpoint record (stabilizer_types.h ``setpoint_t``), in firmware units."""

from __future__ import annotations

from dataclasses import dataclass

DISABLE, ABS, VELOCITY = 0, 1, 2
"""``stab_mode_t`` per axis."""

PRIORITY_DISABLE, PRIORITY_HIGHLEVEL, PRIORITY_CRTP = 0, 1, 2


@dataclass(slots=True)
class Setpoint:
    """One setpoint. Attitude in degrees with the legacy pitch sign (> 0 nose up)."""

    mode_x: int = DISABLE
    mode_y: int = DISABLE
    mode_z: int = DISABLE
    mode_roll: int = DISABLE
    mode_pitch: int = DISABLE
    mode_yaw: int = DISABLE
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0
    ax: float = 0.0
    ay: float = 0.0
    az: float = 0.0
    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    yaw_deg: float = 0.0
    roll_rate_dps: float = 0.0
    pitch_rate_dps: float = 0.0
    yaw_rate_dps: float = 0.0
    thrust: float = 0.0
    velocity_body: bool = False
    timestamp_ms: int = 0
    priority: int = PRIORITY_DISABLE


def null_setpoint(timestamp_ms: int, priority: int) -> Setpoint:
    """Motors off: every mode disabled, thrust 0 (the STOP setpoint and the idle planner)."""
    return Setpoint(timestamp_ms=timestamp_ms, priority=priority)
