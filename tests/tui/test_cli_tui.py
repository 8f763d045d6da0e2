"""`groundstation tui` on the command line: its help, a missing mission, a bad keymap, and
bare `groundstation` off a terminal still printing the help (tests/test_cli.py)."""

from __future__ import annotations

import os
import subprocess
import sys

from tests.tui.conftest import ROOT


def _run(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "groundstation", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=60,
                          env={**os.environ, **(env or {})})


def test_tui_help_names_the_estop_key():
    out = _run("tui", "--help")
    assert out.returncode == 0 and "F12 or Ctrl+E" in out.stdout


def test_tui_with_a_missing_mission_exits_2():
    out = _run("tui", "nope.yaml")
    assert out.returncode == 2 and "nope.yaml: no such file" in out.stderr


def test_tui_refuses_a_keymap_with_a_printable_estop():
    out = _run("tui", env={"GROUNDSTATION_KEYS": "estop=space"})
    assert out.returncode == 2 and "swallowed by text inputs" in out.stderr
