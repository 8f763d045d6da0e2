"""The log planner: compressed and FP16 representations, bin packing, budget, decoding, and
the fake's storage→fetch conversions that the plan relies on."""

from __future__ import annotations

import math
import struct
import time
from collections import defaultdict

import pytest
from cflib.crazyflie.log import LogConfig

from groundstation.link.log_plan import (
    FLIGHT_NEEDS,
    LogPlanError,
    Need,
    fp16_step,
    plan_for,
    plan_logs,
)
from tests.conftest import fly_up_rpyt

# the fake's log TOC, as cflib reads it (name → C type), for the variables the tests touch
FAKE_TOC = {
    **{f"stateEstimate.{a}": "float" for a in ("x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az",
                                                "roll", "pitch", "yaw")},
    **{f"stateEstimateZ.{a}": "int16_t" for a in ("x", "y", "z", "vx", "vy", "vz", "ax", "ay",
                                                   "az", "rateRoll", "ratePitch", "rateYaw")},
    **{f"gyro.{a}": "float" for a in "xyz"},
    **{f"acc.{a}": "float" for a in "xyz"},
    **{f"range.{n}": "uint16_t" for n in ("front", "back", "up", "left", "right", "zrange")},
    "motion.deltaX": "int16_t", "motion.deltaY": "int16_t", "motion.squal": "uint8_t",
    "supervisor.info": "uint16_t", "radio.rssi": "uint8_t",
    **{f"kalman.varP{a}": "float" for a in "XYZ"},
    "pm.vbat": "float", "pm.state": "int8_t", "pm.batteryLevel": "uint8_t",
    "pid_rate.roll_outI": "float", "pid_rate.pitch_outI": "float", "controller.yaw": "float",
}


def test_flight_needs_fit_in_three_blocks_at_210_packets_per_second():
    plan = plan_logs(FLIGHT_NEEDS, FAKE_TOC)
    assert [(b.name, b.period_ms, b.size_bytes) for b in plan.blocks] == [
        ("p10_0", 10, 26), ("p10_1", 10, 17), ("p100_0", 100, 23)]
    assert plan.packets_per_s == 210 <= 400
    assert all(b.size_bytes <= 26 for b in plan.blocks)
    assert set(plan.need_names) == {n.name for n in FLIGHT_NEEDS}


def test_without_absorbing_slow_blocks_the_plan_needs_237_packets_per_second():
    plan = plan_logs(FLIGHT_NEEDS, FAKE_TOC, absorb=False)
    assert [b.period_ms for b in plan.blocks] == [10, 10, 40, 100, 500]
    assert plan.packets_per_s == 237


def test_each_need_gets_the_cheapest_representation_that_meets_its_resolution():
    packed = plan_logs(FLIGHT_NEEDS, FAKE_TOC).packed
    assert (packed["stateEstimate.x"].toc_name, packed["stateEstimate.x"].fetch_as) == (
        "stateEstimateZ.x", "int16_t")
    assert packed["stateEstimate.vz"].toc_name == "stateEstimateZ.vz"
    assert packed["gyro.y"].toc_name == "stateEstimateZ.ratePitch"
    for name in ("stateEstimate.roll", "stateEstimate.yaw", "acc.z", "kalman.varPX", "pm.vbat"):
        assert packed[name].fetch_as == "FP16", name
    assert packed["range.front"].fetch_as == "uint16_t"
    assert packed["supervisor.info"].fetch_as == "uint16_t"


def test_fp16_is_refused_where_its_step_is_coarser_than_the_resolution():
    # position to 1 mm over 10 m: FP16 steps 7.8 mm there, so without stateEstimateZ: float
    toc = {k: v for k, v in FAKE_TOC.items() if not k.startswith("stateEstimateZ")}
    packed = plan_logs([Need("stateEstimate.x", 10, 0.001, 10.0),
                        Need("stateEstimate.roll", 10, 0.1, 90.0)], toc).packed
    assert packed["stateEstimate.x"].fetch_as == "float"
    assert packed["stateEstimate.roll"].fetch_as == "FP16"
    assert fp16_step(10.0) == 2**-7 and fp16_step(90.0) == 2**-4 and fp16_step(1e-9) == 2**-24


