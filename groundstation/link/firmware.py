"""The firmware facts the flight relies on: read from the connected Crazyflie, checked, and
written as one line of text for the preflight, the summary and the recording.

What the flight needs of the firmware (docs/architecture.md, the flight's loop):

- the **supervisor port** (CRTP protocol 12): the flight feeds the emergency-stop watchdog
  through it (a hung ground station then stops the drone within about a second) and the
  recovery reads the supervisor's state and sends crash recovery. Older firmware has
  neither the port nor, in the form the flight uses, the watchdog: refused;
- **rate mode** (``flightmode.stabModeRoll/Pitch``): the perch pivots in rate mode
  (docs/perch-physics.md, rate mode): a mission with a perch is refused without it;
- the supervisor's **tumble check switch** (``supervisor.tmblChckEn``, firmware 2024.10 and
  later): the flight masks the check for the wall phase, where the wall, not the thrust, holds
  the airframe at the perch's tilt (:mod:`groundstation.flight.tumble_check`); without it the
  perch relies on staying under the check's 60°: a warning. The param is RAM only unless
  someone stores it persistently (the flight never does): a power cycle brings back 1.

The release and the platform come from the platform port's version requests (the firmware's
tag, e.g. ``2025.02``, and its device type, e.g. ``Crazyflie 2.1``), which cflib does not
fetch itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from cflib.crtp.crtpstack import CRTPPort

from groundstation.link.request import request

PLATFORM_CH_VERSION = 1
CMD_FIRMWARE_TAG, CMD_DEVICE_TYPE = 1, 2
"""The platform port's version channel and its requests (reply: the command byte, then text)."""
MIN_PROTOCOL = 12
"""The CRTP protocol with the supervisor port (the e-stop watchdog and crash recovery)."""
REPLY_TIMEOUT_S = 0.3
"""One version request's wait (a radio round trip is a few ms; one retry after it)."""
RATE_MODE_PARAM = "flightmode.stabModeRoll"
TUMBLE_SWITCH_PARAM = "supervisor.tmblChckEn"
TUMBLE_CHECK_ON, TUMBLE_CHECK_OFF = "1", "0"
"""The switch's values: 1 the firmware's tumble check governs (its default), 0 it is masked."""


@dataclass(frozen=True)
class FirmwareInfo:
    """What the Crazyflie said about itself (None: it did not say)."""

    protocol: int
    release: str | None
    device: str | None
    rate_mode: bool
    tumble_switch: bool

    def text(self) -> str:
        """One line for the preflight, the summary and the recording."""
        return (f"{self.release or 'unknown release'} on {self.device or 'unknown platform'}, "
                f"CRTP protocol {self.protocol if self.protocol >= 0 else 'unknown'}")


def _platform_text(cf: Any, command: int) -> str | None:
    def answer(data: bytes) -> str | None:
        if data[:1] != bytes([command]):
            return None
        return data[1:].split(b"\0", 1)[0].decode("ascii", "replace").strip()

    text = request(cf, CRTPPort.PLATFORM, PLATFORM_CH_VERSION, bytes([command]), answer,
                   attempts=2, timeout_s=REPLY_TIMEOUT_S)
    return text or None


def read_firmware(cf: Any) -> FirmwareInfo:
    """Read the facts from a connected cflib ``Crazyflie`` (request/reply only: no log block,
    so a lockstep clock need not move)."""
    toc = cf.param.toc
    return FirmwareInfo(
        protocol=int(cf.platform.get_protocol_version()),
        release=_platform_text(cf, CMD_FIRMWARE_TAG),
        device=_platform_text(cf, CMD_DEVICE_TYPE),
        rate_mode=toc.get_element_by_complete_name(RATE_MODE_PARAM) is not None,
        tumble_switch=toc.get_element_by_complete_name(TUMBLE_SWITCH_PARAM) is not None,
    )


def check_firmware(info: FirmwareInfo, needs_rate_mode: bool) -> tuple[bool, str]:
    """(ok, message) for the preflight's ``firmware`` check; ``needs_rate_mode``: the mission
    has a perch. A missing optional feature is a warning in the message, not a failure."""
    update = "update the firmware (cfclient: Connect > Bootloader)"
    if info.protocol < MIN_PROTOCOL:
        return False, (f"{info.text()}: no supervisor port (protocol {MIN_PROTOCOL} and "
                       f"later), which the e-stop watchdog and crash recovery use; {update}")
    if needs_rate_mode and not info.rate_mode:
        return False, (f"{info.text()}: no rate mode ({RATE_MODE_PARAM} not in the param TOC), "
                       f"which the perch needs; {update}")
    warnings = []
    if not info.tumble_switch:
        warnings.append(f"warning: no {TUMBLE_SWITCH_PARAM} (firmware 2024.10 and later)")
    return True, info.text() + ("; " + "; ".join(warnings) if warnings else "")


def read_tumble_check(cf: Any) -> int | None:
    """The switch's value as cflib read it at connect (cflib fetches every param before
    ``fully_connected``): 1 on, 0 off, None if the firmware has no such param or cflib has no
    value for it."""
    if cf.param.toc.get_element_by_complete_name(TUMBLE_SWITCH_PARAM) is None:
        return None
    try:
        return int(float(cf.param.get_value(TUMBLE_SWITCH_PARAM)))
    except Exception:  # cflib raises a bare Exception for a value it has not read
        return None
