"""Fault injection and determinism."""

from __future__ import annotations

import random
import struct

import pytest
from cflib.crazyflie.log import LogConfig

import groundstation.sim as gsim
from groundstation.sim import registry
from groundstation.sim.config import from_mapping, parse_sim_uri
from groundstation.sim.crtp.ports import HL_SIZES
from groundstation.sim.firmware import supervisor as sv
from groundstation.sim.vehicle import SimVehicle
from tests.conftest import connected, fly_up_rpyt, unique_uri


def _count_logs(scf, v, seconds: float) -> int:
    lc = LogConfig("loss", 10)
    lc.add_variable("stateEstimate.z")
    got: list = []
    lc.data_received_cb.add_callback(lambda ts, d, c: got.append(ts))
    scf.cf.log.add_config(lc)
    lc.start()
    v.advance(0.1)
    got.clear()
    v.advance(seconds)
    return len(got)


def test_20_percent_downlink_loss_lowers_the_log_rate_and_breaks_nothing():
    uri = unique_uri("speed=lockstep&seed=8&loss_down=0.2")
    with connected(uri) as scf:  # the handshake is never starved by loss
        v = gsim.get_vehicle(uri)
        n = _count_logs(scf, v, 10.0)
        assert 740 <= n <= 860, n
        assert scf.cf.param.get_value("deck.bcFlow2") == "1"
        scf.cf.high_level_commander.takeoff(0.5, 1.5)
        v.advance(3.0)
        assert v.truth().z_m == pytest.approx(0.5, abs=0.1)
    registry.remove(uri)


def test_uplink_loss_drops_setpoints_but_flight_goes_on():
    uri = unique_uri("speed=lockstep&seed=8&loss_up=0.3")
    with connected(uri) as scf:
        v = gsim.get_vehicle(uri)
        fly_up_rpyt(scf, v, 0.8)
        assert v.counters.up_lost > 0
        assert v.supervisor.state == sv.SupervisorState.FLYING
    registry.remove(uri)


def test_latency_delays_setpoints_by_the_configured_time(lockstep):
    scf, v = lockstep
    v.faults.latency_ms = 30
    scf.cf.commander.send_setpoint(0, 0, 0, 0)
    v.advance(0.05)
    scf.cf.commander.send_setpoint(0, 0, 0, 40000)
    v.advance(0.02)
    assert v.active_setpoint.thrust == 0
    v.advance(0.02)
    assert v.active_setpoint.thrust == 40000


def test_blackout_cuts_the_link_and_cflib_reports_it():
    uri = unique_uri("seed=2")
    with connected(uri) as scf:
        v = gsim.get_vehicle(uri)
        lost = []
        scf.cf.connection_lost.add_callback(lambda u, msg: lost.append(msg))
        v.blackout(3.0)
        import time

        deadline = time.time() + 4.0
        while not lost and time.time() < deadline:
            time.sleep(0.05)
        assert lost and "Too many packets lost" in lost[0]
    registry.remove(uri)


def test_sensor_dropouts_give_the_firmware_invalid_codes(lockstep):
    scf, v = lockstep
    fly_up_rpyt(scf, v, 0.5)
    v.faults.tof_dropout = True
    v.faults.flow_dropout = True
    v.advance(0.2)
    assert v.zrange_mm == 8190
    assert v.ranges_mm == [32767] * 5
    assert v.flow[2] == 0 and v.flow[3] == 0


def test_degraded_motor_and_battery_sag(lockstep):
    scf, v = lockstep
    fly_up_rpyt(scf, v, 0.5)
    vbat = v.battery.vbat_v
    v.faults.battery_sag_v = 0.4
    v.faults.motor_index, v.faults.motor_fraction = 2, 0.5
    v.advance(0.1)
    assert v.battery.vbat_v < vbat - 0.3
    per_cmd_n = v.profile.thrust_max_per_motor_n / 65535
    assert v._force_req[1] == pytest.approx(0.5 * v.motor_cmd[1] * per_cmd_n, rel=1e-3)
    assert v._force_req[0] == pytest.approx(v.motor_cmd[0] * per_cmd_n, rel=1e-3)


