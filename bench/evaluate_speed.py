"""How much faster is ``groundstation evaluate`` than at a base commit, with the same verdicts?

    uv run python bench/evaluate_speed.py [--base b7bbb0d | --base-tree DIR]
        [--mission missions/perch_fixed.yaml] [--runs 20] [--jobs 2] [--seed 0]
        [--repeats 1] [--no-out]

Runs ``groundstation evaluate MISSION --runs R --jobs J --seed S --quiet --out DIR`` (all
three controllers: R scenarios × 3 runs) at the base and in this working tree, in this one
invocation, alternately (base, tree, base, tree … for ``--repeats``), each in its own tree
with its own environment, and prints both walls (the evaluate process's, start to exit, and
the ``wall_s`` it reports for the flying), their ratio, and whether the verdicts are
identical: per run (controller, scenario index) the failure mode and ``ok``. Every run that
differs is listed. Exit 0 when the verdicts are identical, 1 otherwise. Beside the walls, the
CPU seconds of the evaluate process and every process it started (read from /proc): on a
machine that others share, the walls stretch with their load, the CPU seconds much less. Each
evaluation's line also says how many cores it kept busy (CPU over wall: near ``--jobs`` when
nothing else runs) and how busy its workers were with runs (the runs' walls over ``--jobs`` ×
its wall: what the start, the last run's tail and the report cost the pool).

``--out`` (the default) is evaluate's default use: the failed runs' recordings are kept
(``--record failures``), so the recorder is on in every run; ``--no-out`` flies without
recordings (evaluate without ``--out``; the verdicts then come from the printed table only,
so they are not compared).

``--base REV`` checks REV out into a temporary git worktree and syncs its environment with
``uv sync --frozen`` (as ``bench/equivalence.py`` does); ``--base-tree DIR`` reuses a
checked-out, synced tree instead.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_BASE = "b7bbb0d"
"""The commit before the speed work (issue 20)."""


def _sync(tree: Path) -> dict[str, str]:
    # both sides with bytecode compiled at install: where Python may not write its own caches
    # (PYTHONDONTWRITEBYTECODE, as in this sandbox) every start would compile from source
    env = dict(os.environ, UV_PROJECT_ENVIRONMENT=str(tree / ".venv"), UV_COMPILE_BYTECODE="1")
    subprocess.run(["uv", "sync", "--frozen", "--quiet"], cwd=tree, env=env, check=True)
    return env


TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")
CPU_POLL_S = 0.25
"""How often the process tree's CPU times are read (a process's last quarter second is
missed: noise against minutes)."""


def _tree_cpu(root: int, seen: dict[int, float]) -> None:
    """Update ``seen`` (pid → CPU seconds used) with ``root`` and its descendants, from
    Linux's /proc."""
    parents: dict[int, int] = {}
    cpu: dict[int, float] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        pid = int(entry.name)
        parents[pid] = int(fields[1])
        cpu[pid] = (int(fields[11]) + int(fields[12])) * TICK_S
    for pid, used in cpu.items():
        p = pid
        while p > 1 and p != root:
            p = parents.get(p, 0)
        if p == root:
            seen[pid] = max(seen.get(pid, 0.0), used)


