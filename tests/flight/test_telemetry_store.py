"""Telemetry store and Crazyflie-time mapping."""

from __future__ import annotations

from groundstation.flight.clock import VirtualClock
from groundstation.flight.telemetry_store import CF_TIME_WRAP_MS, CfTimeMap, TelemetryStore


def test_cf_time_unwraps_the_24_bit_millisecond_counter():
    m = CfTimeMap()
    assert m.observe(CF_TIME_WRAP_MS - 10, 0) == CF_TIME_WRAP_MS - 10
    assert m.observe(5, 15_000_000) == CF_TIME_WRAP_MS + 5


def test_the_fastest_packet_anchors_the_host_mapping():
    m = CfTimeMap()
    m.observe(1000, 1_000_000_000 + 8_000_000)  # arrived 8 ms after it was taken
    m.observe(1010, 1_010_000_000 + 2_000_000)  # 2 ms
    m.observe(1020, 1_020_000_000 + 5_000_000)
    assert m.to_host_ns(1020) == 1_020_000_000 + 2_000_000


def test_snapshot_is_a_copy_with_ages_on_the_given_clock():
    clock = VirtualClock(lambda s: None)
    store = TelemetryStore(clock.now_ns)
    store.on_block("state", 100, {"stateEstimate.x": 1.0})
    clock.sleep_until_ns(30_000_000)
    snap = store.snapshot()
    store.on_block("state", 110, {"stateEstimate.x": 2.0})
    assert snap.values["stateEstimate.x"] == 1.0
    assert snap.age_of_ms("stateEstimate.x") == 30.0
    assert snap.age_of_ms("nothing") == float("inf")
    assert store.snapshot().stamps["state"].count == 2


def test_the_variable_to_block_map_follows_new_names_and_old_snapshots_keep_theirs():
    store = TelemetryStore(lambda: 0)
    store.on_block("state", 100, {"stateEstimate.x": 1.0})
    first = store.snapshot()
    store.on_block("state", 110, {"stateEstimate.x": 2.0, "stateEstimate.y": 0.5})
    store.on_block("power", 110, {"pm.vbat": 3.9})
    snap = store.snapshot()
    assert first.blocks_of == {"stateEstimate.x": "state"}
    assert snap.blocks_of == {"stateEstimate.x": "state", "stateEstimate.y": "state",
                              "pm.vbat": "power"}
    assert snap.age_of_ms("pm.vbat") == 0.0
