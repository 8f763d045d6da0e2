"""The names clients read, over real cflib in lockstep: cfclient's tabs and bundled log
configurations, cflib's examples; what the values follow; what a write changes."""

from __future__ import annotations

import json
import threading
from collections.abc import Iterator
from pathlib import Path

import cfclient
import pytest
from cflib.crazyflie.log import LogConfig
from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

import groundstation.sim as gsim
from groundstation.sim import inner_loop as il
from groundstation.sim import registry
from groundstation.sim.decks import DECK_DRIVERS, MOUNTED
from tests.conftest import connected, fly_up_rpyt, set_param_sync, unique_uri

CFCLIENT_PARAMS = {
    # the flight tab, its assisted modes, "Take off", the About box
    "deck.bcFlow", "deck.bcFlow2", "deck.bcZRanger", "deck.bcZRanger2", "deck.bcLighthouse4",
    "deck.bcLoco", "deck.bcDWM1000", "commander.enHighLevel", "flightmode.althold",
    "imu_sensors.BMP3XX", "firmware.revision0", "firmware.revision1", "firmware.modified",
    # the LED-ring tab, the console tab's buttons
    "deck.bcLedRing", "ring.effect", "ring.neffect", "ring.headlightEnable", "system.taskDump",
    "system.assertInfo", "system.storageStats", "health.startPropTest", "health.startBatTest",
    # the tuning tab's sliders
    *(f"{g}.{a}_{k}" for g in ("pid_rate", "pid_attitude") for a in ("roll", "pitch", "yaw")
      for k in ("kp", "ki", "kd")),
    *(f"posCtlPid.{a}{k}" for a in "xyz" for k in ("Kp", "Ki", "Kd")), "posCtlPid.thrustBase",
    *(f"velCtlPid.v{a}{k}" for a in "xyz" for k in ("Kp", "Ki", "Kd")), "velCtlPid.vxKFF",
    "velCtlPid.vyKFF",
}
CFCLIENT_LOGS = {"pm.vbat", "pm.state", "stabilizer.thrust", "motor.m1", "motor.m4",
                 "sys.canfly", "supervisor.info", "stateEstimate.x", "stateEstimate.yaw"}
CFLIB_EXAMPLES = {"stabilizer.roll", "stabilizer.pitch", "stabilizer.yaw", "kalman.varPX",
                  "kalman.varPY", "kalman.varPZ", "range.front", "range.zrange",
                  "motion.deltaX", "acc.z", "gyro.z", "baro.asl", "stateEstimate.vz"}


def _bundled_log_config_names() -> set[str]:
    """Every variable of cfclient's bundled log configurations (it adds them all on connect
    and drops a configuration with a name missing from the TOC)."""
    root = Path(cfclient.module_path) / "configs" / "log"
    names = set()
    for path in root.rglob("*.json"):
        block = json.loads(path.read_text())["logconfig"]["logblock"]
        names |= {var["name"] for var in block["variables"]}
    return names


@pytest.fixture(scope="module")
def link() -> Iterator[tuple[SyncCrazyflie, gsim.SimVehicle]]:
    uri = unique_uri("speed=lockstep&seed=4")
    with connected(uri) as scf:
        scf.wait_for_params()
        yield scf, gsim.get_vehicle(uri)
    registry.remove(uri)


LOG_TYPE_NAMES = {1: "LOG_UINT8", 2: "LOG_UINT16", 3: "LOG_UINT32", 4: "LOG_INT8",
                  5: "LOG_INT16", 6: "LOG_INT32", 7: "LOG_FLOAT", 8: "LOG_FP16"}
PARAM_TYPE_NAMES = {0x08: "PARAM_UINT8", 0x09: "PARAM_UINT16", 0x0A: "PARAM_UINT32",
                    0x00: "PARAM_INT8", 0x01: "PARAM_INT16", 0x02: "PARAM_INT32",
                    0x06: "PARAM_FLOAT"}
NOT_IN_THE_DOCUMENTATION = {"sound.ratio"}
"""In the 2025 firmware's sound_cf2.c, gone from the later firmware cfclient documents."""


def test_every_name_has_the_firmwares_type_and_flags(link):
    """Against the firmware's log and param documentation that cfclient ships (its
    parameter tab shows it): every entry outside ``sim`` exists with the same type, and the
    params with the same read-only, persistent and core flags."""
    _, v = link
    doc = json.loads((Path(cfclient.module_path) / "resources" / "log_param_doc.json").read_text())

    def entry(kind: str, group: str, name: str) -> dict | None:
        return doc[kind].get(group, {}).get("variables", {}).get(name)

    wrong = []
    for var in v.log.toc.vars:
        e = entry("logs", var.group, var.name)
        if var.group != "sim" and (e is None or e["type"] != LOG_TYPE_NAMES[var.type_code]):
            wrong.append((var.full_name, LOG_TYPE_NAMES[var.type_code], e and e["type"]))
    for p in v.params.toc.params:
        if p.group == "sim" or p.full_name in NOT_IN_THE_DOCUMENTATION:
            continue
        e = entry("params", p.group, p.name)
        flags = [PARAM_TYPE_NAMES[p.type_code]] + ["PARAM_RONLY"] * p.readonly + [
            "PARAM_PERSISTENT"] * p.persistent
        if e is None or sorted(flags) != sorted(f.strip() for f in e["type"].split(",")):
            wrong.append((p.full_name, flags, e and e["type"]))
        elif e["core"] != p.core:
            wrong.append((p.full_name, "core" if p.core else "not core", e["core"]))
    assert wrong == []


