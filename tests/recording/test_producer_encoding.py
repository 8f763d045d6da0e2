"""The producers encode (``groundstation.recording.encoder``): what they queue is bytes, a
payload orjson cannot encode is that message lost and counted, never its neighbours, and a
payload changed after it was recorded is recorded as it was."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from groundstation.recording import FlightLog, Recorder


def test_an_unencodable_payload_is_counted_lost_and_its_batch_neighbours_are_written(
        tmp_path: Path):
    rec = Recorder(tmp_path, "unencodable")
    rec.start()
    t = rec.timebase.now_ns()
    assert not rec.record("/loop/timing", {"tick": np.float64(1.0)}, t)  # not JSON to orjson
    rec.record_batch(t + 1, [("/loop/timing", {"tick": 2}), ("/reference", {"x": object()}),
                             ("/loop/timing", {"tick": 3})])
    payload = {"tick": 4}
    assert rec.record("/loop/timing", payload, t + 2)
    payload["tick"] = 5  # after the record: the recording keeps what was recorded
    final = rec.close()
    assert final is not None, rec.stats.error
    assert (rec.stats.unencodable, rec.stats.dropped) == (2, 2)
    with FlightLog(final) as log:
        assert [s.data["tick"] for s in log.messages("/loop/timing")] == [2, 3, 4]
        assert "/reference" not in log.message_counts()


def test_a_deferring_recorder_holds_the_producers_bytes(tmp_path: Path):
    rec = Recorder(tmp_path, "held", defer=True)
    rec.start()
    t = rec.timebase.now_ns()
    rec.add_log_block("a", [("gyro.x", "float")])
    for k in range(20):
        rec.record_batch(t + k, [("/loop/timing", {"tick": k})])
        rec.record_log_block("a", k, {"gyro.x": float(k)}, t + k)
    deadline = time.monotonic() + 10.0
    while rec._queue and time.monotonic() < deadline:  # the writer takes the queue, holds it
        time.sleep(0.01)
    held = [m for item in list(rec._held) if item[0] == "encoded" for m in item[1]]
    assert len(held) >= 40 and all(type(data) is bytes for _, _, data in held)
    final = rec.close("failed", keep=True)
    assert final is not None, rec.stats.error
    with FlightLog(final) as log:
        counts = log.message_counts()
    assert counts["/loop/timing"] == 20 and counts["/cf/imu"] == 20
