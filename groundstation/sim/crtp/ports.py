"""The CRTP services' port handlers: what the simulated firmware answers on each port.

Each handler takes the vehicle, the channel and the payload and returns True if it understood
the packet; ``dispatch`` counts the rest as ignored, as the firmware drops them. Replies go
through the vehicle's request/reply path (reliable, immediate), streams through its lossy one
(docs/fake-crazyflie.md, CRTP services).
"""

from __future__ import annotations

import logging
import math
import struct
from collections.abc import Callable
from typing import TYPE_CHECKING

from groundstation.sim.crtp.commander import decode_generic
from groundstation.sim.firmware import supervisor as sv
from groundstation.sim.firmware.setpoint import PRIORITY_CRTP, PRIORITY_HIGHLEVEL, Setpoint

if TYPE_CHECKING:
    from groundstation.sim.vehicle import SimVehicle

_log = logging.getLogger(__name__)

PROTOCOL_VERSION = 12
HL_SIZES = {0: 2, 3: 2, 4: 23, 5: 9, 6: 9, 7: 15, 8: 15, 11: 24, 12: 24, 13: 10}
"""Exact payload size of each high-level commander command (cflib's struct formats)."""
FIRMWARE_TAG = b"2025.02"
DEVICE_TYPE = b"Crazyflie 2.1"
SOURCE_REPLY = b"Bitcraze Crazyflie".ljust(30, b"\0")
PORT_CONSOLE, PORT_PARAM, PORT_COMMANDER, PORT_MEM, PORT_LOG = 0, 2, 3, 4, 5
PORT_LOCALIZATION, PORT_GENERIC, PORT_HL, PORT_SUPERVISOR = 6, 7, 8, 9
PORT_PLATFORM, PORT_LINK = 13, 15


def header(port: int, channel: int) -> int:
    """The CRTP header byte of a port and channel (link bits 2-3 zero)."""
    return ((port & 0x0F) << 4) | (channel & 0x03)


def _ignored(v: SimVehicle) -> None:
    v.counters.ignored += 1


def dispatch(v: SimVehicle, port: int, ch: int, data: bytes) -> None:
    """Hand one packet from the host to its port's handler; count what none understood."""
    try:
        handler = HANDLERS.get(port)
        if handler is None or not handler(v, ch, data):
            _ignored(v)
    except (struct.error, IndexError, ValueError, OverflowError):
        _ignored(v)  # malformed: ignored and counted, as the firmware does
    except Exception:  # a bug here must never take the link down with it
        _ignored(v)
        _log.exception("sim: packet on port %d channel %d raised; ignored", port, ch)


# each handler returns True if it understood the packet
def on_link(v: SimVehicle, ch: int, data: bytes) -> bool:
    if ch == 0:
        v._stream(PORT_LINK, 0, data)
        return True
    if ch == 1:
        v._reply(PORT_LINK, 1, SOURCE_REPLY)
        return True
    return ch == 2


def on_platform(v: SimVehicle, ch: int, data: bytes) -> bool:
    if not data:
        return False
    if ch == 1:
        if data[0] == 0:
            v._reply(PORT_PLATFORM, 1, struct.pack("<Bi", 0, PROTOCOL_VERSION))
        elif data[0] == 1:
            v._reply(PORT_PLATFORM, 1, b"\x01" + FIRMWARE_TAG)
        elif data[0] == 2:
            v._reply(PORT_PLATFORM, 1, b"\x02" + DEVICE_TYPE)
        else:
            return False
        return True
    if ch == 0:
        cmd = data[0]
        if cmd == 0 and len(data) >= 2:
            v._reply(PORT_PLATFORM, 0, data[:2])
        elif cmd == 1 and len(data) >= 2:
            v._reply(PORT_PLATFORM, 0, bytes([1, 1, 1]))
        elif cmd == 2:
            ok = v.supervisor.crash_recovery()
            v._reply(PORT_PLATFORM, 0, bytes([2, int(ok), int(ok)]))
        elif cmd == 3:
            v._reply(PORT_PLATFORM, 0, b"")
        else:
            return False
        return True
    return False


def on_mem(v: SimVehicle, ch: int, data: bytes) -> bool:
    if ch == 0 and data and data[0] == 1:
        v._reply(PORT_MEM, 0, bytes([1, 0]))
        return True
    return False


def on_log(v: SimVehicle, ch: int, data: bytes) -> bool:
    if ch == 0:
        reply = v.log.toc_request(data)
    elif ch == 1:
        reply = v.log.control(data, v.now_ms)
    else:
        return False
    if reply is None:
        return False
    v._reply(PORT_LOG, ch, reply)
    return True


def on_param(v: SimVehicle, ch: int, data: bytes) -> bool:
    if ch == 0:
        reply = v.params.toc_request(data)
    elif ch == 1:
        reply = v.params.read(data)
    elif ch == 2:
        reply, _ = v.params.write(data)
    else:
        reply, _ = v.params.misc(data)
    if reply is None:
        return False
    v._reply(PORT_PARAM, ch, reply)
    return True


