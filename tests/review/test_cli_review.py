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
    png = tmp_path / "fig" / "hover.png"  # drawn in a process of its own, beside the text
    r = _run(str(hover_log), "--json", "--csv", str(tmp_path / "csv"), "--png", str(png))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["summary"]["ok"] and "tracking" in out["metrics"]
    assert (tmp_path / "csv" / "reference.csv").exists()
    assert png.read_bytes().startswith(b"\x89PNG\r\n\x1a\n") and png.stat().st_size > 50_000
    r = _run(str(hover_log), str(case1_log))
    assert r.returncode == 0 and "rmse free z" in r.stdout


def _review(capsys, *args: str) -> tuple[int, str, str]:
    from groundstation.cli import main

    code = main(["review", *args])
    out, err = capsys.readouterr()
    return code, out, err


def test_output_paths_that_cannot_or_must_not_be_written_are_one_line_exit_2(
        hover_log, tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    png = tmp_path / "old.png"
    png.write_bytes(b"not a figure")
    cases = {
        ("--png", str(png)): "exists (--force overwrites it)",
        ("--png", str(tmp_path)): "is a directory",
        ("--png", str(afile / "x.png")): "is not a directory",
        ("--csv", str(afile)): "is a file; --csv takes a directory",
        ("--csv", str(afile / "sub")): "is not a directory",
    }
    for args, why in cases.items():
        code, out, err = _review(capsys, str(hover_log), *args)
        assert code == 2 and out == "", args
        assert err.startswith(f"groundstation review: {args[0]} {args[1]}: ") and why in err
        assert err.count("\n") == 1, err
    assert png.read_bytes() == b"not a figure"  # refused, untouched


def test_csv_refuses_to_overwrite_without_force(hover_log, tmp_path, capsys):
    out_dir = tmp_path / "csv" / "deep"  # parents are made
    out_dir.mkdir(parents=True)
    (out_dir / "reference.csv").write_text("mine\n")
    (out_dir / "notes.txt").write_text("kept\n")
    code, out, err = _review(capsys, str(hover_log), "--csv", str(out_dir))
    assert code == 2 and out == ""
    assert err == f"groundstation review: --csv {out_dir}: already holds reference.csv " \
        "(--force overwrites)\n"
    assert (out_dir / "reference.csv").read_text() == "mine\n"
    code, out, _ = _review(capsys, str(hover_log), "--csv", str(out_dir), "--force")
    assert code == 0 and out.startswith("csv: ")
    assert (out_dir / "reference.csv").read_text().startswith("log_time_ns,t_s,")
    assert (out_dir / "notes.txt").read_text() == "kept\n"
