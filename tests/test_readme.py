"""The README's runnable code blocks run as shown.

A fenced block whose info string is ``sh runnable`` holds commands a reader can paste: each
line (a trailing ``\\`` joins the next) is run, in order, by bash, and must exit 0, or the code
its comment documents (``# exit 2: …``). They run in a scratch directory that links the
repository's files but has a ``logs/`` of its own, so that a recording the quick start makes
is the one its ``review`` reads, and nothing is left in the repository. ``uv run X`` runs X
from this test's environment (the one ``uv run pytest`` made), so no second ``uv`` resolves
the project. Only cheap commands are marked runnable (lockstep flights, ``check``, ``review``,
``--help``); none may name a real Crazyflie's URI.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
BLOCK = re.compile(r"^```sh runnable\n(.*?)^```", re.MULTILINE | re.DOTALL)
EXIT = re.compile(r"#.*\bexit (\d+)\b")
HARDWARE = re.compile(r"\b(radio|usb|serial|tcp|udp)://")
NOT_LINKED = {"logs", ".git", ".venv", "__pycache__", ".pytest_cache", ".ruff_cache"}
"""Left out of the scratch directory: the recordings (it has its own) and the caches."""
UV_RUN = 'uv() { if [ "$1" = run ]; then shift; "$@"; else command uv "$@"; fi; }\n'
"""``uv run X`` is X, from the environment on PATH (this test's)."""
TIMEOUT_S = 240
"""One command's limit. The flights take about 17 s of an idle 2-core machine together, and
three times that under load, past the suite's 120 s per test: the tests that share them
carry their own limit."""
SHARED_FLIGHTS_TIMEOUT_S = 400


@dataclass(frozen=True)
class Command:
    line: str
    expected: int


@dataclass(frozen=True)
class Ran:
    command: Command
    code: int
    output: str


def runnable_commands(text: str) -> list[Command]:
    out = []
    for block in BLOCK.findall(text):
        pending = ""
        for raw in block.splitlines():
            line = pending + raw.strip()
            if line.endswith("\\"):
                pending = line[:-1].rstrip() + " "
                continue
            pending = ""
            if not line or line.startswith("#"):
                continue
            m = EXIT.search(line)
            out.append(Command(line, int(m.group(1)) if m else 0))
    return out


@pytest.fixture(scope="module")
def scratch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    work = tmp_path_factory.mktemp("readme")
    for entry in ROOT.iterdir():
        if entry.name not in NOT_LINKED:
            (work / entry.name).symlink_to(entry)
    (work / "logs").mkdir()
    return work


@pytest.fixture(scope="module")
def ran(scratch: Path) -> list[Ran]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("CFLIB_URI", "GROUNDSTATION_LOG_DIR", "GROUNDSTATION_KEYS")}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    results = []
    for cmd in runnable_commands(README.read_text(encoding="utf-8")):
        proc = subprocess.run(["bash", "-c", UV_RUN + cmd.line], cwd=scratch, env=env,
                              stdin=subprocess.DEVNULL, capture_output=True, text=True,
                              timeout=TIMEOUT_S)
        results.append(Ran(cmd, proc.returncode, proc.stdout + proc.stderr))
    return results


def test_the_quick_start_is_runnable():
    lines = [c.line for c in runnable_commands(README.read_text(encoding="utf-8"))]
    for needed in ("groundstation check", "groundstation fly missions/hover.yaml",
                   "groundstation fly missions/perch_fixed.yaml", "groundstation review"):
        assert any(needed in line for line in lines), f"no runnable {needed!r} in the README"


def test_no_runnable_command_flies_hardware():
    assert [c.line for c in runnable_commands(README.read_text(encoding="utf-8"))
            if HARDWARE.search(c.line)] == []


@pytest.mark.timeout(SHARED_FLIGHTS_TIMEOUT_S)
def test_every_runnable_command_exits_as_documented(ran: list[Ran]):
    wrong = [f"{r.command.line!r}: exit {r.code}, expected {r.command.expected}\n"
             f"{r.output[-2000:]}" for r in ran if r.code != r.command.expected]
    assert wrong == []


@pytest.mark.timeout(SHARED_FLIGHTS_TIMEOUT_S)
def test_the_flights_recorded_into_the_scratch_logs(ran: list[Ran], scratch: Path):
    flown = [r for r in ran if " fly " in f" {r.command.line} "]
    assert flown, "the README's runnable blocks fly nothing"
    recordings = sorted(p.name for p in (scratch / "logs").glob("*.mcap"))
    assert len(recordings) == len(flown), recordings
    assert not list((scratch / "logs").glob("*.part")), "a flight left its recording unfinished"


def test_the_parser_joins_continuations_and_reads_exit_codes():
    text = ("```sh runnable\n# a comment\nuv run groundstation check a.yaml \\\n"
            "    b.yaml   # exit 2: bad\n\nuv run groundstation --help\n```\n"
            "```sh\nuv run groundstation fly x.yaml\n```\n")
    assert runnable_commands(text) == [
        Command("uv run groundstation check a.yaml b.yaml   # exit 2: bad", 2),
        Command("uv run groundstation --help", 0),
    ]
