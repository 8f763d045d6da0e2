"""Connection, TOC, params and platform services, over sim:// and udp:// with real cflib."""

from __future__ import annotations

import struct
import threading
import time

import pytest
from cflib.crazyflie import Crazyflie
from cflib.crtp.crtpstack import CRTPPacket

import groundstation.sim as gsim
from groundstation.sim import registry
from tests.conftest import connected, unique_uri

REQUIRED_LOG = [
    *(
        f"stateEstimate.{n}"
        for n in ["x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "roll", "pitch", "yaw"]
    ),
    *(f"stateEstimate.{n}" for n in ["qx", "qy", "qz", "qw"]),
    "stateEstimateZ.x", "stateEstimateZ.quat", "stabilizer.roll", "stabilizer.pitch",
    "stabilizer.yaw", "stabilizer.thrust",
    *(f"range.{n}" for n in ["front", "back", "up", "left", "right", "zrange"]),
    *(f"motion.{n}" for n in ["deltaX", "deltaY", "squal", "motion", "shutter"]),
    "acc.x", "acc.y", "acc.z", "gyro.x", "gyro.y", "gyro.z",
    "pm.vbat", "pm.vbatMV", "pm.state", "pm.batteryLevel", "supervisor.info", "radio.rssi",
    "kalman.varPX", "kalman.varPY", "kalman.varPZ", "ctrltarget.x", "ctrltarget.thrust",
    "motor.m1", "motor.m2", "motor.m3", "motor.m4",
]
REQUIRED_PARAMS = [
    "deck.bcFlow2", "deck.bcZRanger2", "deck.bcMultiranger", "kalman.resetEstimation",
    "stabilizer.estimator", "stabilizer.controller", "stabilizer.stop", "flightmode.althold",
    "flightmode.stabModePitch", "pm.lowVoltage", "pm.criticalLowVoltage",
    "supervisor.tmblChckEn", "firmware.revision0", "sim.reboot", "sim.lossDown",
]


def _timed_connect(uri: str, cache: str | None) -> float:
    t0 = time.perf_counter()
    with connected(uri, cache):
        return time.perf_counter() - t0


@pytest.mark.parametrize("use_cache", [False, True])
def test_sim_reaches_fully_connected_in_under_1s(tmp_path, use_cache):
    uri = unique_uri()
    cache = str(tmp_path) if use_cache else None
    if use_cache:
        _timed_connect(uri, cache)  # fills the cache
        assert list(tmp_path.glob("*.json")), "cflib wrote no TOC cache"
    assert _timed_connect(uri, cache) < 1.0
    registry.remove(uri)


@pytest.mark.parametrize("use_cache", [False, True])
def test_udp_reaches_fully_connected_in_under_1s(udp_sim, tmp_path, use_cache):
    cache = str(tmp_path) if use_cache else None
    if use_cache:
        _timed_connect(udp_sim, cache)
    assert _timed_connect(udp_sim, cache) < 1.0


def test_log_and_param_crcs_differ_and_tocs_hold_the_firmware_names(lockstep):
    scf, v = lockstep
    assert v.log.toc.crc != v.params.toc.crc
    log_toc = scf.cf.log.toc
    for name in REQUIRED_LOG:
        group, var = name.split(".")
        assert log_toc.get_element(group, var) is not None, name
    assert log_toc.get_element("pm", "state").ctype == "int8_t"
    assert log_toc.get_element("range", "front").ctype == "uint16_t"
    assert log_toc.get_element("motion", "deltaX").ctype == "int16_t"
    for name in REQUIRED_PARAMS:
        group, var = name.split(".")
        assert scf.cf.param.toc.get_element(group, var) is not None, name


def test_decks_are_reported_present(lockstep):
    scf, _ = lockstep
    assert scf.cf.param.get_value("deck.bcFlow2") == "1"
    assert scf.cf.param.get_value("deck.bcZRanger2") == "1"
    assert scf.cf.param.get_value("deck.bcMultiranger") == "1"


def test_param_write_is_applied_and_echoed_with_update_callback(lockstep):
    scf, v = lockstep
    seen = []
    done = threading.Event()

    def cb(name: str, value: str) -> None:
        seen.append((name, value))
        if abs(float(value) - 3.3) < 1e-6:
            done.set()

    scf.cf.param.add_update_callback(group="pm", name="lowVoltage", cb=cb)
    scf.cf.param.set_value("pm.lowVoltage", 3.3)
    assert done.wait(2.0)
    assert seen[-1][0] == "pm.lowVoltage"
    assert float(seen[-1][1]) == pytest.approx(3.3, abs=1e-6)
    assert v.get_param("pm.lowVoltage") == pytest.approx(3.3, abs=1e-6)


def test_read_only_param_is_refused_by_cflib(lockstep):
    scf, _ = lockstep
    with pytest.raises(AttributeError):
        scf.cf.param.set_value("deck.bcFlow2", 0)


def test_sim_side_param_change_pushes_value_updated(lockstep):
    scf, v = lockstep
    done = threading.Event()
    scf.cf.param.add_update_callback(group="sim", name="windX", cb=lambda n, val: done.set())
    v.set_param("sim.windX", 0.7)
    assert done.wait(2.0)
    assert float(scf.cf.param.get_value("sim.windX")) == pytest.approx(0.7, abs=1e-6)
    assert v.scene.wind.mean_mps[0] == pytest.approx(0.7, abs=1e-6)


def _request(scf, v, port: int, channel: int, data: bytes, reply_port: int) -> bytes:
    got: list[bytes] = []
    event = threading.Event()

    def cb(pk: CRTPPacket) -> None:
        if pk.channel == channel:
            got.append(bytes(pk.data))
            event.set()

    scf.cf.add_port_callback(reply_port, cb)
    pk = CRTPPacket()
    pk.set_header(port, channel)
    pk.data = data
    scf.cf.send_packet(pk)
    assert event.wait(2.0), f"no reply on port {reply_port}"
    scf.cf.remove_port_callback(reply_port, cb)
    return got[0]


def test_platform_reports_protocol_12_firmware_and_device_type(lockstep):
    scf, v = lockstep
    assert scf.cf.platform.get_protocol_version() == 12
    assert _request(scf, v, 13, 1, b"\x01", 13)[1:] == b"2025.02"
    assert _request(scf, v, 13, 1, b"\x02", 13)[1:] == b"Crazyflie 2.1"


def test_supervisor_bitfield_on_the_ground_is_armed_and_can_fly(lockstep):
    scf, v = lockstep
    reply = _request(scf, v, 9, 0, b"\x0c", 9)
    assert reply[0] == 0x8C
    bits = struct.unpack("<H", reply[1:3])[0]
    assert bits == v.supervisor_bits() == 0x020E
    assert scf.cf.supervisor.can_fly and not scf.cf.supervisor.is_flying


def test_link_echo_answers_cflib_latency_pings():
    uri = unique_uri()
    with connected(uri) as scf:
        deadline = time.time() + 3.0
        while time.time() < deadline and scf.cf.link_statistics.latency.latency == 0:
            time.sleep(0.05)
        assert 0 < scf.cf.link_statistics.latency.latency < 50
    registry.remove(uri)


def test_link_statistics_arrive_through_the_driver_callback():
    uri = unique_uri()
    quality = []
    with connected(uri) as scf:
        scf.cf.link_statistics.link_quality_updated.add_callback(quality.append)
        time.sleep(0.5)
    assert quality and quality[-1] == pytest.approx(100.0)
    registry.remove(uri)


def test_unknown_sim_uri_key_fails_the_connection_with_a_clear_message():
    cf = Crazyflie()
    failed = []
    cf.connection_failed.add_callback(lambda uri, msg: failed.append(msg))
    cf.open_link("sim://bad?wal_x=2")
    assert failed and "unknown key 'wal_x'" in failed[0]


def test_scan_lists_the_sim_driver():
    import cflib.crtp

    assert ["sim://0", "simulated Crazyflie 2.1"] in cflib.crtp.scan_interfaces()
    assert gsim.SimDriver in cflib.crtp.CLASSES


def test_console_text_reaches_cflib_when_the_supervisor_locks(lockstep):
    scf, v = lockstep
    text: list[str] = []
    scf.cf.console.receivedChar.add_callback(text.append)
    scf.cf.supervisor.send_emergency_stop()
    v.advance(0.02)
    assert "SUP: locked: emergency stop request" in "".join(text)


def test_set_by_name_writes_a_param_without_the_toc_id(lockstep):
    scf, v = lockstep
    scf.cf.param.set_value_raw("pm.lowVoltage", 0x06, 3.1)  # float type code
    v.advance(0.01)
    deadline = time.time() + 2.0
    while time.time() < deadline and abs(v.get_param("pm.lowVoltage") - 3.1) > 1e-6:
        time.sleep(0.01)
    assert v.get_param("pm.lowVoltage") == pytest.approx(3.1, abs=1e-6)
