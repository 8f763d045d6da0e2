"""`groundstation fly` end to end, as a user runs it (its own process, the flight in another)."""

from __future__ import annotations

import json
import os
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
    from groundstation.mission.summary import DEFAULT_CONTROLLER

    assert result["controller"] == DEFAULT_CONTROLLER  # what `check` says it will be
    crit = [c for s in result["steps"] for c in s["criteria"].values()]
    assert crit and all(c["op"] in "≤≥<>=" and c["unit"] for c in crit)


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


def _children(pid: int) -> list[int]:
    out: list[int] = []
    for task in os.listdir(f"/proc/{pid}/task"):  # any of its threads may have forked
        with open(f"/proc/{pid}/task/{task}/children") as f:
            out += [int(p) for p in f.read().split()]
    return out


def _flight_child(pid: int) -> int:
    """The flight process among ``pid``'s children (multiprocessing's resource tracker is one
    too)."""
    for child in _children(pid):
        with open(f"/proc/{child}/cmdline", "rb") as f:
            cmdline = f.read()
        if b"spawn_main" in cmdline and b"resource_tracker" not in cmdline:
            return child
    raise AssertionError(f"no flight process under {pid}: {_children(pid)}")


def test_one_ctrl_c_delivered_twice_is_one_press_a_distinct_second_one_exits(tmp_path):
    """As under ``uv run``: the press arrives twice (the terminal's, the launcher's) ~50 ms
    apart: one e-stop, no exit. Once the e-stop is sent the flight process is frozen
    (SIGSTOP), so that the runner is still waiting when the second, distinct press comes; it
    then exits (and the flight process, let go, finishes its e-stop)."""
    import contextlib
    import signal
    import time

    long_hover = tmp_path / "long_hover.yaml"  # lockstep: no real-time failsafe under load
    long_hover.write_text((MISSIONS / "hover.yaml").read_text().replace(
        "  - hover:\n      duration_s: 5", "  - hover:\n      duration_s: 600"))
    assert "duration_s: 600" in long_hover.read_text()
    p = subprocess.Popen([sys.executable, "-m", "groundstation", "fly", str(long_hover),
                          "--speed", "max", "--no-record", "--quiet"],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         env=dict(os.environ, PYTHONUNBUFFERED="1"))
    assert p.stdout is not None
    child = None
    seen: list[str] = []
    try:
        for line in p.stdout:
            seen.append(line)
            if " flying " in line:
                break
        child = _flight_child(p.pid)
        os.kill(p.pid, signal.SIGINT)
        t_press = time.monotonic()
        for line in p.stdout:
            seen.append(line)
            if line.startswith("EMERGENCY STOP sent"):
                break
        os.kill(child, signal.SIGSTOP)  # the e-stop is under way; its result must wait
        time.sleep(max(0.0, 0.05 - (time.monotonic() - t_press)))
        os.kill(p.pid, signal.SIGINT)  # the same press, delivered again
        time.sleep(0.6)
        assert p.poll() is None, "one press (delivered twice) must not exit"
        os.kill(p.pid, signal.SIGINT)  # a distinct second press
        for line in p.stdout:
            seen.append(line)
            if line.startswith("exiting"):
                break
        os.kill(child, signal.SIGCONT)
        out = "".join(seen) + p.communicate(timeout=20)[0]
    finally:
        if child is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(child, signal.SIGCONT)
        if p.poll() is None:
            p.kill()
    assert out.count("EMERGENCY STOP sent (Ctrl-C)") == 1, out
    assert "exiting; the flight process was told to stop" in out
    assert p.returncode == 1