def evaluate_once(tree: Path, args: argparse.Namespace, out: Path | None,
                  ) -> tuple[float, float, dict]:
    """(wall seconds of the whole evaluate process, the CPU seconds of it and every process
    it started, its evaluation.json or {}). The CPU figure is what a busy machine stretches
    least: the walls of two trees measured minutes apart under other loads are not
    comparable, their CPU seconds nearly are."""
    cmd = [str(tree / ".venv" / "bin" / "python"), "-m", "groundstation", "evaluate",
           args.mission, "--runs", str(args.runs), "--jobs", str(args.jobs), "--seed",
           str(args.seed), "--quiet"]
    if out is not None:
        cmd += ["--out", str(out)]
    t0 = time.perf_counter()
    # stderr too: the base's workers print every e-stop there
    proc = subprocess.Popen(cmd, cwd=tree, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    seen: dict[int, float] = {}
    while proc.poll() is None:
        _tree_cpu(proc.pid, seen)
        time.sleep(CPU_POLL_S)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise subprocess.CalledProcessError(proc.returncode, cmd)
    data = json.loads((out / "evaluation.json").read_text()) if out is not None else {}
    return wall, sum(seen.values()), data


def occupancy(data: dict, jobs: int, wall: float) -> str:
    """``, workers busy 93 %``: the runs' own walls (``wall_s``, from a run's start to its
    summary) over ``jobs`` × the command's wall, i.e. how much of the workers' time went to
    runs rather than to the start (imports, the pool), the tail (a worker idle while the other
    flies the last run) and the report; empty without an evaluation.json."""
    runs = data.get("runs", [])
    if not runs or wall <= 0:
        return ""
    return f", workers busy {100 * sum(float(r['wall_s']) for r in runs) / (jobs * wall):.0f} %"


def verdicts(data: dict) -> dict[tuple[str, int], tuple[str, bool]]:
    return {(r["controller"], int(r["index"])): (str(r["failure"]), bool(r["ok"]))
            for r in data.get("runs", [])}


def compare(base: dict, head: dict) -> list[str]:
    """One line per run whose verdict differs (or that one side lacks)."""
    vb, vh = verdicts(base), verdicts(head)
    lines = []
    for key in sorted(set(vb) | set(vh)):
        if vb.get(key) != vh.get(key):
            lines.append(f"  {key[0]} s{key[1]}: base {vb.get(key)} -> tree {vh.get(key)}")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default=DEFAULT_BASE, help=f"base commit (default {DEFAULT_BASE})")
    ap.add_argument("--base-tree", type=Path, help="a checked-out, synced base tree to reuse")
    ap.add_argument("--mission", default="missions/perch_fixed.yaml")
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=1, help="base/tree pairs (default 1)")
    ap.add_argument("--no-out", action="store_true", help="evaluate without --out")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmpdir = Path(tmp)
        made = None
        if args.base_tree:
            base_tree = args.base_tree.resolve()
        else:
            base_tree = made = tmpdir / "base"
            subprocess.run(["git", "worktree", "add", "--detach", "--quiet", str(made),
                            args.base], cwd=ROOT, check=True)
            _sync(made)
        try:
            walls: dict[str, list[float]] = {"base": [], "tree": []}
            cpus: dict[str, list[float]] = {"base": [], "tree": []}
            flying: dict[str, list[float]] = {"base": [], "tree": []}
            data: dict[str, dict] = {}
            for i in range(args.repeats):
                for side, tree in (("base", base_tree), ("tree", ROOT)):
                    out = None if args.no_out else tmpdir / f"{side}{i}"
                    wall, cpu, data[side] = evaluate_once(tree, args, out)
                    walls[side].append(wall)
                    cpus[side].append(cpu)
                    if data[side]:
                        flying[side].append(float(data[side]["meta"]["wall_s"]))
                    load = os.getloadavg()[0]  # this machine may be shared: say how busy
                    print(f"{side} {i + 1}/{args.repeats}: {wall:.1f} s wall, {cpu:.1f} s CPU"
                          f" ({cpu / wall:.2f} cores){occupancy(data[side], args.jobs, wall)}"
                          f" (load average {load:.1f} at the end)", file=sys.stderr)
        finally:
            if made is not None:
                subprocess.run(["git", "worktree", "remove", "--force", str(made)], cwd=ROOT,
                               check=False)
    b, h = statistics.median(walls["base"]), statistics.median(walls["tree"])
    tasks = args.runs * 3
    print(f"evaluate {args.mission} --runs {args.runs} --jobs {args.jobs} --seed {args.seed}"
          f" ({tasks} runs), {'no recording' if args.no_out else '--out (record failures)'}; "
          f"medians of {args.repeats}")
    print(f"  base {base_tree}: {b:6.1f} s wall" + (
        f" (flying {statistics.median(flying['base']):.1f} s)" if flying["base"] else ""))
    print(f"  tree {ROOT}: {h:6.1f} s wall" + (
        f" (flying {statistics.median(flying['tree']):.1f} s)" if flying["tree"] else ""))
    cb, ch = statistics.median(cpus["base"]), statistics.median(cpus["tree"])
    print(f"  speed-up: {b / h:.2f}x wall; CPU seconds (the command and all its processes) "
          f"{cb:.1f} -> {ch:.1f}, {cb / ch:.2f}x")
    if args.no_out:
        print("  verdicts: not compared (--no-out)")
        return 0
    diff = compare(data["base"], data["tree"])
    n = len(verdicts(data["base"]))
    print(f"  verdicts (failure mode, ok): {n - len(diff)}/{n} identical")
    for line in diff:
        print(line)
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
