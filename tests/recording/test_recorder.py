"""Acceptance tests of the flight recorder on a synthetic flight: 60 s of log time at
1000 messages/s over every standard topic and three log blocks (state, attitude + ranges,
battery + supervisor), written without sleeping (explicit log times 1 ms apart)."""

from __future__ import annotations

import hashlib
import re
import threading
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from groundstation.recording import FlightLog, Recorder
from groundstation.recording.naming import mission_slug
from groundstation.recording.recorder import RecorderStats
from groundstation.recording.schemas import TOPICS
from groundstation.recording.timebase import stamp
from tests.recording.util import (
    BLOCK_SCHEMAS,
    BLOCK_TOPICS,
    MISSION_NAME,
    MISSION_TEXT,
    RECORDER_TOPIC,
    RawMessage,
    bad_time_fields,
    declare_log_blocks,
    dotted_keys,
    emit,
    read_raw,
    sequence_gaps,
    topic_of,
    validation_errors,
)

SECONDS = 60
N = SECONDS * 1000
FLIGHT_INFO = {"operator": "pytest", "cf_uri": "sim://synthetic", "controller": "adaptive_pd"}
CONTROLLER_YAML = b"kp: [2.0, 2.0, 4.0]\nkd: [1.0, 1.0, 1.5]\n"


@dataclass
class Flight:
    path: Path
    log_dir: Path
    t0_ns: int
    sent: Counter[str]
    refused: int
    stats: RecorderStats
    recorder: Recorder
    summary: Any
    messages: list[RawMessage]


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Flight:
    log_dir = tmp_path_factory.mktemp("flight")
    rec = Recorder(log_dir, MISSION_NAME, flight_info=FLIGHT_INFO, mission_text=MISSION_TEXT)
    rec.start()
    declare_log_blocks(rec)
    rec.add_metadata("cf_params", {"stabilizer.controller": 1, "commander.enHighLevel": 1})
    rec.add_attachment("controller.yaml", "application/yaml", CONTROLLER_YAML)
    t0 = rec.timebase.now_ns()
    sent: Counter[str] = Counter()
    refused = 0
    for k in range(N):
        if emit(rec, k, t0 + k * 1_000_000):
            sent[topic_of(k)] += 1
        else:
            refused += 1
    rec.emergency_stop("end of synthetic flight", "key", latency_ms=4.0)
    sent["/safety/estop"] += 1
    sent["/log"] += 1  # the e-stop's FATAL line
    final = rec.close("landed")
    assert final is not None, rec.stats.error
    summary, messages = read_raw(final)
    return Flight(final, log_dir, t0, sent, refused, rec.stats, rec, summary, messages)


def test_sixty_seconds_at_1000_messages_per_second_are_recorded_without_a_drop(flight: Flight):
    assert flight.refused == 0
    assert flight.stats.dropped == 0
    assert flight.stats.error == ""
    assert flight.stats.unencodable == 0
    assert sum(flight.sent.values()) == N + 2


def test_summary_message_counts_equal_what_was_sent(flight: Flight):
    own = flight.stats.per_topic[RECORDER_TOPIC]  # the recorder's self-reports
    assert own >= 1
    expected = {**flight.sent, RECORDER_TOPIC: own}
    assert set(expected) == set(TOPICS) | set(BLOCK_TOPICS)
    assert flight.summary.statistics.message_count == N + 2 + own == flight.stats.written
    with FlightLog(flight.path) as log:
        assert log.message_counts() == expected
    assert Counter(m.topic for m in flight.messages) == expected


def test_every_channel_has_a_jsonschema_schema_and_json_encoding_but_the_scene(flight: Flight):
    s = flight.summary
    assert len(s.channels) == len(TOPICS) + len(BLOCK_TOPICS)
    with FlightLog(flight.path) as log:
        assert log.topics() == {**TOPICS, **BLOCK_SCHEMAS}
    for ch in s.channels.values():
        assert ch.schema_id != 0 and ch.schema_id in s.schemas, ch.topic
        schema = s.schemas[ch.schema_id]
        if ch.topic == "/scene":  # Foxglove's SDK's own schema
            assert (ch.message_encoding, schema.encoding) == ("protobuf", "protobuf")
        else:
            assert (ch.message_encoding, schema.encoding) == ("json", "jsonschema"), ch.topic


