"""Log blocks: rates, timestamps, and the firmware's failure modes."""

from __future__ import annotations

import itertools
import struct
import threading
import time

import pytest
from cflib.crazyflie.log import LogConfig
from cflib.crtp.crtpstack import CRTPPacket

from groundstation.sim import registry
from groundstation.sim.crtp.log_service import E2BIG, EEXIST, ENOENT, ENOMEM
from tests.conftest import connected, unique_uri


def _collect(scf, names: list[str], period_ms: int = 10) -> tuple[LogConfig, list]:
    lc = LogConfig("t", period_ms)
    for n in names:
        lc.add_variable(n)
    got: list = []
    lc.data_received_cb.add_callback(lambda ts, data, conf: got.append((ts, data)))
    scf.cf.log.add_config(lc)
    lc.start()
    return lc, got


def _check_rate_and_timestamps(got: list, seconds: float) -> None:
    rate = len(got) / seconds
    assert 97 <= rate <= 103, f"{rate:.1f} packets/s"
    stamps = [ts for ts, _ in got]
    steps = {b - a for a, b in itertools.pairwise(stamps)}
    assert steps == {10}, f"timestamp steps {sorted(steps)[:5]}"


def test_100hz_block_delivers_100_packets_per_second_in_real_time():
    uri = unique_uri()
    with connected(uri) as scf:
        lc, got = _collect(scf, ["stateEstimate.z", "range.zrange", "pm.vbat"])
        time.sleep(0.3)
        got.clear()
        t0 = time.perf_counter()
        time.sleep(3.0)
        n = len(got)
        elapsed = time.perf_counter() - t0
        lc.stop()
    rate = n / elapsed
    assert 97 <= rate <= 103, f"{rate:.1f} packets/s"
    registry.remove(uri)


def test_100hz_block_over_udp_delivers_100_packets_per_second(udp_sim):
    with connected(udp_sim) as scf:
        lc, got = _collect(scf, ["stateEstimate.x", "motion.deltaX"])
        time.sleep(0.3)
        start = len(got)
        t0 = time.perf_counter()
        time.sleep(3.0)
        rate = (len(got) - start) / (time.perf_counter() - t0)
        lc.stop()
        lc.delete()
    assert 97 <= rate <= 103, f"{rate:.1f} packets/s"


def test_lockstep_rate_and_24bit_timestamps_are_exact(lockstep):
    scf, v = lockstep
    _, got = _collect(scf, ["stateEstimate.x", "stateEstimate.y", "acc.z"])
    v.advance(0.1)
    got.clear()
    v.advance(10.0)
    _check_rate_and_timestamps(got, 10.0)
    assert all(0 <= ts < 2**24 for ts, _ in got)


def test_timestamps_wrap_at_24_bits(lockstep):
    _, v = lockstep
    v.now_ms = 2**24 - 25
    v.log.control(bytes([6, 200, 7, 0, 0]), v.now_ms)  # a float variable
    v.log.control(bytes([3, 200, 1]), v.now_ms)
    packets = []
    for _ in range(40):
        v.now_ms += 1
        packets += v.log.due(v.now_ms)
    stamps = [int.from_bytes(p[1:4], "little") for p in packets]
    assert stamps[0] > 2**24 - 20 and stamps[-1] < 20


def _raw_log_control(scf, data: bytes) -> bytes:
    event = threading.Event()
    replies: list[bytes] = []

    def cb(pk: CRTPPacket) -> None:
        if pk.channel == 1 and pk.data[0] == data[0] and pk.data[1] == data[1]:
            replies.append(bytes(pk.data))
            event.set()

    scf.cf.add_port_callback(5, cb)
    pk = CRTPPacket()
    pk.set_header(5, 1)
    pk.data = data
    scf.cf.send_packet(pk)
    assert event.wait(2.0)
    scf.cf.remove_port_callback(5, cb)
    return replies[0]


def _create(block_id: int, var_ids: list[int], type_code: int = 7) -> bytes:
    body = b"".join(struct.pack("<BH", type_code, i) for i in var_ids)
    return bytes([6, block_id]) + body


def test_oversized_block_fails_with_e2big(lockstep):
    scf, _ = lockstep
    reply = _raw_log_control(scf, _create(90, list(range(7))))  # 7 floats = 28 bytes
    assert reply == bytes([6, 90, E2BIG])


def test_unknown_variable_fails_with_enoent(lockstep):
    scf, v = lockstep
    reply = _raw_log_control(scf, _create(91, [len(v.log.toc.vars) + 5]))
    assert reply == bytes([6, 91, ENOENT])
    lc = LogConfig("bad", 10)
    lc.add_variable("nosuch.var")
    with pytest.raises(KeyError):
        scf.cf.log.add_config(lc)


def test_seventeenth_block_fails_with_enomem_and_duplicate_id_with_eexist(lockstep):
    scf, _ = lockstep
    for i in range(16):
        assert _raw_log_control(scf, _create(100 + i, [0]))[2] == 0
    assert _raw_log_control(scf, _create(150, [0])) == bytes([6, 150, ENOMEM])
    assert _raw_log_control(scf, _create(100, [0])) == bytes([6, 100, EEXIST])


def test_too_many_ops_in_total_fail_with_enomem(lockstep):
    scf, _v = lockstep
    for i in range(9):  # 9 blocks × 13 uint16 = 117 ops (create 9 + append 4 each)
        assert _raw_log_control(scf, _create(60 + i, [0] * 9, type_code=2))[2] == 0
        append = bytes([7, 60 + i]) + struct.pack("<BH", 2, 0) * 4
        assert _raw_log_control(scf, append)[2] == 0
    assert _raw_log_control(scf, _create(70, [0] * 9, type_code=2))[2] == 0  # 126
    append = bytes([7, 70]) + struct.pack("<BH", 2, 0) * 3  # 129 > 128
    assert _raw_log_control(scf, append) == bytes([7, 70, ENOMEM])


def test_values_are_converted_to_the_requested_type(lockstep):
    _, v = lockstep
    idx = v.log.toc.by_name["pm.vbat"]
    v.log.control(bytes([6, 5]) + struct.pack("<BH", 2, idx), v.now_ms)  # fetch as uint16
    v.log.control(bytes([3, 5, 1]), v.now_ms)
    v.now_ms += 10
    (packet,) = v.log.due(v.now_ms)
    assert struct.unpack("<H", packet[4:6])[0] == int(v.battery.vbat_v)
    assert len(packet) == 6


def test_stop_and_reset_stop_the_data(lockstep):
    scf, v = lockstep
    lc, got = _collect(scf, ["stateEstimate.z"])
    v.advance(0.5)
    lc.stop()
    v.advance(0.1)
    n = len(got)
    v.advance(0.5)
    assert len(got) == n
