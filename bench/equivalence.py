"""Behaviour unchanged? Fly the same lockstep seeds at two commits and compare, message by
message, the setpoints sent (``/cf/setpoint``) and the mission events (``/mission/event``).

    uv run python bench/equivalence.py --base REV [--seeds 0-39]
        [--missions perch_fixed,perch_pose_change,hover] [--workers 2]

A mission written ``perch_fixed~chnn`` flies ``groundstation evaluate``'s randomised
scenario of index ``seed`` (evaluation seed 0: vehicle, wind, noise, link loss and latency)
with that controller, as an evaluation's run does; e.g. ``--missions
perch_fixed~chnn,perch_fixed~fl,perch_fixed~pid --seeds 0-9``.

``--base REV`` checks REV out into a temporary git worktree, syncs its environment with
``uv sync --frozen`` and flies the seeds there; then flies them in this working tree; then
prints, per mission, how many flights are identical and, for the first difference of each
differing flight, the topic, the message index and both payloads. Exit 0 when every flight
is identical, 1 otherwise.

``capture`` (what each side runs) flies the seeds in the tree the script is run from and
writes one JSON line per flight: mission, seed, verdict, and the SHA-256 of each topic's
messages (log time relative to the first message, and the payload: a JSON payload by its
values, so that a change of JSON encoder alone is no difference; other payloads by their
bytes). It uses only ``groundstation.mission.loader.load`` and
``groundstation.flight.session.FlightSession`` / ``FlightOptions``, the entry points both
sides of a refactor keep.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
TOPICS = ("/cf/setpoint", "/mission/event")
DEFAULT_MISSIONS = "perch_fixed,perch_pose_change,hover"


def _canonical(data: bytes) -> bytes:
    """A JSON payload as its values (sorted keys, no spaces), so that an encoder that writes
    the same values with other whitespace or key order compares equal; other bytes as they
    are."""
    try:
        return json.dumps(json.loads(data), sort_keys=True, separators=(",", ":")).encode()
    except ValueError:
        return data


def _fly_one(job: tuple[str, str, int]) -> dict[str, object]:
    """Fly one seed in the tree at ``job[0]`` and digest its recording."""
    tree, mission_name, seed = job
    sys.path.insert(0, tree)
    from mcap.reader import make_reader

    from groundstation.flight.session import FlightOptions, FlightSession
    from groundstation.mission import loader

    file_name, _, controller = mission_name.partition("~")
    mission = loader.load(str(Path(tree) / "missions" / f"{file_name}.yaml"))
    with tempfile.TemporaryDirectory() as tmp:
        if controller:  # evaluate's randomised scenario ``seed`` (its seed 0), as it flies it
            from groundstation.evaluate.scenarios import draw

            sc = draw(0, seed)
            opts = FlightOptions(uri=sc.uri(mission.vehicle.mass_kg), controller=controller,
                                 speed="max", seed=sc.sim_seed, log_dir=tmp, record=True)
        else:
            opts = FlightOptions(speed="max", seed=seed, log_dir=tmp, record=True)
        result = FlightSession(mission, opts).run()
        (path,) = Path(tmp).glob("*.mcap")
        digests = {t: hashlib.sha256() for t in TOPICS}
        counts = dict.fromkeys(TOPICS, 0)
        t0: int | None = None
        first: dict[str, list[str]] = {t: [] for t in TOPICS}
        with path.open("rb") as f:
            for _schema, channel, message in make_reader(f).iter_messages(topics=list(TOPICS)):
                t0 = message.log_time if t0 is None else t0
                rel = message.log_time - t0
                digests[channel.topic].update(rel.to_bytes(8, "little", signed=True))
                data = _canonical(message.data)
                digests[channel.topic].update(data)
                counts[channel.topic] += 1
                # Keep a short running record so a difference can be located afterwards.
                first[channel.topic].append(
                    hashlib.sha256(rel.to_bytes(8, "little", signed=True) + data)
                    .hexdigest()[:12]
                )
    return {
        "mission": mission_name,
        "seed": seed,
        "ok": bool(result.ok),
        "reason": str(result.reason),
        "digest": {t: digests[t].hexdigest() for t in TOPICS},
        "count": counts,
        "trail": first,
    }


def capture(seeds: list[int], missions: list[str], workers: int, out: Path) -> None:
    jobs = [(str(ROOT), m, s) for m in missions for s in seeds]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool, out.open("w") as f:
        for row in pool.map(_fly_one, jobs):
            f.write(json.dumps(row) + "\n")
    print(f"captured {len(jobs)} flights in {time.perf_counter() - t0:.0f} s -> {out}",
          file=sys.stderr)


def _run_side(tree: Path, args: argparse.Namespace, out: Path) -> None:
    script = tree / "bench" / "_equivalence_capture.py"
    shutil.copy(__file__, script)
    try:
        env = dict(os.environ, UV_PROJECT_ENVIRONMENT=str(tree / ".venv"))
        subprocess.run(["uv", "sync", "--frozen", "--quiet"], cwd=tree, env=env, check=True)
        subprocess.run(
            ["uv", "run", "--frozen", "python", str(script), "capture", "--seeds", args.seeds,
             "--missions", args.missions, "--workers", str(args.workers), "--out", str(out)],
            cwd=tree, env=env, check=True,
        )
    finally:
        script.unlink(missing_ok=True)


def _load(path: Path) -> dict[tuple[str, int], dict]:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return {(r["mission"], r["seed"]): r for r in rows}


def compare(base: dict, head: dict) -> int:
    missions = sorted({m for m, _ in base})
    bad = 0
    for mission in missions:
        keys = sorted(k for k in base if k[0] == mission)
        same = 0
        for key in keys:
            b, h = base[key], head.get(key)
            if h is not None and b["digest"] == h["digest"]:
                same += 1
                continue
            bad += 1
            if h is None:
                print(f"  {mission} seed {key[1]}: missing on this side")
                continue
            for topic in TOPICS:
                tb, th = b["trail"][topic], h["trail"][topic]
                idx = next((i for i, (x, y) in enumerate(zip(tb, th, strict=False)) if x != y),
                           min(len(tb), len(th)))
                if tb != th:
                    print(f"  {mission} seed {key[1]}: {topic} differs from message {idx} "
                          f"({len(tb)} base, {len(th)} head); verdict {b['ok']} -> {h['ok']}")
        oks = sum(base[k]["ok"] for k in keys)
        print(f"{mission}: {same}/{len(keys)} flights identical "
              f"(setpoints and events; base missions ok {oks}/{len(keys)})")
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", nargs="?", default="compare", choices=("compare", "capture"))
    ap.add_argument("--base", help="the commit to compare this working tree against")
    ap.add_argument("--base-file", type=Path, help="a capture of the base made earlier")
    ap.add_argument("--seeds", default="0-39")
    ap.add_argument("--missions", default=DEFAULT_MISSIONS)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    from perch_seeds import _seeds  # the same seed-list syntax (bench/perch_seeds.py)

    seeds, missions = _seeds(args.seeds), args.missions.split(",")
    if args.mode == "capture":
        capture(seeds, missions, args.workers, args.out or Path("equivalence.jsonl"))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        tmpdir = Path(tmp)
        if args.base_file:
            base_file = args.base_file
        elif args.base:
            wt = tmpdir / "base"
            subprocess.run(["git", "worktree", "add", "--detach", "--quiet", str(wt), args.base],
                           cwd=ROOT, check=True)
            try:
                base_file = tmpdir / "base.jsonl"
                _run_side(wt, args, base_file)
            finally:
                subprocess.run(["git", "worktree", "remove", "--force", str(wt)], cwd=ROOT,
                               check=False)
        else:
            ap.error("compare needs --base REV or --base-file FILE")
        head_file = args.out or tmpdir / "head.jsonl"
        capture(seeds, missions, args.workers, head_file)
        wanted = {(m, s) for m in missions for s in seeds}
        base = {k: v for k, v in _load(base_file).items() if k in wanted}
        return compare(base, _load(head_file))


if __name__ == "__main__":
    sys.exit(main())
