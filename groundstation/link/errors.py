"""Why a link to a Crazyflie cannot open, in one line that names the cause and the fix.

cflib reports a failed connection as free text (often with a traceback appended) and logs the
traceback too; a user sees 200 lines and cannot tell a missing dongle from a switched-off
drone. :func:`check_uri` refuses what no driver can open (bad input: exit 2, before anything
connects); :func:`probe_hardware` looks for the Crazyradio or the USB Crazyflie before cflib
does (a missing dongle or a udev permission problem in well under a second);
:func:`classify` turns cflib's failure text into a :class:`LinkProblem` and says whether a
retry can help (a lost packet during the TOC download can; a missing dongle cannot).
:func:`quiet_cflib` keeps cflib's own log off the terminal unless asked for (``--verbose``).
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from typing import Any

from groundstation.errors import EXIT_BAD_INPUT, EXIT_FAILED

KNOWN_SCHEMES = ("sim", "radio", "usb", "udp", "tcp", "serial", "prrt")
"""URI schemes with a driver: the fake's, and cflib's (radio, usb, udp, tcp, serial, prrt)."""
CRAZYRADIO_USB_ID = (0x1915, 0x7777)
"""Crazyradio PA and Crazyradio 2.0 (vendor, product), as cflib's driver looks for them."""
CRAZYFLIE_USB_ID = (0x0483, 0x5740)
"""A Crazyflie plugged in by USB."""
RADIO_URI = re.compile(r"radio://[^/?]+(/\d{1,3}(/(250K|1M|2M)(/[0-9a-fA-F]{1,10})?)?)?/?(\?.*)?")
"""What cflib's radio driver parses: dongle (index or serial), channel, data rate, address."""
UDEV_RULES_FILE = "/etc/udev/rules.d/99-bitcraze.rules"
UDEV_FIX = (f"give your user access: the Bitcraze udev rule in {UDEV_RULES_FILE} "
            "(README, the hardware guide), `sudo usermod -a -G plugdev $USER`, log in again, "
            "then unplug and replug")
PERMISSION_PATTERNS = re.compile(
    r"access denied|insufficient permissions|errno 13|permission denied|no langid",
    re.IGNORECASE)
"""What pyusb/libusb say when the device is there but this user may not open it (``no langid``
is pyusb's error reading a string descriptor without permission)."""


@dataclass(frozen=True)
class LinkProblem:
    """One reason a link failed. ``retry``: whether another attempt can succeed."""

    cause: str
    fix: str
    retry: bool = False
    exit_code: int = EXIT_FAILED

    def line(self) -> str:
        return f"{self.cause}; {self.fix}" if self.fix else self.cause


def scheme(uri: str) -> str:
    return uri.partition("://")[0].lower() if "://" in uri else ""


def check_uri(uri: str) -> LinkProblem | None:
    """A URI no driver can open (bad input, exit 2), or None."""
    s = scheme(uri)
    if s in KNOWN_SCHEMES:
        if s == "radio" and not RADIO_URI.fullmatch(uri):
            return LinkProblem(f"{uri}: not a radio URI",
                               "expected radio://DONGLE/CHANNEL/RATE/ADDRESS, e.g. "
                               "radio://0/80/2M/E7E7E7E7E7", exit_code=EXIT_BAD_INPUT)
        return None
    known = ", ".join(f"{k}://" for k in KNOWN_SCHEMES)
    return LinkProblem(f"{uri}: unknown URI scheme" if s else f"{uri!r} is not a URI",
                       f"use one of {known} (e.g. sim:// for the fake, "
                       "radio://0/80/2M/E7E7E7E7E7 for a Crazyradio)", exit_code=EXIT_BAD_INPUT)


def _usb_devices(vendor_product: tuple[int, int]) -> list[Any]:
    import libusb_package
    import usb.core

    found = usb.core.find(idVendor=vendor_product[0], idProduct=vendor_product[1],
                          find_all=True, backend=libusb_package.get_libusb1_backend())
    return list(found or [])


