"""Why a link cannot open, in one line with the fix: the URI check, the USB probe and the
classification of cflib's failure texts (groundstation.link.errors)."""

from __future__ import annotations

import logging

import pytest

from groundstation.errors import EXIT_BAD_INPUT, EXIT_FAILED
from groundstation.link import errors
from groundstation.link.errors import check_uri, classify, probe_hardware

RADIO = "radio://0/80/2M/E7E7E7E7E7"


@pytest.mark.parametrize("uri", ["sim://", "sim://a?seed=1", RADIO, "radio://0/80",
                                 "radio://0/80/2M", "radio://0/80/250K/E7E7E7E701",
                                 "usb://0", "udp://127.0.0.1:19850", "tcp://10.0.0.2:5000"])
def test_uris_a_driver_takes_pass(uri):
    assert check_uri(uri) is None


@pytest.mark.parametrize("uri", ["foo://bar", "bar", "radio://0/eighty/2M", "radio://"])
def test_bad_uris_are_bad_input_naming_the_uri_and_the_fix(uri):
    problem = check_uri(uri)
    assert problem is not None and problem.exit_code == EXIT_BAD_INPUT and not problem.retry
    assert uri in problem.line() and "radio://0/80/2M/E7E7E7E7E7" in problem.line()
    assert "\n" not in problem.line()


PERMISSION_TEXTS = [
    "Couldn't load link driver: [Errno 13] Access denied (insufficient permissions)\n\n"
    "Traceback (most recent call last):\n  ...",
    "Couldn't load link driver: The device has no langid (permission issue, no string "
    "descriptors supported or device error)",
]


@pytest.mark.parametrize("text", PERMISSION_TEXTS)
def test_a_forbidden_dongle_names_the_udev_rule(text):
    problem = classify(RADIO, text)
    assert not problem.retry and problem.exit_code == EXIT_FAILED
    assert "udev" in problem.line() and "plugdev" in problem.line()


@pytest.mark.parametrize("text, retry, words", [
    ("Couldn't load link driver: Cannot find a Crazyradio Dongle\n\nTraceback ...", False,
     ["no Crazyradio found", "plug in"]),
    ("Couldn't load link driver: Could not open usb://0\n\nTraceback", False,
     ["no Crazyflie on USB"]),
    ("Too many packets lost", False, ["no answer from a Crazyflie", "switch it on",
                                      "address"]),
    ("Error communicating with the Crazyflie\nException:[Errno 111] Connection refused\n\n"
     "Traceback", False, ["nothing listens", "groundstation sim"]),
    ("no answer within 10 s", True, ["no answer within 10 s"]),
    ("Something odd\nException: boom\n\nTraceback", True, ["Something odd", "boom",
                                                          "--verbose"]),
])
def test_cflibs_failure_texts_become_one_line_with_the_fix(text, retry, words):
    problem = classify(RADIO, text)
    line = problem.line()
    assert problem.retry is retry
    assert "\n" not in line and "Traceback" not in line
    for word in words:
        assert word in line, line


def test_a_malformed_uri_from_cflib_is_bad_input():
    problem = classify("foo://bar", "No driver found or malformed URI: foo://bar")
    assert problem.exit_code == EXIT_BAD_INPUT and not problem.retry


class _Device:
    def __init__(self, error: Exception | None = None):
        self._error = error

    @property
    def serial_number(self) -> str:
        if self._error is not None:
            raise self._error
        return "E7E7E7E7E7"


def test_the_probe_finds_no_dongle_on_this_machine_in_well_under_a_second():
    import time

    t0 = time.perf_counter()
    problem = probe_hardware(RADIO)
    took = time.perf_counter() - t0
    if problem is None:
        pytest.skip("a Crazyradio is plugged in here")
    assert "no Crazyradio found" in problem.line() and not problem.retry
    assert took < 2.0


def test_the_probe_tells_a_missing_dongle_from_a_forbidden_one(monkeypatch):
    monkeypatch.setattr(errors, "_usb_devices", lambda _id: [])
    assert "no Crazyradio found" in probe_hardware(RADIO).line()
    assert "no Crazyflie on USB" in probe_hardware("usb://0").line()
    no_langid = ValueError("The device has no langid (permission issue, no string "
                           "descriptors supported or device error)")
    monkeypatch.setattr(errors, "_usb_devices", lambda _id: [_Device(no_langid)])
    line = probe_hardware(RADIO).line()
    assert "plugged in but this user may not open it" in line and "udev" in line
    monkeypatch.setattr(errors, "_usb_devices", lambda _id: [_Device()])
    assert probe_hardware(RADIO) is None
    assert probe_hardware("udp://127.0.0.1:1") is None and probe_hardware("sim://") is None


def test_cflibs_log_is_quiet_unless_verbose():
    errors.quiet_cflib(False)
    assert not logging.getLogger("cflib.crazyflie").isEnabledFor(logging.CRITICAL)
    errors.quiet_cflib(True)
    assert logging.getLogger("cflib.crazyflie").isEnabledFor(logging.INFO)
    errors.quiet_cflib(False)