def test_every_message_validates_against_its_channel_schema(flight: Flight):
    assert len(flight.messages) == flight.stats.written
    assert validation_errors(flight.summary, flight.messages) == []


def test_no_json_key_contains_a_dot(flight: Flight):
    offenders = [(m.topic, k) for m in flight.messages if m.topic != "/scene"
                 for k in dotted_keys(m.data)]
    assert offenders[:5] == []


def test_foxglove_timestamps_are_sec_nsec_objects_at_the_log_time(flight: Flight):
    bad = [(m.topic, b) for m in flight.messages if m.schema_name.startswith("foxglove.")
           and m.topic != "/scene" for b in bad_time_fields(m.data)]
    assert bad[:5] == []
    stamped = [m for m in flight.messages if m.schema_name.startswith("foxglove.")
               and m.topic != "/scene"]
    foxglove_topics = [t for t, name in TOPICS.items() if name.startswith("foxglove.")]
    assert len(stamped) == sum(flight.sent[t] for t in foxglove_topics if t != "/scene")
    assert all(m.data["timestamp"] == stamp(m.log_time) for m in stamped)


def test_publish_time_equals_log_time(flight: Flight):
    assert [m.topic for m in flight.messages if m.publish_time != m.log_time] == []
    t = [m.log_time for m in flight.messages if m.topic != RECORDER_TOPIC]
    assert min(t) >= flight.t0_ns
    assert max(t) == flight.t0_ns + (N - 1) * 1_000_000


def test_sequence_numbers_count_1_to_n_per_channel(flight: Flight):
    assert sequence_gaps(flight.messages) == {}
    per_topic_max = Counter()
    for m in flight.messages:
        per_topic_max[m.topic] = max(per_topic_max[m.topic], m.sequence)
    assert per_topic_max["/cf/pose"] == flight.sent["/cf/pose"] == 6000


def test_log_blocks_are_nested_by_group_and_read_back_as_columns(flight: Flight):
    with FlightLog(flight.path) as log:
        state = log.columns("/cf/estimate")
        rangers = log.columns("/cf/rangers")
        batt = log.columns("/cf/battery")
    assert set(state) == {"log_time_ns", "t_cf_ms"} | {
        f"stateEstimate.{n}" for n in ("x", "y", "z", "vx", "vy", "vz")}
    assert set(rangers) == {"log_time_ns", "t_cf_ms"} | {
        f"range.{n}" for n in ("front", "back", "up", "left", "right")}
    assert set(batt) == {"log_time_ns", "t_cf_ms", "pm.vbat", "pm.state", "pm.batteryLevel"}
    assert len(state["stateEstimate.x"]) == 6000 and len(batt["pm.vbat"]) == 600
    assert np.all(np.diff(state["log_time_ns"]) == 10_000_000)  # 100 Hz, 10 ms apart
    assert np.all(np.diff(state["t_cf_ms"]) == 10)
    k = (state["t_cf_ms"] - 12_000).astype(int)  # the mix's t_cf_ms is 12000 + k
    np.testing.assert_allclose(state["stateEstimate.x"], 1.2 * np.sin(0.3 * k / 1000.0))
    first = next(m for m in flight.messages if m.topic == "/cf/rangers").data
    assert set(first) == {"t_cf_ms", "range"}
    assert set(first["range"]) == {"front", "back", "up", "left", "right"}


def test_time_window_query_returns_exactly_the_window(flight: Flight):
    with FlightLog(flight.path) as log:
        window = list(log.messages("/cf/pose", flight.t0_ns + 10**9, flight.t0_ns + 2 * 10**9))
    assert len(window) == 100
    assert all(flight.t0_ns + 10**9 <= s.log_time_ns < flight.t0_ns + 2 * 10**9 for s in window)


