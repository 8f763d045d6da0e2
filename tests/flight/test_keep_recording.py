"""``FlightOptions.keep_recording``: the recorder defers, and the flight's result decides
whether its recording is written (complete) or leaves no file."""

from __future__ import annotations

from pathlib import Path

from groundstation.recording import FlightLog
from tests.flight.conftest import fly_lockstep


def test_a_recording_not_kept_leaves_no_file(tmp_path: Path):
    seen = []
    result, _ = fly_lockstep(tmp_path, "hover.yaml", max_duration_s=2.0,
                             keep_recording=lambda r: seen.append(r.ok) or False)
    assert seen == [result.ok]
    assert result.log_path is None
    assert list(tmp_path.glob("*.mcap*")) == []


def test_a_recording_kept_is_complete(tmp_path: Path):
    result, session = fly_lockstep(tmp_path, "hover.yaml", max_duration_s=2.0,
                                   keep_recording=lambda r: True)
    assert result.log_path is not None and result.log_path.endswith(".mcap")
    with FlightLog(result.log_path) as log:
        counts = log.message_counts()
        assert counts["/loop/timing"] == len(session.timings)
        assert log.metadata()["flight_end"]["messages_dropped"] == "0"
