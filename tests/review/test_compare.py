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
    assert table["rows"]["5:pose_change hold"][0] is None
    assert table["units"]["rmse free z"] == "m" and table["units"]["4:perch hold"] == "s"
    text = format_compare(table)
    assert "[2]" in text
    lines = {ln.split("  ")[0]: ln for ln in text.splitlines()}
    z = m1["tracking"]["by_phase"]["free"]["z"]["rmse"]
    assert lines["rmse free z"].split()[3] == f"{z * 100:.1f}" and " cm " in lines["rmse free z"]
    assert lines["rmse perch pitch"].rstrip().endswith("°")
    assert f" {table['rows']['4:perch hold'][0]:.2f} s " in lines["4:perch hold"]


def test_failed_steps_name_their_criteria():
    from groundstation.review.compare import failed_steps

    steps = [{"name": "1:takeoff", "ok": True, "outcome": "complete", "failed_criteria": []},
             {"name": "4:perch", "ok": False, "outcome": "complete",
              "failed_criteria": ["position_yz", "theta"]},
             {"name": "6:land", "ok": False, "outcome": "timeout",
              "failed_criteria": ["timeout"]},
             {"name": "7:land", "ok": False, "outcome": "running", "failed_criteria": []}]
    assert failed_steps({"steps": steps}) == \
        "4:perch: (y, z) error, θ error; 6:land: timeout; 7:land: running"
