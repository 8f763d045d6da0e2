"""`groundstation review` end to end in a subprocess: clean messages and exit 2 on bad input."""

from __future__ import annotations

import json
import subprocess
import sys

from tests.review.test_loading import corpus


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "groundstation", "review", *args],
                          capture_output=True, text=True, timeout=60)


def test_bad_inputs_exit_2_with_one_line(hover_log, tmp_path):
    files = corpus(hover_log, tmp_path)
    r = _run(*[str(p) for p in files.values()][:1])
    assert r.returncode == 2
    for name, p in files.items():
        r = _run(str(p))
        assert r.returncode == 2, name
        assert "Traceback" not in r.stderr and r.stderr.count("\n") == 1, (name, r.stderr)
        assert r.stderr.startswith("groundstation review: ")


def test_one_log_and_several(hover_log, case1_log, tmp_path):
    r = _run(str(hover_log), "--json", "--csv", str(tmp_path / "csv"))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["summary"]["ok"] and "tracking" in out["metrics"]
    assert (tmp_path / "csv" / "reference.csv").exists()
    r = _run(str(hover_log), str(case1_log))
    assert r.returncode == 0 and "rmse free z" in r.stdout