def probe_hardware(uri: str) -> LinkProblem | None:
    """For ``radio://`` and ``usb://``: the dongle (or the Crazyflie on USB) is plugged in and
    this user may open it; else the problem. Other URIs: None (nothing to probe)."""
    s = scheme(uri)
    if s not in ("radio", "usb"):
        return None
    ident = CRAZYRADIO_USB_ID if s == "radio" else CRAZYFLIE_USB_ID
    what = "Crazyradio" if s == "radio" else "Crazyflie on USB"
    try:
        devices = _usb_devices(ident)
    except Exception as exc:  # no libusb on this machine, or a USB stack error
        if PERMISSION_PATTERNS.search(str(exc)):
            return LinkProblem(f"the {what} cannot be opened ({exc})", UDEV_FIX)
        return LinkProblem(f"USB is not usable here ({exc})",
                           "install libusb (apt install libusb-1.0-0)")
    if not devices:
        return no_device(uri)
    try:
        devices[0].serial_number  # noqa: B018 - a string descriptor: needs the permission
    except Exception as exc:  # pyusb: ValueError "no langid", USBError errno 13
        if PERMISSION_PATTERNS.search(str(exc)):
            return LinkProblem(f"the {what} is plugged in but this user may not open it", UDEV_FIX)
        return LinkProblem(f"the {what} does not answer over USB ({exc})",
                           "unplug it and plug it in again")
    return None


def no_device(uri: str) -> LinkProblem:
    if scheme(uri) == "radio":
        return LinkProblem("no Crazyradio found (no USB device 1915:7777)",
                           "plug in the Crazyradio PA or 2.0 (`lsusb` lists it), or fly the "
                           "fake with --uri sim://")
    return LinkProblem("no Crazyflie on USB (no USB device 0483:5740)",
                       "connect it with a data cable and switch it on, or use radio://")


def classify(uri: str, message: str) -> LinkProblem:
    """cflib's ``connection_failed`` text (or our timeout text) → the problem."""
    first = message.strip().splitlines()[0] if message.strip() else "no reason given"
    text = message.lower()
    if "no driver found or malformed uri" in text:
        return check_uri(uri) or LinkProblem(f"{uri}: no cflib driver accepts this URI",
                                             "check its form (README)",
                                             exit_code=EXIT_BAD_INPUT)
    if PERMISSION_PATTERNS.search(message):
        return LinkProblem("the USB device is there but this user may not open it", UDEV_FIX)
    if "cannot find a crazyradio" in text or "cannot find crazyradio" in text \
            or "cannot find radio with serial" in text:
        return no_device("radio://")
    if "could not open usb" in text:
        return no_device("usb://")
    if "too many packets lost" in text and scheme(uri) == "radio":
        return LinkProblem(f"no answer from a Crazyflie at {uri}",
                           "switch it on, and check the channel, data rate and address in the "
                           "URI (cfclient's Connect > Configure 2.x shows them)")
    if "connection refused" in text:
        return LinkProblem(f"nothing listens at {uri} (connection refused)",
                           "start `groundstation sim` (or the server) on that host and port")
    if "no answer within" in text:
        hint = {"radio": "is the Crazyflie on, in range, with this channel and address?",
                "udp": "is `groundstation sim` (or the server) running on that port?",
                "usb": "is the Crazyflie on?"}.get(scheme(uri), "is the Crazyflie on?")
        return LinkProblem(f"{uri}: {first}", hint, retry=True)
    detail = next((ln.strip() for ln in message.splitlines()[1:]
                   if ln.strip().startswith("Exception:")), "")
    first = first.removeprefix("Couldn't load link driver: ")
    return LinkProblem(f"{uri}: {first}" + (f" ({detail})" if detail else ""),
                       "run with --verbose for cflib's log", retry=True)


def quiet_cflib(verbose: bool) -> None:
    """cflib's log (tracebacks of expected failures among it) only with ``verbose``."""
    level = logging.INFO if verbose else logging.CRITICAL + 1
    logging.getLogger("cflib").setLevel(level)
    if verbose and not logging.getLogger().handlers:
        logging.basicConfig(format="%(levelname)s %(name)s: %(message)s")
