"""`groundstation fly` end to end, as a user runs it (its own process, the flight in another)."""

from __future__ import annotations

import json
import subprocess
import sys

from tests.flight.conftest import MISSIONS


def _fly(*args, timeout=180):
    return subprocess.run([sys.executable, "-m", "groundstation", "fly", *args],
                          capture_output=True, text=True, timeout=timeout)


def test_fly_hover_at_max_speed_exits_0_with_a_summary_and_a_log(tmp_path):
    p = _fly(str(MISSIONS / "hover.yaml"), "--speed", "max", "--seed", "1", "--log-dir",
             str(tmp_path), "--quiet")
    assert p.returncode == 0, p.stdout + p.stderr
    assert p.stdout.splitlines()[-1].startswith("log: ")
    assert "OK: mission complete" in p.stdout
    assert "loop:" in p.stdout and "telemetry: 3 log blocks" in p.stdout
    # the firmware the flight ran on, as the fake reports it
    assert "  firmware: 2025.02 on Crazyflie 2.1, CRTP protocol 12" in p.stdout.splitlines()
    assert list(tmp_path.glob("*.mcap"))


def test_fly_json_gives_the_machine_readable_result(tmp_path):
    p = _fly(str(MISSIONS / "hover.yaml"), "--speed", "max", "--log-dir", str(tmp_path),
             "--quiet", "--json", "--no-record")
    assert p.returncode == 0, p.stderr
    result = json.loads(p.stdout)  # stdout is the JSON alone; the progress is on stderr
    assert result["ok"] and [s["ok"] for s in result["steps"]] == [True, True, True]


def test_a_bad_mission_is_not_flown_and_exits_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nsteps:\n  - takeoff:\n      height_m: -1\n")
    p = _fly(str(bad))
    assert p.returncode == 2
    assert f"{bad}:4:" in p.stderr and "not flown" in p.stderr


def test_lockstep_needs_the_simulator(tmp_path):
    p = _fly(str(MISSIONS / "hover.yaml"), "--speed", "max", "--uri", "radio://0/80/2M")
    assert p.returncode == 2
    assert "sim://" in (p.stdout + p.stderr)


def test_the_scripting_api_flies_in_a_process_of_its_own(tmp_path):
    import groundstation

    result = groundstation.fly(MISSIONS / "hover.yaml", speed="max", seed=2, log_dir=tmp_path)
    assert isinstance(result, groundstation.FlightResult)
    assert result.ok and result.log_path.endswith(".mcap")