def _log_names(scf: SyncCrazyflie) -> set[str]:
    return {f"{g}.{n}" for g, names in scf.cf.log.toc.toc.items() for n in names}


def test_the_deck_group_lists_every_driver_of_the_build(link):
    scf, _ = link
    decks = {k: int(v) for k, v in scf.cf.param.values["deck"].items()}
    assert decks == {d.param: int(d.param in MOUNTED) for d in DECK_DRIVERS}
    assert all(scf.cf.param.toc.get_element("deck", d).access == 1 for d in decks)  # read-only


def test_what_cfclient_and_cflib_examples_read_is_there(link):
    scf, _ = link
    params = {f"{g}.{n}" for g, names in scf.cf.param.toc.toc.items() for n in names}
    assert CFCLIENT_PARAMS - params == set()
    tuning = [n for n in CFCLIENT_PARAMS if n.startswith(("pid_", "posCtlPid.", "velCtlPid."))]
    toc = scf.cf.param.toc
    assert [n for n in tuning if not toc.get_element_by_complete_name(n).is_persistent()] == []
    wanted = CFCLIENT_LOGS | CFLIB_EXAMPLES | _bundled_log_config_names()
    assert len(wanted) > 40
    assert wanted - _log_names(scf) == set()


def _read(scf: SyncCrazyflie, v: gsim.SimVehicle, names: list[str]) -> dict[str, float]:
    got: dict[str, float] = {}
    done = threading.Event()
    lc = LogConfig("names", 10)
    for n in names:
        lc.add_variable(n)

    def cb(_ts, data, _lc):
        got.update(data)
        done.set()

    lc.data_received_cb.add_callback(cb)
    scf.cf.log.add_config(lc)
    lc.start()
    for _ in range(100):  # cflib starts the block once the create is acknowledged
        v.advance(0.01)
        if done.wait(0.01):
            break
    assert done.is_set()
    lc.stop()
    lc.delete()
    return got


def test_the_client_logs_follow_the_vehicle(link):
    scf, v = link
    fly_up_rpyt(scf, v, 0.5)
    scf.cf.commander.send_position_setpoint(0.0, 0.0, 0.5, 0.0)
    v.advance(0.2)
    got = _read(scf, v, ["posCtl.targetZ", "baro.asl", "controller.cmd_thrust",
                         "controller.rollRate", "controller.actuatorThrust"])
    ctl = v.controller
    assert got["posCtl.targetZ"] == pytest.approx(0.5)
    assert got["baro.asl"] == pytest.approx(v.truth().z_m, abs=0.02)
    assert got["controller.cmd_thrust"] == pytest.approx(ctl.out_thrust, rel=0.2)
    assert got["controller.actuatorThrust"] > 20000
    assert abs(got["controller.rollRate"]) < 100
    scf.cf.commander.send_stop_setpoint()


def test_a_gain_written_by_a_client_reaches_the_controller_and_a_reboot_restores_it(link):
    scf, v = link
    default = il.DEFAULT_GAINS[il.PID_ROLL_RATE][0]
    assert float(scf.cf.param.get_value("pid_rate.roll_kp")) == default
    set_param_sync(scf, "pid_rate.roll_kp", 200.0)
    set_param_sync(scf, "posCtlPid.zKp", 1.5)
    assert v.controller.gains[il.PID_ROLL_RATE, 0] == 200.0
    assert v.controller.pid_z.kp == 1.5
    v.set_param("sim.reboot", 1)
    v.advance(0.01)
    assert v.controller.gains[il.PID_ROLL_RATE, 0] == default
    assert float(scf.cf.param.get_value("pid_rate.roll_kp")) == default


def test_the_console_buttons_answer_on_the_console(link):
    scf, v = link
    lines: list[str] = []
    scf.cf.console.receivedChar.add_callback(lines.append)
    for name in ("system.taskDump", "health.startPropTest", "velCtlPid.vxKFF"):
        set_param_sync(scf, name, 1)
    v.advance(0.05)
    text = "".join(lines)
    assert "task dump" in text and "propeller test is not simulated" in text
    assert "velCtlPid.vxKFF = 1 is kept but has no effect" in text


def _sync(call, name: str):
    """Run one of cflib's persistent-param calls and wait for its callback's value."""
    got: list = []
    done = threading.Event()
    call(name, lambda _name, value: (got.append(value), done.set()))
    assert done.wait(2.0), f"no answer for {name}"
    return got[0]


def test_persistent_params_store_survive_a_reboot_and_clear(link):
    scf, v = link
    param = scf.cf.param
    name = "pid_attitude.roll_kp"
    default = il.DEFAULT_GAINS[il.PID_ROLL][0]
    assert param.toc.get_element_by_complete_name(name).is_persistent()
    assert not param.toc.get_element_by_complete_name("stabilizer.estimator").is_persistent()
    set_param_sync(scf, name, 7.5)
    assert _sync(param.persistent_store, name) is True
    state = _sync(param.persistent_get_state, name)
    assert (state.is_stored, state.default_value, state.stored_value) == (True, default, 7.5)
    v.set_param("sim.reboot", 1)  # the stored value is the value at boot
    v.advance(0.01)
    assert v.controller.gains[il.PID_ROLL, 0] == 7.5
    assert float(param.get_value(name)) == 7.5
    assert _sync(param.persistent_clear, name) is True
    assert _sync(param.persistent_get_state, name).is_stored is False
    v.set_param("sim.reboot", 1)
    v.advance(0.01)
    assert v.controller.gains[il.PID_ROLL, 0] == default