def test_without_a_resolution_or_a_range_the_variable_travels_as_stored():
    packed = plan_logs([Need("stateEstimate.x", 10), Need("pm.vbat", 500, 0.01)], FAKE_TOC).packed
    assert packed["stateEstimate.x"].fetch_as == "float"
    assert packed["pm.vbat"].fetch_as == "float"


def test_compressed_range_is_respected():
    # int16 mm spans ±32.767 m
    packed = plan_logs([Need("stateEstimate.x", 10, 0.001, 40.0)], FAKE_TOC).packed
    assert packed["stateEstimate.x"].fetch_as == "float"


def test_a_missing_variable_gives_one_line_naming_it():
    with pytest.raises(LogPlanError) as info:
        plan_logs([*FLIGHT_NEEDS, Need("motion.bogus", 10)], FAKE_TOC)
    msg = str(info.value)
    assert "\n" not in msg and "motion.bogus" in msg
    assert msg == "log plan: motion.bogus is not in the Crazyflie's log TOC"


def test_a_missing_variable_whose_substitute_does_not_fit_says_why():
    toc = {k: v for k, v in FAKE_TOC.items() if k != "stateEstimate.x"}
    with pytest.raises(LogPlanError, match=r"^log plan: stateEstimate\.x is not in .*"
                                           r"stateEstimateZ\.x steps 0\.001 > 0\.0001\)$"):
        plan_logs([Need("stateEstimate.x", 10, 0.0001, 5.0)], toc)
    # with a coarse enough resolution the compressed variable alone suffices
    plan = plan_logs([Need("stateEstimate.x", 10, 0.001, 5.0)], toc)
    assert plan.packed["stateEstimate.x"].toc_name == "stateEstimateZ.x"


def test_an_optional_variable_missing_from_the_toc_is_skipped():
    toc = {k: v for k, v in FAKE_TOC.items() if k != "radio.rssi"}
    plan = plan_logs(FLIGHT_NEEDS, toc)
    assert plan.skipped == ("radio.rssi",)
    assert "radio.rssi" not in plan.need_names


def test_exceeding_the_packet_budget_is_one_line_with_the_figure():
    with pytest.raises(LogPlanError) as info:
        plan_logs(FLIGHT_NEEDS, FAKE_TOC, budget_packets_per_s=150)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("log plan: 210 packets/s exceeds the budget of 150 packets/s")


