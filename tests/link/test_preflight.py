"""Pre-flight checks on the fake through real cflib: each problem fails with one clear line,
and nothing waits without a timeout."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest

import groundstation.sim as gsim
from groundstation.link.log_plan import FLIGHT_NEEDS, Need, plan_logs, toc_lookup
from groundstation.link.preflight import (
    DECK_FIX,
    check_battery,
    check_decks,
    check_mission,
    check_supervisor,
    preflight,
)
from groundstation.mission.loader import load
from groundstation.mission.model import Transmission
from groundstation.sim import registry
from tests.conftest import connected, unique_uri

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
NAMES = ["decks", "firmware", "telemetry", "log budget", "battery", "supervisor", "hover thrust",
         "perch tilt", "setpoint watchdog", "geofence"]


@pytest.fixture(scope="module")
def hover():
    return load(MISSIONS / "hover.yaml")


@pytest.fixture(scope="module")
def perch():
    return load(MISSIONS / "perch_fixed.yaml")


def _vehicle(query: str = ""):
    uri = unique_uri("speed=lockstep&seed=1" + (f"&{query}" if query else ""))
    return uri


def _failures(report) -> list[str]:
    return [line for line in report.lines() if line.startswith("FAIL")]


def test_a_ready_vehicle_passes_every_check(lockstep, hover):
    scf, v = lockstep
    report = preflight(scf.cf, hover, pump=lambda: v.advance(0.01))
    assert report.ok, report.lines()
    assert [c.name for c in report.checks] == NAMES
    assert all(line.startswith("ok ") and "\n" not in line for line in report.lines())
    assert report.plan is not None and report.plan.packets_per_s == 210
    assert report.readings["supervisor.info"] == 0x020E
    assert 3.9 < report.readings["pm.vbat"] < 4.25


def test_the_perch_mission_passes_on_the_fake(lockstep, perch):
    scf, v = lockstep
    report = preflight(scf.cf, perch, pump=lambda: v.advance(0.01))
    assert report.ok, report.lines()
    tilt = next(c for c in report.checks if c.name == "perch tilt")
    assert "57.3° < the 60° tumble limit" in tilt.message


def test_a_low_battery_fails_preflight_with_one_line(hover):
    uri = _vehicle("battery_sag_v=1.2")
    with connected(uri) as scf:
        v = gsim.get_vehicle(uri)
        report = preflight(scf.cf, hover, pump=lambda: v.advance(0.01))
    registry.remove(uri)
    fails = _failures(report)
    assert len(fails) == 1, report.lines()
    assert fails[0].startswith("FAIL battery: 2.9")
    assert fails[0].endswith("V is not above the mission's minimum 3.3 V (safety.min_battery_v)")


def test_a_missing_deck_fails_preflight_with_one_line(lockstep, hover):
    scf, v = lockstep
    v.set_param("deck.bcMultiranger", 0)  # sim-side: the deck was not detected at boot
    for _ in range(100):
        if scf.cf.param.get_value("deck.bcMultiranger") == "0":
            break
        v.advance(0.01)
    report = preflight(scf.cf, hover, pump=lambda: v.advance(0.01))
    assert _failures(report) == [
        "FAIL decks: Multi-ranger deck not detected (deck.bcMultiranger = 0); " + DECK_FIX]


def test_deck_check_from_param_values():
    assert check_decks({"deck.bcFlow2": "1", "deck.bcMultiranger": "1"}).ok
    both = check_decks({"deck.bcFlow2": "0", "deck.bcMultiranger": None})
    assert not both.ok
    assert both.line() == ("FAIL decks: Flow deck v2 not detected (deck.bcFlow2 = 0); "
                           "Multi-ranger deck unknown (deck.bcMultiranger not in the param TOC); "
                           + DECK_FIX)


def test_decks_are_skipped_when_not_required(lockstep, hover):
    scf, v = lockstep
    v.set_param("deck.bcFlow2", 0)
    v.advance(0.05)
    report = preflight(scf.cf, hover, require_decks=False, pump=lambda: v.advance(0.01))
    assert report.ok and "decks" not in [c.name for c in report.checks]


def test_a_variable_missing_from_the_toc_fails_with_one_line_naming_it(lockstep, hover):
    scf, v = lockstep
    report = preflight(scf.cf, hover, needs=[*FLIGHT_NEEDS, Need("motion.bogus", 10)],
                       pump=lambda: v.advance(0.01))
    assert _failures(report) == [
        "FAIL telemetry: motion.bogus is not in the Crazyflie's log TOC"]
    assert report.plan is None


def test_a_supplied_plan_over_the_budget_fails_the_budget_check(lockstep, hover):
    scf, v = lockstep
    plan = plan_logs(FLIGHT_NEEDS, toc_lookup(scf.cf))
    report = preflight(scf.cf, hover, plan, budget_packets_per_s=200,
                       pump=lambda: v.advance(0.01))
    assert _failures(report) == ["FAIL log budget: 210 packets/s, over the 200 packets/s budget"]


def test_a_supplied_plan_for_another_firmware_fails_the_telemetry_check(lockstep, hover):
    scf, v = lockstep
    toc = {"other.var": "float"}
    plan = plan_logs([Need("other.var", 10)], toc)
    report = preflight(scf.cf, hover, plan, pump=lambda: v.advance(0.01))
    assert _failures(report) == ["FAIL telemetry: other.var is not in the Crazyflie's log TOC"]


def test_a_locked_vehicle_fails_the_supervisor_check(lockstep, hover):
    scf, v = lockstep
    scf.cf.supervisor.send_emergency_stop()
    v.advance(0.1)
    report = preflight(scf.cf, hover, pump=lambda: v.advance(0.01))
    fails = _failures(report)
    assert len(fails) == 1 and fails[0].startswith("FAIL supervisor: the Crazyflie is locked "
                                                   "(supervisor.info 0x"), fails
    assert fails[0].endswith("); reboot it")


def test_supervisor_bits():
    assert check_supervisor(0x020E).ok
    assert check_supervisor(0x0044).message == ("the Crazyflie is locked (supervisor.info 0x0044);"
                                                " reboot it")
    assert "tumbled and locked" in check_supervisor(0x0064).message
    assert not check_supervisor(None).ok


def test_nothing_waits_forever_when_no_telemetry_arrives(lockstep, hover):
    scf, _ = lockstep  # lockstep and no pump: the clock never moves, no sample ever comes
    t0 = time.monotonic()
    report = preflight(scf.cf, hover, timeout_s=0.3)
    assert time.monotonic() - t0 < 1.5
    assert [line.split(":")[0] for line in _failures(report)] == [
        "FAIL battery", "FAIL supervisor", "FAIL geofence"]
    assert all("within 0.3 s" in line for line in _failures(report))


def test_supplied_readings_need_no_telemetry(lockstep, hover):
    scf, _ = lockstep
    report = preflight(scf.cf, hover, battery_v=3.1, supervisor_info=0x020E,
                       position_m=(0.0, 0.0, 0.0), timeout_s=0.3)
    assert _failures(report) == [
        "FAIL battery: 3.10 V is not above the mission's minimum 3.3 V (safety.min_battery_v)"]


def test_preflight_on_a_real_time_vehicle_needs_no_pump(hover):
    uri = unique_uri("seed=1")
    with connected(uri) as scf:
        report = preflight(scf.cf, hover)
    registry.remove(uri)
    assert report.ok, report.lines()


# -- the mission against the vehicle (pure) --------------------------------------------------
def _only_failure(mission, position=(0.0, 0.0, 0.0)) -> str:
    fails = [c.line() for c in check_mission(mission, position) if not c.ok]
    assert len(fails) == 1, fails
    return fails[0]


def test_the_shipped_missions_are_valid_for_the_vehicle(hover, perch):
    for m in (hover, perch, load(MISSIONS / "perch_pose_change.yaml")):
        assert all(c.ok for c in check_mission(m, (0.0, 0.0, 0.0))), m.name


def test_a_vehicle_too_heavy_for_the_thrust_cap_fails(hover):
    vehicle = hover.vehicle.model_copy(update={"mass_kg": 0.040})
    heavy = hover.model_copy(update={"vehicle": vehicle})
    assert _only_failure(heavy) == ("FAIL hover thrust: m·g 0.392 N is 89% of the 0.439 N thrust "
                                    "cap (limit 85%, vehicle.mass_kg 0.04)")


def test_a_perch_at_the_tumble_limit_fails(perch):
    steps = tuple(s.model_copy(update={"theta_d_rad": math.radians(60.0)}) if s.kind == "perch"
                  else s for s in perch.steps)
    line = _only_failure(perch.model_copy(update={"steps": steps}))
    assert line.startswith("FAIL perch tilt: steps[") and line.endswith(
        "θ_d 60.0° reaches the 60° tumble limit")


def test_an_event_interval_beyond_the_watchdog_fails(hover):
    slow = hover.model_copy(update={"transmission": Transmission.model_construct(
        mode="event", threshold=0.5, max_interval_s=0.6)})  # past what a file may say
    assert _only_failure(slow) == ("FAIL setpoint watchdog: transmission.max_interval_s 0.6 s is "
                                   "not below the firmware's 0.5 s watchdog")


def test_a_takeoff_point_outside_the_geofence_fails(hover):
    assert _only_failure(hover, (1.2, 0.0, 0.0)).startswith(
        "FAIL geofence: takeoff point (1.20, 0.00, 0.00) m is outside the geofence x [-1.0, 1.0]")
    # an estimate a little below the floor is still a takeoff from the floor
    assert all(c.ok for c in check_mission(hover, (0.0, 0.0, -0.02)))


def test_battery_check_figures():
    assert check_battery(3.8, 3.3).ok
    assert not check_battery(3.3, 3.3).ok
    assert not check_battery(float("nan"), 3.3).ok
