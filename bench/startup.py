"""How soon does ``groundstation fly`` say something, and how soon does it fly?

    uv run python bench/startup.py [--runs 5] [--tree DIR ...]

Per tree (default: this working tree; ``--tree /work/wt/base --tree .`` compares two, run by
run alternately), three figures, the median of ``--runs`` runs each:

- **bare**: wall time of ``python -c pass`` with the tree's interpreter, the floor;
- **first line, radio**: from starting ``python -m groundstation fly missions/hover.yaml
  --uri radio://0/80/2M/E7E7E7E7E7 --no-record`` to the first line it prints (stdout or
  stderr; no Crazyradio is needed: without one the flight fails to connect), and the CPU
  time the command (not its flight process) had used by then: on a shared machine the wall
  time stretches with the load, the CPU time much less;
- **first setpoint, sim://**: from starting ``fly missions/hover.yaml`` on ``sim://`` (real
  time, recording on, into a temporary directory) to the log time of the recording's first
  ``/cf/setpoint`` (the recording's log times are epoch nanoseconds, so they compare with
  the wall clock read just before the process starts). The flight is stopped once the
  recording exists and its first setpoint has been read: a hover takes 10 s.

One unmeasured sim:// run first warms the caches (numba's, Python's bytecode, the OS's); the
commands run with the user's environment, in which Python writes its bytecode caches
(``PYTHONDONTWRITEBYTECODE`` is removed), as on a user's machine.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RADIO_URI = "radio://0/80/2M/E7E7E7E7E7"
MISSION = "missions/hover.yaml"
FLIGHT_END_WAIT_S = 30.0
"""How long a stopped sim:// flight may take to close its recording."""


def _user_env() -> dict[str, str]:
    """The environment of a user's shell: Python writes its bytecode caches. (A sandbox that
    sets ``PYTHONDONTWRITEBYTECODE`` makes every start compile the project from source, which
    no user's warm start does; the unmeasured first run writes the caches.)"""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _python(tree: Path) -> str:
    return str(tree / ".venv" / "bin" / "python")


def bare(tree: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run([_python(tree), "-c", "pass"], check=True)
    return time.perf_counter() - t0


TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    """CPU seconds (user + system) process ``pid`` has used so far (Linux /proc), a figure
    that a busy machine does not inflate as it does wall times."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) * TICK_S


def first_line(tree: Path) -> tuple[float, float, str]:
    """Seconds to the first line of a radio flight without a radio, the CPU seconds the
    command had used by then, and that line."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [_python(tree), "-m", "groundstation", "fly", MISSION, "--uri", RADIO_URI,
         "--no-record"],
        cwd=tree, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env=_user_env(),
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()
    dt = time.perf_counter() - t0
    cpu = cpu_s(proc.pid)
    proc.communicate(timeout=60)
    return dt, cpu, line.strip()


def _first_setpoint_ns(log_dir: Path) -> int:
    from mcap.reader import make_reader

    (path,) = log_dir.glob("*.mcap")
    with path.open("rb") as f:
        for _s, _c, message in make_reader(f).iter_messages(topics=["/cf/setpoint"]):
            return int(message.log_time)
    raise RuntimeError(f"{path}: no /cf/setpoint")


def first_setpoint(tree: Path) -> float:
    """Seconds from starting a sim:// flight to its first recorded setpoint. The flight is
    stopped (Ctrl-C: the e-stop) once its progress says it flies; the e-stop comes after the
    first setpoint, and the recording is closed as usual."""
    with tempfile.TemporaryDirectory() as tmp:
        t0_ns = time.time_ns()
        proc = subprocess.Popen(
            [_python(tree), "-m", "groundstation", "fly", MISSION, "--uri", "sim://",
             "--log-dir", tmp],
            cwd=tree, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
            env=_user_env(),
        )
        assert proc.stdout is not None
        for line in proc.stdout:  # one line per state or step change when not at a terminal
            if " flying " in line:
                break
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=FLIGHT_END_WAIT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
        return (_first_setpoint_ns(Path(tmp)) - t0_ns) / 1e9


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--tree", type=Path, action="append",
                    help="a checked-out tree with its .venv (repeatable; default: this one)")
    args = ap.parse_args()
    trees = [t.resolve() for t in (args.tree or [ROOT])]
    for tree in trees:
        first_setpoint(tree)  # warm the caches
    rows: dict[Path, dict[str, list[float]]] = {
        t: {"bare": [], "line": [], "line_cpu": [], "setpoint": []} for t in trees}
    lines: dict[Path, str] = {}
    for _ in range(args.runs):
        for tree in trees:
            rows[tree]["bare"].append(bare(tree))
            dt, cpu, lines[tree] = first_line(tree)
            rows[tree]["line"].append(dt)
            rows[tree]["line_cpu"].append(cpu)
            rows[tree]["setpoint"].append(first_setpoint(tree))
    print(f"medians of {args.runs} runs (seconds); min-max in brackets")
    for tree in trees:
        r = rows[tree]

        def fmt(v: list[float]) -> str:
            return f"{statistics.median(v):5.2f} [{min(v):.2f}-{max(v):.2f}]"

        print(f"{tree}:")
        print(f"  python -c pass                  {fmt(r['bare'])}")
        print(f"  fly {RADIO_URI}: first line {fmt(r['line'])}  {lines[tree][:70]!r}")
        print(f"    CPU of the command by then    {fmt(r['line_cpu'])}")
        print(f"  fly sim://: first setpoint      {fmt(r['setpoint'])}")
    print(f"load average now {os.getloadavg()[0]:.1f} ({os.cpu_count()} cores)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