def _is_valid_command(port: int, channel: int, data: bytes, n_params: int) -> bool:
    """Packets that are well-formed commands (they may legitimately change state)."""
    if port == 2 and channel == 2 and len(data) >= 2:
        return (data[0] | data[1] << 8) < n_params
    if port == 3 and channel == 0:
        return len(data) == 14
    if port == 7:
        return True  # generic setpoints and notify-stop have exact sizes but may be valid
    if port == 8 and channel == 0 and data:
        return len(data) == HL_SIZES.get(data[0], -1)
    if port in (6, 9) and channel == 1 and len(data) == 1:
        return data[0] in (1, 2, 3, 4)
    # queries and arming on ports 9 and 13: replies only, no flight-state change
    return port in (9, 13) and channel in (0, 1) and bool(data)


def test_random_bytes_on_every_port_for_10s_change_nothing_and_crash_nothing():
    uri = unique_uri("speed=lockstep&seed=9")
    rng = random.Random(1234)
    with connected(uri) as scf:
        v = gsim.get_vehicle(uri)
        v.advance(0.5)
        params_before = [p.value for p in v.params.toc.params]
        n_params = len(params_before)
        sent = skipped = 0
        for _ in range(1000):  # 10 s of simulated time, 20 packets per 10 ms
            for _ in range(20):
                port, channel = rng.randrange(16), rng.randrange(4)
                if port == 7:  # generic setpoints: only malformed sizes
                    data = bytes([rng.randrange(256)]) + rng.randbytes(rng.choice([2, 3, 21]))
                else:
                    data = rng.randbytes(rng.randrange(31))
                if _is_valid_command(port, channel, data, n_params) and port != 7:
                    skipped += 1
                    continue
                v.host_packet((port << 4) | (3 << 2) | channel, data)
                sent += 1
            v.advance(0.01)
        assert sent > 15000
        assert v.counters.ignored > 0.5 * sent
        truth = v.truth()
        assert truth.on_floor and abs(truth.x_m) < 1e-9 and abs(truth.y_m) < 1e-9
        assert v.supervisor.state == sv.SupervisorState.READY_TO_FLY
        assert [p.value for p in v.params.toc.params] == params_before
        assert v.motor_cmd == [0, 0, 0, 0]
        # and the link still works
        assert scf.cf.param.get_value("deck.bcMultiranger") == "1"
        fly_up_rpyt(scf, v, 0.5)
        assert v.truth().z_m == pytest.approx(0.5, abs=0.05)
    registry.remove(uri)


def _scripted_flight(seed: int) -> list[tuple]:
    uri = unique_uri(f"speed=lockstep&seed={seed}&gust=0.3")
    trace = []
    with connected(uri) as scf:
        v = gsim.get_vehicle(uri)
        lc = LogConfig("det", 10)
        for name in ("stateEstimate.x", "stateEstimate.z", "range.zrange", "motion.deltaX"):
            lc.add_variable(name)
        logs: list = []
        lc.data_received_cb.add_callback(lambda ts, d, c: logs.append((ts, tuple(d.values()))))
        scf.cf.log.add_config(lc)
        lc.start()
        cf = scf.cf
        cf.commander.send_setpoint(0, 0, 0, 0)
        for i in range(300):
            cf.commander.send_setpoint(3.0 if i > 150 else 0.0, 2.0, 0, 47000 if i < 100 else 44000)
            v.advance(0.01)
            t = v.truth()
            trace.append((t.x_m, t.y_m, t.z_m, t.qw, t.qx, v.est.x, v.est.z))
        lc.stop()
    registry.remove(uri)
    return trace + logs


def test_two_lockstep_runs_with_one_seed_are_identical():
    assert _scripted_flight(11) == _scripted_flight(11)


def test_different_seeds_differ():
    assert _scripted_flight(11) != _scripted_flight(12)


def test_vehicle_without_link_is_deterministic_too():
    def run() -> tuple:
        v = SimVehicle(parse_sim_uri("sim://d?speed=lockstep&seed=4&gust=0.5")[1])
        v.host_packet(0x80, bytes([7, 0]) + struct.pack("<ff?f", 1.0, 0.0, True, 2.0))
        v.advance(4.0)
        t = v.truth()
        return (t.x_m, t.y_m, t.z_m, v.est.x, v.battery.vbat_v)

    assert run() == run()


