"""What evaluate shows while it flies: plain lines off a terminal, a rich bar at one, nothing
with --quiet; and the help text's percent signs."""

from __future__ import annotations

import io

from groundstation.cli import build_parser
from groundstation.evaluate.progress import EvaluateProgress, run_line


def _run(i: int, failure: str = "ok") -> dict:
    return {"controller": "chnn", "index": i, "failure": failure, "duration_s": 12.34,
            "wall_s": 1.5}


def test_off_a_terminal_one_plain_line_per_run_and_no_control_codes():
    out = io.StringIO()
    p = EvaluateProgress(out)
    p.started(3, "2 local processes")
    for i, mode in enumerate(("ok", "tumble", "geofence")):
        p.finished(_run(i, mode))
    p.close()
    p.close()  # once only
    lines = out.getvalue().splitlines()
    assert lines[0] == "3 runs on 2 local processes"
    assert lines[1:4] == [run_line(1, 3, _run(0)), run_line(2, 3, _run(1, "tumble")),
                          run_line(3, 3, _run(2, "geofence"))]
    assert "tumble" in lines[2] and "12.3 s flown" in lines[2]
    assert lines[4].startswith("3/3 runs in ") and len(lines) == 5
    assert "\x1b" not in out.getvalue() and "\r" not in out.getvalue()


def test_at_a_terminal_a_bar_with_elapsed_eta_and_the_workers():
    out = io.StringIO()
    p = EvaluateProgress(out, live=True)
    p.started(2, "2 local processes")
    p.finished(_run(0))
    p.finished(_run(1))
    p.close()
    text = out.getvalue()
    assert "2/2" in text and "ETA" in text and "2 local processes" in text
    assert run_line(1, 2, _run(0)) in text  # the run lines above the bar, whole


def test_quiet_shows_nothing():
    out = io.StringIO()
    p = EvaluateProgress(out, quiet=True, live=True)
    p.started(1, "1 process (this one)")
    p.finished(_run(0))
    p.close()
    assert out.getvalue() == ""


def test_the_help_prints_single_percent_signs():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    text = sub.choices["evaluate"].format_help()
    assert "±25 %" in text and "%%" not in text
