"""The firmware facts in the preflight (groundstation.link.firmware): read from the fake as
from a real Crazyflie, refused where the flight cannot fly safely, warned where optional."""

from __future__ import annotations

from groundstation.link.firmware import FirmwareInfo, check_firmware, read_firmware

CURRENT = FirmwareInfo(protocol=12, release="2025.02", device="Crazyflie 2.1", rate_mode=True,
                       tumble_switch=True)


def test_the_fake_reports_its_release_platform_and_protocol(lockstep):
    scf, _v = lockstep
    info = read_firmware(scf.cf)
    assert info == CURRENT
    assert info.text() == "2025.02 on Crazyflie 2.1, CRTP protocol 12"


def test_a_current_firmware_passes_with_its_facts_as_the_message():
    assert check_firmware(CURRENT, needs_rate_mode=True) == (True, CURRENT.text())


def test_no_supervisor_port_is_refused():
    old = FirmwareInfo(11, "2023.11", "Crazyflie 2.1", True, False)
    ok, message = check_firmware(old, needs_rate_mode=False)
    assert not ok and "e-stop watchdog" in message and "update the firmware" in message
    unknown = FirmwareInfo(-1, None, None, False, False)
    ok, message = check_firmware(unknown, needs_rate_mode=False)
    assert not ok and message.startswith("unknown release on unknown platform")


def test_no_rate_mode_refuses_a_perch_only():
    info = FirmwareInfo(12, "2024.2", "Crazyflie 2.1", False, True)
    assert not check_firmware(info, needs_rate_mode=True)[0]
    assert check_firmware(info, needs_rate_mode=False)[0]


def test_a_missing_tumble_switch_is_a_warning():
    info = FirmwareInfo(12, "2024.2", "Crazyflie 2.1", True, False)
    ok, message = check_firmware(info, needs_rate_mode=True)
    assert ok and "warning: no supervisor.tmblChckEn" in message


def test_the_tumble_switch_is_read_from_cflibs_param_values(lockstep):
    from groundstation.link.firmware import TUMBLE_SWITCH_PARAM, read_tumble_check
    from tests.conftest import set_param_sync

    scf, v = lockstep
    assert read_tumble_check(scf.cf) == 1 and v.supervisor.tumble_check_enabled
    set_param_sync(scf, TUMBLE_SWITCH_PARAM, 0)
    assert read_tumble_check(scf.cf) == 0 and not v.supervisor.tumble_check_enabled