def test_flight_metadata_has_id_mission_versions_and_clock_anchor(flight: Flight):
    with FlightLog(flight.path) as log:
        meta = log.metadata()
    f = meta["flight"]
    assert f["flight_id"] == flight.recorder.flight_id and len(f["flight_id"]) >= 8
    assert f["mission"] == MISSION_NAME
    assert f["mission_sha256"] == hashlib.sha256(MISSION_TEXT.encode()).hexdigest()
    for key in ("groundstation", "mcap", "python", "cflib"):
        assert f[key] and f[key] != "not installed", key
    assert f["mcap"] == "1.6.0"
    assert f["clock_wall0_ns"] == str(flight.recorder.timebase.wall0_ns)
    assert f["clock_mono0_ns"] == str(flight.recorder.timebase.mono0_ns)
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", f["start_utc"])
    for key, value in FLIGHT_INFO.items():
        assert f[key] == value
    assert meta["cf_params"] == {"stabilizer.controller": "1", "commander.enHighLevel": "1"}


def test_flight_end_metadata_says_why_and_how_much(flight: Flight):
    with FlightLog(flight.path) as log:
        end = log.metadata()["flight_end"]
    assert end["reason"] == "landed"
    assert end["messages_written"] == str(flight.stats.written)
    assert end["messages_dropped"] == "0"
    assert float(end["duration_s"]) > 0


def test_mission_and_controller_attachments_are_stored(flight: Flight):
    with FlightLog(flight.path) as log:
        att = log.attachments()
    assert att["mission.yaml"] == MISSION_TEXT.encode()
    assert att["controller.yaml"] == CONTROLLER_YAML


def test_file_is_named_utc_start_and_mission_slug_and_no_part_remains(flight: Flight):
    slug = mission_slug(MISSION_NAME)
    assert slug == "perch_fixed_wall_1"
    assert re.fullmatch(rf"\d{{4}}-\d\d-\d\dT\d\d-\d\d-\d\d_{slug}\.mcap", flight.path.name)
    assert flight.path.parent == flight.log_dir
    assert sorted(p.name for p in flight.log_dir.iterdir()) == [flight.path.name]


# -- a full queue ------------------------------------------------------------------------------
def test_a_full_queue_drops_and_counts_without_blocking(tmp_path: Path):
    rec = Recorder(tmp_path, "burst", queue_size=10)
    rec.start()
    t0 = rec.timebase.now_ns()
    accepted = [
        i for i in range(10_000)
        if rec.record("/loop/timing", {"tick": i, "lateness_ms": 0.0, "compute_ms": 0.1},
                      t0 + i * 1000)
    ]
    refused = 10_000 - len(accepted)
    final = rec.close("completed")
    assert refused > 0 and accepted, (refused, len(accepted))
    assert rec.stats.dropped == refused
    assert final is not None and final.exists(), rec.stats.error
    summary, messages = read_raw(final)
    assert summary.statistics.message_count == rec.stats.written
    with FlightLog(final) as log:
        assert log.message_counts()["/loop/timing"] == len(accepted)
        assert log.metadata()["flight_end"]["messages_dropped"] == str(refused)
    assert [m.data["tick"] for m in messages if m.topic == "/loop/timing"] == accepted
    assert sequence_gaps(messages) == {}


def test_a_log_block_declared_while_the_queue_is_full_is_still_recorded(tmp_path: Path):
    # hold the writer thread on its first item, so the queue is full for certain when
    # add_log_block is called and its own queue item is the one refused
    rec = Recorder(tmp_path, "late block", queue_size=3)
    gate = threading.Event()
    handle = rec._handle

    def held(item: tuple) -> None:
        gate.wait(30.0)
        handle(item)

    rec.start()
    rec._handle = held  # type: ignore[method-assign]
    for i in range(100):
        if not rec.log("/log", "info", f"filler {i}"):
            break
    else:
        pytest.fail("the queue never filled")
    [topic] = rec.add_log_block("battery", [("pm.vbat", "float"), ("pm.state", "int8_t")])
    gate.set()
    deadline = time.monotonic() + 10.0
    for i in range(50):
        while not rec.record_log_block("battery", 1000 + i, {"pm.vbat": 4.0, "pm.state": 0}):
            # the queue holds 3: retry until the writer has taken one
            assert time.monotonic() < deadline, f"writer stopped draining: {rec.stats!r}"
            time.sleep(0.001)
    final = rec.close("completed")
    assert final is not None, f"not finished: {rec.stats.error!r}"
    with FlightLog(final) as log:
        assert log.topics()[topic] == "cf.Battery"
        assert log.message_counts()[topic] == 50
