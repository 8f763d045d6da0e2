"""`groundstation fly` says something at once: its first line is its own, printed once the
mission is checked, before the flight process has imported the flight stack or touched the
link; a mission that fails the check (or is not there) is never flown."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RADIO = "radio://0/80/2M/E7E7E7E7E7"


def test_the_first_line_of_a_radio_flight_is_ours_and_comes_before_cflibs():
    t0 = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "groundstation", "fly", "missions/hover.yaml", "--uri", RADIO,
         "--no-record"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"))
    assert proc.stdout is not None
    first = proc.stdout.readline().strip()
    dt = time.monotonic() - t0
    rest, _ = proc.communicate(timeout=120)
    assert first == f"mission hover on {RADIO}: connecting…", first
    assert proc.returncode == 1  # no Crazyradio here
    assert "FAILED: cannot connect" in rest
    print(f"first line after {dt:.2f} s")


def test_a_missing_mission_is_not_flown(tmp_path):
    p = subprocess.run([sys.executable, "-m", "groundstation", "fly",
                        str(tmp_path / "none.yaml")], cwd=ROOT, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2
    assert "not flown" in p.stderr and "connecting" not in p.stdout
