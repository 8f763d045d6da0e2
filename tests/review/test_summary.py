"""The summary of real flights: mission, steps and their criteria, link and loop."""

from __future__ import annotations

from groundstation.review import open_recording
from groundstation.review.summary import format_summary, summarise


def test_summary_of_case1(case1_log):
    with open_recording(case1_log) as log:
        s = summarise(log)
        ticks = log.message_counts()["/loop/timing"]
    assert s["mission"] == "perch_fixed" and s["controller"] == "chnn"
    assert s["uri"].startswith("sim://") and s["duration_s"] > 10
    names = [st["name"] for st in s["steps"]]
    assert names[0] == "1:takeoff" and any("perch" in n for n in names)
    assert all(st["end_s"] is not None and st["end_s"] >= st["start_s"] for st in s["steps"])
    assert s["loop"]["ticks"] == ticks and s["link"]["samples"] > 0
    for name in s["result"].partition(":")[2].split(";"):
        if "(" in name:  # a step the flight reported as failed is marked so
            bad = name.split("(")[0].strip()
            assert not next(st for st in s["steps"] if st["name"] == bad)["ok"]
    text = format_summary(s)
    assert "steps:" in text and "loop:" in text


def test_hover_is_ok(hover_log):
    with open_recording(hover_log) as log:
        s = summarise(log)
    assert s["ok"] and all(st["ok"] for st in s["steps"]) and s["events"] == []
