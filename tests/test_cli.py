"""The command line: recover, the start-up offer, help and exit codes."""

from __future__ import annotations

import os
import subprocess
import sys

from groundstation.cli import offer_recovery
from groundstation.recording import FlightLog

CRASHING_RECORDER = """
import os, sys, time
from groundstation.recording import Recorder
r = Recorder(sys.argv[1], "left over")
print(r.start(), flush=True)
for i in range(100):
    r.record("/cf/setpoint", {"kind": "rpyt", "thrust": float(i)})
r.critical()
while r.stats.fsyncs == 0:
    time.sleep(0.01)
os._exit(0)  # dies without finish(): the .part stays, as after a crash
"""


def _unfinished_recording(tmp_path) -> str:
    proc = subprocess.run(
        [sys.executable, "-c", CRASHING_RECORDER, str(tmp_path)],
        capture_output=True, text=True, timeout=60, check=True,
    )
    return proc.stdout.strip()


def _run(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "groundstation", *args],
        capture_output=True, text=True, timeout=60, env={**os.environ, **(env or {})},
    )


def test_recover_turns_a_part_file_into_a_readable_recording(tmp_path):
    part = _unfinished_recording(tmp_path)
    proc = _run("recover", part)
    assert proc.returncode == 0, proc.stderr
    assert "101 messages on" in proc.stdout  # 100 setpoints + the recorder's start report
    final = part[: -len(".part")]
    with FlightLog(final) as log:
        assert log.message_counts()["/cf/setpoint"] == 100
        assert "recovery" in log.metadata()
    assert not os.path.exists(part)
    assert (tmp_path / "corrupt" / os.path.basename(part)).exists()


def test_recover_of_a_missing_file_exits_2_naming_it(tmp_path):
    proc = _run("recover", str(tmp_path / "nope.mcap.part"))
    assert proc.returncode == 2
    assert "nope.mcap.part: no such file" in proc.stderr


def test_start_up_points_out_leftover_recordings(tmp_path, capsys):
    _unfinished_recording(tmp_path)
    offer_recovery(tmp_path, interactive=False)
    err = capsys.readouterr().err
    assert "1 unfinished recording(s)" in err and "groundstation recover" in err


def test_start_up_recovers_when_the_operator_says_yes(tmp_path, monkeypatch, capsys):
    part = _unfinished_recording(tmp_path)
    monkeypatch.setattr("builtins.input", lambda prompt: "y")
    offer_recovery(tmp_path, interactive=True)
    assert "recovered 101 messages" in capsys.readouterr().out  # 100 + the start report
    assert not os.path.exists(part)


def test_bare_command_prints_help_and_the_leftover_note(tmp_path):
    _unfinished_recording(tmp_path)
    proc = _run(env={"GROUNDSTATION_LOG_DIR": str(tmp_path)})
    assert proc.returncode == 0
    assert "sim" in proc.stdout and "recover" in proc.stdout
    assert "unfinished recording" in proc.stderr


def test_check_prints_the_plan_of_valid_missions_and_exits_0():
    proc = _run("check", "missions/hover.yaml", "missions/perch_fixed.yaml")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "mission perch_fixed" in proc.stdout and "expected flight time" in proc.stdout
    lines = proc.stdout.splitlines()
    # hover.yaml names no controller: check says which one fly will use
    assert "controller chnn (the default), loop 100 Hz, transmission periodic" in lines
    assert "vehicle (the controller's model): 32 g, arm 46 mm" in lines
    world = [ln for ln in lines if ln.startswith("world (sim only): ")]
    assert len(world) == 2 and not any("kg" in ln or " g," in ln for ln in world)


def test_check_prints_every_problem_with_its_position_and_exits_2():
    proc = _run("check", "tests/mission/corpus/several_problems.yaml")
    assert proc.returncode == 2
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 6
    expected = "tests/mission/corpus/several_problems.yaml:12:1: unknown key 'safty'"
    assert lines[2].startswith(expected)
