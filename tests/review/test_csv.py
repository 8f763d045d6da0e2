"""CSV export round-trips the recorded values."""

from __future__ import annotations

import csv

import pytest

from groundstation.recording import topics
from groundstation.review import open_recording
from groundstation.review.csv_export import export_csv, file_name


def test_csv_round_trips(hover_log, tmp_path):
    with open_recording(hover_log) as log:
        files = export_csv(log, tmp_path)
        ref = list(log.messages("/reference"))
        blocks = [topics.ESTIMATE]
        block = list(log.messages(blocks[0]))
    assert len(files) == sum(1 for n in open_recording(hover_log).message_counts().values() if n)
    with open(tmp_path / file_name("/reference")) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(ref)
    for row, s in zip(rows, ref, strict=True):
        assert int(row["log_time_ns"]) == s.log_time_ns
        assert float(row["r.z"]) == s.data["r"]["z"]
        assert row["phase"] == s.data["phase"]
    with open(tmp_path / file_name(blocks[0])) as f:
        rows = list(csv.DictReader(f))
    assert "t_cf_ms" in rows[0]
    assert [int(r["t_cf_ms"]) for r in rows] == [s.data["t_cf_ms"] for s in block]
    assert float(rows[-1]["stateEstimate.z"]) == pytest.approx(block[-1].data["stateEstimate"]["z"])