def test_config_rejects_bad_values_with_the_key_named():
    with pytest.raises(ValueError, match=r"loss_down must be within 0\.\.1"):
        from_mapping({"loss_down": 2})
    with pytest.raises(ValueError, match="unknown vehicle profile 'cf3'"):
        from_mapping({"profile": "cf3"})
    with pytest.raises(ValueError, match="friction must be one of"):
        from_mapping({"friction": "ice"})
    with pytest.raises(ValueError, match="key 'seed' given twice"):
        parse_sim_uri("sim://?seed=1&seed=2")


def test_uri_query_configures_the_vehicle():
    vid, cfg = parse_sim_uri("sim://3?profile=paper&seed=3&loss=0.05&latency_ms=4&wall_x=1.05")
    assert vid == "3"
    assert cfg.profile.name == "paper" and cfg.profile.mass_kg == 0.040
    assert cfg.seed == 3 and cfg.faults.uplink_loss == cfg.faults.downlink_loss == 0.05
    assert cfg.faults.latency_ms == 4 and cfg.scene.wall_x_m == 1.05


def test_config_file_gives_the_same_keys(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text("profile: paper\nfriction: plastic\nwind_x: 0.5\nmotor: '3:0.8'\n")
    cfg = from_mapping({"config": str(path)})
    assert cfg.profile.name == "paper" and cfg.scene.friction.mu_static == 0.35
    assert cfg.scene.wind.mean_mps == (0.5, 0.0, 0.0)
    assert cfg.faults.motor_scales() == (1.0, 1.0, 0.8, 1.0)


def test_link_loss_decisions_do_not_depend_on_the_order_packets_arrive_in():
    """Same seed, same packets at the same sim time, two arrival orders: the same packets are
    lost (the host's threads interleave packets differently from run to run; a sequential
    RNG made a lossy lockstep flight differ from one process to the next)."""
    packets = [struct.pack("<fffH", 0.0, float(k), 0.0, 10000 + k) for k in range(200)]
    lost = []
    for order in (packets, list(reversed(packets))):
        v = SimVehicle(parse_sim_uri("sim://o?speed=lockstep&seed=5&loss_up=0.5")[1])
        dropped = set()
        for p in order:
            before = v.counters.up_lost
            v.host_packet(0x30, p)  # commander port, channel 0: a setpoint
            if v.counters.up_lost > before:
                dropped.add(p)
        lost.append(dropped)
    assert lost[0] == lost[1]
    assert 60 < len(lost[0]) < 140  # about half
    # a different seed loses different packets
    v = SimVehicle(parse_sim_uri("sim://o?speed=lockstep&seed=6&loss_up=0.5")[1])
    other = set()
    for p in packets:
        before = v.counters.up_lost
        v.host_packet(0x30, p)
        if v.counters.up_lost > before:
            other.add(p)
    assert other != lost[0]


def test_a_link_draw_is_the_blake2b_of_its_key_and_its_count_in_the_millisecond():
    """The draw's definition (docs/fake-crazyflie.md, link faults), spelled out: a repeat of
    the same packet in the same millisecond counts up, a new millisecond starts again."""
    import hashlib
    import struct

    from groundstation.sim.faults import Faults
    from groundstation.sim.link_draws import LinkDraws

    def expected(direction: int, hdr: int, data: bytes, now_ms: int, n: int) -> float:
        key = struct.pack("<qBqB", 5, direction, now_ms, hdr & 0xFF) + data
        key += n.to_bytes(4, "little")
        digest = hashlib.blake2b(key, digest_size=8).digest()
        return int.from_bytes(digest, "little") / 2.0**64

    draws = LinkDraws(5, Faults())
    data = b"\x01\x02\x03"
    assert draws.draw(2, 0x52, data, 7) == expected(2, 0x52, data, 7, 0)
    assert draws.draw(2, 0x52, data, 7) == expected(2, 0x52, data, 7, 1)
    assert draws.draw(0, 0x30, b"", 7) == expected(0, 0x30, b"", 7, 0)
    assert draws.draw(2, 0x52, data, 8) == expected(2, 0x52, data, 8, 0)
