"""Several flights side by side."""

from __future__ import annotations

from groundstation.review import open_recording
from groundstation.review.compare import compare, format_compare
from groundstation.review.metrics import compute


def test_compare_table(case1_log, case2_log):
    logs = [open_recording(case1_log), open_recording(case2_log)]
    table = compare(logs)
    assert table["files"] == [str(case1_log), str(case2_log)]
    assert table["rows"]["mission"] == ["perch_fixed", "perch_pose_change"]
    m1 = compute(logs[0])
    assert table["rows"]["rmse free z"][0] == m1["tracking"]["by_phase"]["free"]["z"]["rmse"]
    assert table["rows"]["5:pose_change hold_s"][0] is None
    text = format_compare(table)
    assert "[2]" in text and "rmse free z" in text
