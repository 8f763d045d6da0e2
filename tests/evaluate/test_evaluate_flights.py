"""Evaluations that fly: the CLI end to end, the +25 % mass regression, the Dask path."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from groundstation.cli import main
from groundstation.evaluate.runner import make_tasks, run_task, run_tasks
from groundstation.evaluate.scenarios import Scenario, sample

ROOT = Path(__file__).resolve().parents[2]
HOVER = str(ROOT / "missions" / "hover.yaml")


@pytest.fixture(scope="module")
def short_hover(tmp_path_factory: pytest.TempPathFactory) -> str:
    """hover.yaml with a 1 s hover (6 s a flight, not 10): for the tests of the evaluation's
    machinery (the CLI, the pools, the warm workers), where the flight's length is not the
    point. The +25 % mass regression flies the shipped mission."""
    text = Path(HOVER).read_text(encoding="utf-8")
    short = text.replace("  - hover:\n      duration_s: 5\n", "  - hover:\n      duration_s: 1\n")
    assert short != text
    path = tmp_path_factory.mktemp("missions") / "hover.yaml"
    path.write_text(short, encoding="utf-8")
    return str(path)


def test_two_runs_two_controllers_through_the_cli(tmp_path, capsys, short_hover):
    out = tmp_path / "ev"
    code = main(["evaluate", short_hover, "--controllers", "chnn,fl", "--runs", "2", "--jobs", "2",
                 "--seed", "3", "--out", str(out), "--record", "all", "--quiet"])
    assert code == 0
    text = capsys.readouterr().out
    assert "| chnn |" in text and "| fl |" in text
    data = json.loads((out / "evaluation.json").read_text())
    assert set(data["controllers"]) == {"chnn", "fl"}
    assert len(data["runs"]) == 4
    for r in data["runs"]:
        assert r["failure"] and "rmse_z_m" in r["metrics"], r.get("error")
        assert r["log_path"] and Path(r["log_path"]).is_file()  # --record all: openable
    pairs = {}
    for r in data["runs"]:
        pairs.setdefault(r["index"], []).append(r["scenario"])
    assert all(a == b for a, b in pairs.values())  # the same scenario for both controllers
    assert (out / "evaluation.md").read_text().startswith("`groundstation evaluate")
    assert (out / "evaluation.png").stat().st_size > 10_000


def test_bad_input_exits_2(tmp_path, capsys):
    assert main(["evaluate", HOVER, "--controllers", "chnn,lqr", "--quiet"]) == 2
    assert main(["evaluate", str(tmp_path / "missing.yaml"), "--runs", "1", "--quiet"]) == 2


def test_plus_25_percent_mass_chnn_altitude_rmse_below_fl():
    """The issue's CI regression: true mass 1.25 × the controllers' model (40 g against 32 g),
    everything else nominal, hover mission, sim seed 1. Measured: ChNN z RMSE 3.3 cm,
    FL+PD 21 cm (FL+PD also misses the take-off height criterion)."""
    sc = Scenario.nominal(1, name="mass+25%", mass_scale=1.25)
    rmse = {}
    for c in ("chnn", "fl"):
        r = run_task({"mission": HOVER, "controller": c, "scenario": sc.to_dict()})
        assert "error" not in r, r.get("error")
        rmse[c] = r["metrics"]["rmse_z_m"]
    assert rmse["chnn"] < rmse["fl"]
    assert rmse["chnn"] <= 0.6 * rmse["fl"]  # the target ratio, on this case


def _warm() -> bool:
    import sys

    return "groundstation.sim" in sys.modules and "groundstation.flight.session" in sys.modules


def test_dask_local_two_worker_cluster_runs_the_same_tasks_on_warm_workers(capsys,
                                                                          short_hover):
    """Two worker processes, as on two machines: the tasks come back in order, each worker
    was warmed by the plugin, and the command line's ``--cluster ADDRESS`` path works."""
    distributed = pytest.importorskip("dask.distributed")
    tasks = make_tasks(short_hover, ["chnn"], sample(2, seed=5))
    told = []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        got = run_tasks(tasks, cluster=client, started=lambda n, w: told.append((n, w)))
        warm = client.run(_warm)
        code = main(["evaluate", short_hover, "--controllers", "fl", "--runs", "1", "--cluster",
                     cluster.scheduler_address])
    assert told == [(2, "2 Dask threads on 2 workers")]
    assert len(warm) == 2 and all(warm.values()), warm
    assert [r["index"] for r in got] == [0, 1]
    for r in got:
        assert "error" not in r, r.get("error")
        assert r["failure"] and r["metrics"]
    assert [r["scenario"] for r in got] == [t["scenario"] for t in tasks]
    assert got[0]["uri"] != got[1]["uri"]
    assert code == 0
    captured = capsys.readouterr()
    assert "| fl |" in captured.out
    assert "on 2 workers" in captured.err and "\x1b" not in captured.err  # plain: not a tty


def test_a_warm_worker_flies_a_task_as_a_fresh_one_does(short_hover):
    """The worker keeps the checked mission and its imports between runs: the second run of
    a task must repeat the first (the lockstep flight is deterministic), and a task that
    carries no mission text reads the file."""
    (task,) = make_tasks(short_hover, ["fl"], sample(1, seed=7))
    first, second = run_task(task), run_task(task)
    from_file = run_task({k: v for k, v in task.items() if k != "mission_text"})  # type: ignore[misc]
    for r in (first, second, from_file):
        assert "error" not in r, r.get("error")
    keys = ("ok", "failure", "duration_s", "metrics", "truth", "loop", "steps")
    assert {k: second[k] for k in keys} == {k: first[k] for k in keys}
    assert {k: from_file[k] for k in keys} == {k: first[k] for k in keys}
