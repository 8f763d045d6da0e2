"""Ports 3 and 7: decoding RPYT and generic setpoints into the firmware's setpoint record.

cflib ``send_setpoint(roll, pitch, yawrate, thrust)`` puts ``-pitch`` on the wire, so the wire
pitch is already in the firmware's legacy sign (> 0 nose up); the firmware then inverts the
legacy yaw-rate input. Both conventions are applied here and nowhere else in the simulator
(docs/fake-crazyflie.md, the commander; docs/frames.md).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from math import isfinite

from groundstation.sim.firmware.setpoint import ABS, DISABLE, PRIORITY_CRTP, VELOCITY, Setpoint

GENERIC_BODY_SIZES = {0: 0, 1: 16, 2: 16, 5: 16, 6: 28, 7: 16, 8: 16, 9: 16, 10: 16, 11: 15}
"""Payload size after the type byte, per generic setpoint type (crtp_commander_generic.c)."""

_RPYT = struct.Struct("<fffH")
"""An RPYT packet: roll, pitch, yaw rate (floats), thrust (uint16)."""
MIN_THRUST = 1000
MAX_THRUST = 60000


@dataclass
class FlightModes:
    """The ``flightmode.*`` params that change how an RPYT packet is read."""

    althold: int = 0
    poshold: int = 0
    pos_set: int = 0
    yaw_mode: int = 2  # X mode
    stab_mode_roll: int = 1  # 1 angle, 0 rate
    stab_mode_pitch: int = 1
    stab_mode_yaw: int = 0  # 0 rate, 1 angle


class RpytDecoder:
    """crtp_commander_rpyt.c, including its thrust lock."""

    def __init__(self, modes: FlightModes) -> None:
        self.modes = modes
        self.thrust_locked = True

    def decode(self, data: bytes, now_ms: int) -> Setpoint | None:
        if len(data) != 14:
            return None
        roll, pitch, yaw, thrust = _RPYT.unpack(data)
        if not (isfinite(roll) and isfinite(pitch) and isfinite(yaw)):
            return None  # a NaN setpoint is dropped, as if lost
        m = self.modes
        if thrust == 0:
            self.thrust_locked = False
        sp = Setpoint(timestamp_ms=now_ms, priority=PRIORITY_CRTP)
        if m.yaw_mode == 1:  # plus mode: rotate by 45°
            roll, pitch = 0.707 * (roll - pitch), 0.707 * (roll + pitch)
        raw_thrust = 0 if self.thrust_locked or thrust < MIN_THRUST else min(thrust, MAX_THRUST)
        if m.pos_set:
            sp.mode_x = sp.mode_y = sp.mode_z = ABS
            sp.x, sp.y, sp.z = -pitch, roll, thrust / 1000.0
            sp.mode_yaw = ABS
            sp.yaw_deg = yaw
            return sp
        if m.althold:
            sp.mode_z = VELOCITY
            sp.vz = (thrust - 32767) / 32767.0
        else:
            sp.mode_z = DISABLE
        sp.thrust = float(raw_thrust)
        if m.poshold:
            sp.mode_x = sp.mode_y = VELOCITY
            sp.vx, sp.vy = pitch / 30.0, roll / 30.0
            sp.velocity_body = True
        else:
            sp.mode_x = sp.mode_y = DISABLE
        if m.stab_mode_roll == 1:
            sp.mode_roll, sp.roll_deg = ABS, roll
        else:
            sp.mode_roll, sp.roll_rate_dps = VELOCITY, roll
        if m.stab_mode_pitch == 1:
            sp.mode_pitch, sp.pitch_deg = ABS, pitch
        else:
            sp.mode_pitch, sp.pitch_rate_dps = VELOCITY, pitch
        if m.stab_mode_yaw == 1:
            sp.mode_yaw, sp.yaw_deg = ABS, -yaw
        else:
            sp.mode_yaw, sp.yaw_rate_dps = VELOCITY, -yaw  # legacy rate input is inverted
        if sp.mode_z == DISABLE and raw_thrust == 0:
            sp.thrust = 0.0
        return sp


def decode_generic(data: bytes, now_ms: int) -> Setpoint | None:
    """crtp_commander_generic.c for the types cflib sends. None for unknown or short packets."""
    if not data:
        return None
    kind = data[0]
    body = data[1:]
    if len(body) != GENERIC_BODY_SIZES.get(kind, -1):
        return None  # the firmware asserts the exact size of every setpoint type
    sp = Setpoint(timestamp_ms=now_ms, priority=PRIORITY_CRTP)
    try:
        if kind == 0:  # STOP
            return sp
        if kind in (1, 8):  # velocity world (legacy type 1 has the yaw rate negated)
            vx, vy, vz, yr = struct.unpack_from("<ffff", body)
            yr = -yr if kind == 1 else yr
            sp.mode_x = sp.mode_y = sp.mode_z = VELOCITY
            sp.vx, sp.vy, sp.vz = vx, vy, vz
            sp.mode_yaw, sp.yaw_rate_dps = VELOCITY, yr
        elif kind in (2, 9):  # z distance
            roll, pitch, yr, z = struct.unpack_from("<ffff", body)
            yr = -yr if kind == 2 else yr
            sp.mode_z, sp.z = ABS, z
            sp.mode_roll, sp.roll_deg = ABS, roll
            sp.mode_pitch, sp.pitch_deg = ABS, pitch
            sp.mode_yaw, sp.yaw_rate_dps = VELOCITY, yr
        elif kind in (5, 10):  # hover: body-frame velocity, absolute height
            vx, vy, yr, z = struct.unpack_from("<ffff", body)
            yr = -yr if kind == 5 else yr
            sp.mode_x = sp.mode_y = VELOCITY
            sp.vx, sp.vy = vx, vy
            sp.velocity_body = True
            sp.mode_z, sp.z = ABS, z
            sp.mode_yaw, sp.yaw_rate_dps = VELOCITY, yr
        elif kind == 7:  # position, yaw in degrees
            x, y, z, yaw = struct.unpack_from("<ffff", body)
            sp.mode_x = sp.mode_y = sp.mode_z = ABS
            sp.x, sp.y, sp.z = x, y, z
            sp.mode_yaw, sp.yaw_deg = ABS, yaw
        elif kind == 6:  # full state (mm, mm/s, compressed quaternion)
            vals = struct.unpack_from("<hhhhhhhhhIhhh", body)
            sp.mode_x = sp.mode_y = sp.mode_z = ABS
            sp.x, sp.y, sp.z = (v / 1000.0 for v in vals[0:3])
            sp.vx, sp.vy, sp.vz = (v / 1000.0 for v in vals[3:6])
            sp.ax, sp.ay, sp.az = (v / 1000.0 for v in vals[6:9])
            sp.mode_yaw, sp.yaw_rate_dps = VELOCITY, math.degrees(vals[12] / 1000.0)
        elif kind == 11:  # manual
            roll, pitch, yr, thrust_pct, rate = struct.unpack_from("<fffHB", body)
            sp.mode_z = DISABLE
            sp.thrust = (
                10001.0 + min(thrust_pct, 100) * (60000 - 10001) / 100.0 if thrust_pct else 0.0
            )
            mode = VELOCITY if rate else ABS
            sp.mode_roll = sp.mode_pitch = mode
            if rate:
                sp.roll_rate_dps, sp.pitch_rate_dps = roll, pitch
            else:
                sp.roll_deg, sp.pitch_deg = roll, pitch
            sp.mode_yaw, sp.yaw_rate_dps = VELOCITY, -yr
        else:
            return None
    except struct.error:
        return None
    values = (
        sp.x,
        sp.y,
        sp.z,
        sp.vx,
        sp.vy,
        sp.vz,
        sp.roll_deg,
        sp.pitch_deg,
        sp.yaw_deg,
        sp.yaw_rate_dps,
        sp.roll_rate_dps,
        sp.pitch_rate_dps,
    )
    if not all(v == v and abs(v) != float("inf") for v in values):
        return None
    return sp