def test_more_than_16_blocks_is_refused():
    toc = {f"g.v{i}": "float" for i in range(100)}
    needs = [Need(f"g.v{i}", 10 * (1 + i // 6)) for i in range(100)]  # 6 floats a period
    with pytest.raises(LogPlanError, match=r"^log plan: 17 blocks needed, the firmware allows 16$"):
        plan_logs(needs, toc, budget_packets_per_s=math.inf)


def test_bad_periods_are_refused_with_the_variable_named():
    with pytest.raises(LogPlanError, match=r"stateEstimate\.x period 15 ms"):
        plan_logs([Need("stateEstimate.x", 15)], FAKE_TOC)


def test_duplicate_needs_merge_to_the_fastest_and_finest():
    plan = plan_logs([Need("pm.vbat", 500, 0.01, 4.5), Need("pm.vbat", 100, 0.1, 4.5)], FAKE_TOC)
    assert [(b.period_ms, b.variables) for b in plan.blocks] == [(100, [("pm.vbat", "FP16")])]


def test_the_decoder_returns_the_needs_names_in_their_units():
    plan = plan_logs(FLIGHT_NEEDS, FAKE_TOC)
    out = plan.decode({"stateEstimateZ.x": 1234, "stateEstimateZ.vz": -50,
                       "stateEstimateZ.ratePitch": 1000, "stateEstimate.roll": 12.5,
                       "supervisor.info": 0x020E, "unknown.var": 3})
    assert out["stateEstimate.x"] == pytest.approx(1.234)
    assert out["stateEstimate.vz"] == pytest.approx(-0.05)
    assert out["gyro.y"] == pytest.approx(-math.degrees(1.0))  # legacy sign undone
    assert out["stateEstimate.roll"] == 12.5
    assert out["supervisor.info"] == 0x020E and isinstance(out["supervisor.info"], int)
    assert "unknown.var" not in out


def test_a_block_decodes_its_sample_as_the_plan_does_in_packet_order():
    """``Block.decode`` (cflib's receive thread, every packet) against ``LogPlan.decode``
    (each item's ``Packed.decode``): the same values and types, in packet order; a sample
    missing a variable gives the others."""
    plan = plan_logs(FLIGHT_NEEDS, FAKE_TOC)
    for b in plan.blocks:
        sample = {p.toc_name: (7 if p.fetch_as.startswith(("int", "uint")) else 0.25) * (i + 1)
                  for i, p in enumerate(b.items)}
        out = b.decode(sample)
        ref = plan.decode(sample)
        assert list(out) == [p.need for p in b.items]
        assert [(v, type(v)) for v in out.values()] == [(ref[n], type(ref[n])) for n in out]
        first = b.items[0].toc_name
        partial = b.decode({k: v for k, v in sample.items() if k != first})
        assert list(partial) == [p.need for p in b.items[1:]]


def test_log_configs_and_recorder_blocks_follow_the_plan():
    plan = plan_logs(FLIGHT_NEEDS, FAKE_TOC)
    configs = plan.to_log_configs()
    assert [(lc.name, lc.period_in_ms) for lc in configs] == [
        (b.name, b.period_ms) for b in plan.blocks]
    assert [(v.name, v.fetch_as_string) for v in configs[0].variables] == plan.blocks[0].variables
    raw = plan.telemetry_blocks()
    assert raw[0].variables[0] == ("stateEstimateZ.x", "int16_t")
    assert [b.size_bytes for b in raw] == [26, 17, 23]
    decoded = plan.telemetry_blocks(decoded=True)
    assert decoded[0].variables[0] == ("stateEstimate.x", "float")
    assert ("range.front", "uint16_t") in decoded[2].variables


def test_the_plan_is_deterministic():
    assert plan_logs(FLIGHT_NEEDS, FAKE_TOC) == plan_logs(list(FLIGHT_NEEDS), dict(FAKE_TOC))


# -- on the fake -----------------------------------------------------------------------------
def _start(scf, v, configs: list[LogConfig]) -> dict[str, dict[int, dict]]:
    """Start the configs; samples by block name, then CF timestamp.

    The fake answers log commands as they arrive, so the blocks are first waited for in
    wall time with the simulated clock still: each block's period starts at its start
    command's simulated millisecond, and cflib sends the starts from its own thread. Waited
    for by advancing the clock (the fallback), a loaded machine spread the starts over
    several milliseconds and the blocks shared no timestamp (a fresh-clone CI run)."""
    got: dict[str, dict[int, dict]] = defaultdict(dict)
    for lc in configs:
        lc.data_received_cb.add_callback(
            lambda ts, data, conf: got[conf.name].__setitem__(ts, dict(data)))
        scf.cf.log.add_config(lc)
        lc.start()
    deadline = time.monotonic() + 5.0
    while not all(lc.started for lc in configs) and time.monotonic() < deadline:
        time.sleep(0.002)
    for _ in range(200):
        if all(lc.started for lc in configs):
            break
        v.advance(0.001)
    assert all(lc.started for lc in configs), [lc.name for lc in configs if not lc.started]
    return got


def _firmware_fp16(x: float) -> float:
    """log.c single2half, then IEEE half decoding (what cflib's '<e' does)."""
    (bits,) = struct.unpack("<I", struct.pack("<f", x))
    s, e = bits >> 31, (bits >> 23) & 0xFF
    if e > 127 + 15:
        h = 0xFC00 if s else 0x7C00
    elif e < 127 - 15:
        h = 0
    else:
        h = (s << 15) | ((e - 127 + 15) << 10)
        h += ((bits >> 13) & 0x3FF) + ((bits >> 12) & 1)
    return struct.unpack("<e", struct.pack("<H", h))[0]


def test_the_fake_converts_storage_to_fetch_types_as_the_firmware_does(lockstep):
    scf, v = lockstep
    fly_up_rpyt(scf, v, 0.8)
    names = ["stateEstimate.z", "stateEstimate.pitch", "acc.z", "pm.vbat", "gyro.x"]
    blocks = {}
    for fetch in ("float", "FP16", "int16_t", "int8_t"):
        lc = LogConfig(f"as_{fetch}", 10)
        for n in names:
            lc.add_variable(n, fetch)
        blocks[fetch] = lc
    comp = LogConfig("compressed", 10)
    for n in ("stateEstimateZ.z", "stateEstimateZ.rateRoll"):
        comp.add_variable(n)
    got = _start(scf, v, [*blocks.values(), comp])
    for i in range(100):  # a wobble, so values change
        scf.cf.commander.send_setpoint(3 * math.sin(i / 7), 2, 0, v.profile.hover_thrust_cmd)
        v.advance(0.01)
    stamps = sorted(set.intersection(*(set(got[lc.name]) for lc in [*blocks.values(), comp])))
    assert len(stamps) >= 90
    for ts in stamps:
        f = got["as_float"][ts]
        for n in names:
            x = f[n]
            # FP16: correctly rounded, so within a half step of the firmware's (ties may round
            # either way); below 2⁻¹⁴ the firmware flushes (error ≤ 2⁻¹⁵), the fake does not
            half_step = fp16_step(abs(x)) / 2
            assert abs(got["as_FP16"][ts][n] - x) <= half_step, n
            firmware_tol = 2 * half_step if abs(x) >= 2**-14 else 2**-15
            assert abs(got["as_FP16"][ts][n] - _firmware_fp16(x)) <= firmware_tol, n
            # ints: C truncation toward zero, then the low bytes (wrap)
            assert got["as_int16_t"][ts][n] == struct.unpack("<h", struct.pack(
                "<H", int(x) & 0xFFFF))[0], n
            assert got["as_int8_t"][ts][n] == struct.unpack("<b", bytes([int(x) & 0xFF]))[0], n
        assert got["compressed"][ts]["stateEstimateZ.z"] == int(f["stateEstimate.z"] * 1000)
        assert abs(got["compressed"][ts]["stateEstimateZ.rateRoll"]
                   - math.radians(f["gyro.x"]) * 1000) < 1.0


def test_decoded_values_match_the_float_variables_within_their_resolution(lockstep):
    scf, v = lockstep
    plan = plan_for(scf.cf)
    assert plan.packets_per_s <= 400 and all(b.size_bytes <= 26 for b in plan.blocks)
    floats = [n.name for n in FLIGHT_NEEDS
              if plan.packed[n.name].kind != "native" and n.resolution is not None]
    refs = []
    for k in range(0, len(floats), 6):
        lc = LogConfig(f"ref{k // 6}", 10)
        for n in floats[k:k + 6]:
            lc.add_variable(n, "float")
        refs.append(lc)
    got = _start(scf, v, plan.to_log_configs() + refs)
    fly_up_rpyt(scf, v, 1.0)
    for i in range(150):  # move around: pitch, roll, yaw rate
        scf.cf.commander.send_setpoint(4 * math.sin(i / 9), 5 * math.cos(i / 11), 30,
                                       v.profile.hover_thrust_cmd)
        v.advance(0.01)
    resolution = {n.name: n.resolution for n in FLIGHT_NEEDS}
    checked = 0
    worst: dict[str, float] = defaultdict(float)
    for ts in got["ref0"]:
        ref = {}
        for lc in refs:
            ref.update(got[lc.name].get(ts, {}))
        decoded = {}
        for b in plan.blocks:
            decoded.update(plan.decode(got[b.name].get(ts, {})))
        for n in floats:
            if n in ref and n in decoded:
                err = abs(decoded[n] - ref[n])
                worst[n] = max(worst[n], err)
                assert err <= resolution[n], (n, decoded[n], ref[n])
                checked += 1
    assert checked > 1000 * len(floats) // 10
    assert set(worst) == set(floats)
    # the flight really moved the values the representations quantise
    assert max(abs(s["stateEstimate.z"]) for s in got["ref0"].values()) > 0.9


def test_each_block_decodes_its_own_sample_and_declares_what_the_recorder_gets():
    plan = plan_logs(FLIGHT_NEEDS, FAKE_TOC)
    pairs = plan.log_configs()
    assert [lc.name for lc, _ in pairs] == [b.name for b in plan.blocks]
    _, decode = pairs[0]
    out = decode({"stateEstimateZ.z": 500, "stateEstimate.roll": 1.5, "range.front": 9})
    assert out == {"stateEstimate.z": pytest.approx(0.5), "stateEstimate.roll": 1.5}
    assert plan.blocks[0].record_variables()[0] == ("stateEstimate.x", "float")
    assert [n for n, _ in plan.blocks[2].record_variables()][:2] == ["range.front", "range.back"]