def on_commander(v: SimVehicle, ch: int, data: bytes) -> bool:
    if ch != 0:
        return False
    sp = v.rpyt.decode(data, v.now_ms)
    if sp is None:
        return False
    accept_crtp_setpoint(v, sp)
    return True


def on_generic(v: SimVehicle, ch: int, data: bytes) -> bool:
    if ch == 0:
        sp = decode_generic(data, v.now_ms)
        if sp is None:
            return False
        accept_crtp_setpoint(v, sp)
        return True
    if ch == 1 and len(data) == 5 and data[0] == 0:  # notify setpoint stop
        if v.priority == PRIORITY_CRTP:
            v.priority = PRIORITY_HIGHLEVEL
        return True
    return False


def accept_crtp_setpoint(v: SimVehicle, sp: Setpoint) -> None:
    v.counters.setpoints += 1
    if v.supervisor.state == sv.LOCKED:
        return
    v.planner.stop()
    v.priority = PRIORITY_CRTP
    v.active_setpoint = sp


def on_hl(v: SimVehicle, ch: int, data: bytes) -> bool:
    if ch != 0 or not data:
        return False
    cmd = data[0]
    t = v.now_s
    result = 0
    est = v.est
    if len(data) != HL_SIZES.get(cmd, -1):
        return False  # unknown command or wrong size: ignored
    if cmd in (7, 8):  # TAKEOFF_2 / LAND_2
        _, _mask, height, yaw, use_current, duration = struct.unpack_from("<BBff?f", data)
        if not all(math.isfinite(value) for value in (height, yaw, duration)) or duration <= 0:
            return False
        target_yaw = est.yaw if use_current else yaw
        if cmd == 7:
            result = v.planner.takeoff(
                (est.x, est.y, est.z), est.yaw, height, target_yaw, duration, t
            )
        else:
            result = v.planner.land(height, target_yaw, duration, t)
    elif cmd == 3:
        v.planner.stop()
    elif cmd in (12, 4):  # GO_TO_2 / GO_TO
        if cmd == 12:
            _, _mask, rel, linear, x, y, z, yaw, duration = struct.unpack_from(
                "<BBBBfffff", data
            )
        else:
            _, _mask, rel, x, y, z, yaw, duration = struct.unpack_from("<BBBfffff", data)
            linear = 0
        if not all(math.isfinite(value) for value in (x, y, z, yaw, duration)) or duration <= 0:
            return False
        result = v.planner.go_to((x, y, z), yaw, duration, t, bool(rel), bool(linear))
    elif cmd == 0:
        pass  # SET_GROUP_MASK: deprecated, accepted
    else:
        result = 8  # ENOEXEC: trajectories and spirals are not emulated (yet)
    v._reply(PORT_HL, 0, bytes([cmd, 0, 0, result]))
    return True


def on_supervisor(v: SimVehicle, ch: int, data: bytes) -> bool:
    if not data:
        return False
    cmd = data[0]
    if ch == 0:
        if cmd == 0x0C and len(data) == 1:
            v._reply(PORT_SUPERVISOR, 0, struct.pack("<BH", 0x8C, v.supervisor_bits()))
            return True
        if 0x01 <= cmd <= 0x0B:
            bit = (v.supervisor_bits() >> (cmd - 1)) & 1
            v._reply(PORT_SUPERVISOR, 0, bytes([cmd | 0x80, bit]))
            return True
        return False
    if ch == 1:
        if cmd == 0x01 and len(data) >= 2:
            ok = v.supervisor.state != sv.LOCKED
            v._reply(PORT_SUPERVISOR, 1, bytes([0x81, int(ok), int(ok)]))
        elif cmd == 0x02:
            ok = v.supervisor.crash_recovery()
            v._reply(PORT_SUPERVISOR, 1, bytes([0x82, int(ok), int(ok)]))
        elif cmd == 0x03 and len(data) == 1:
            v._emergency_stop("emergency stop request")
        elif cmd == 0x04 and len(data) == 1:
            v.supervisor.feed_estop_watchdog(v.now_ms)
        else:
            return False
        return True
    return False


def on_localization(v: SimVehicle, ch: int, data: bytes) -> bool:
    if ch == 1 and len(data) == 1:
        if data[0] == 0x03:
            v._emergency_stop("emergency stop request (legacy)")
            return True
        if data[0] == 0x04:
            v.supervisor.feed_estop_watchdog(v.now_ms)
            return True
    return False  # external position etc. is not used by this fake: ignored


HANDLERS: dict[int, Callable[[SimVehicle, int, bytes], bool]] = {
    PORT_LINK: on_link,
    PORT_PLATFORM: on_platform,
    PORT_MEM: on_mem,
    PORT_LOG: on_log,
    PORT_PARAM: on_param,
    PORT_COMMANDER: on_commander,
    PORT_GENERIC: on_generic,
    PORT_HL: on_hl,
    PORT_SUPERVISOR: on_supervisor,
    PORT_LOCALIZATION: on_localization,
}
