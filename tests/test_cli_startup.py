"""`groundstation fly` says something at once: its first line is its own, printed once the
mission is checked (and, off the simulator, once the gate has passed), before the flight
process has touched the link; missing hardware is one line; a mission that fails the check
(or is not there) is never flown."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RADIO = "radio://0/80/2M/E7E7E7E7E7"


def _first_line(*args: str) -> tuple[str, str, int, float]:
    t0 = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "groundstation", "fly", "missions/hover.yaml", *args,
         "--no-record"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    assert proc.stdout is not None
    first = proc.stdout.readline().strip()
    dt = time.monotonic() - t0
    rest, _ = proc.communicate(timeout=120)
    return first, rest, proc.returncode, dt


def test_a_radio_flight_without_a_crazyradio_says_so_in_one_line():
    first, rest, code, dt = _first_line("--uri", RADIO, "--yes")
    assert first.startswith("groundstation fly: no Crazyradio found"), first
    assert rest.strip() == "" and code == 1  # one line, no traceback, no retries
    print(f"first line after {dt:.2f} s")


def test_the_first_line_of_a_flight_is_ours_and_comes_before_the_links():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # nobody answers there
    uri = f"udp://127.0.0.1:{port}"
    first, rest, code, dt = _first_line("--uri", uri, "--yes")
    assert first == f"mission hover on {uri}: connecting…", first
    assert code == 1 and "Traceback" not in rest
    print(f"first line after {dt:.2f} s")


def test_a_missing_mission_is_not_flown(tmp_path):
    p = subprocess.run([sys.executable, "-m", "groundstation", "fly",
                        str(tmp_path / "none.yaml")], cwd=ROOT, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2
    assert "not flown" in p.stderr and "connecting" not in p.stdout
