"""A corrupted-file corpus: every bad input is one clear ReviewInputError line."""

from __future__ import annotations

import os
import random
import shutil
from pathlib import Path

import pytest

from groundstation.review import ReviewInputError, open_recording
from groundstation.review.metrics import compute


def corpus(src: Path, d: Path) -> dict[str, Path]:
    data = src.read_bytes()
    out: dict[str, Path] = {}
    for frac in (0.02, 0.3, 0.7, 0.999):
        p = d / f"trunc_{int(frac * 1000)}.mcap"
        p.write_bytes(data[: int(len(data) * frac)])
        out[p.name] = p
    rnd = d / "random.mcap"
    rnd.write_bytes(random.Random(1).randbytes(50_000))
    zero = d / "zero.mcap"
    zero.write_bytes(b"")
    text = d / "notes.mcap"
    text.write_text("time,x\n0,1\n")
    part = d / "2026-12-12T10-31-07_hover.mcap.part"
    shutil.copy(src, part)
    out.update({"random": rnd, "zero": zero, "text": text, "part": part,
                "missing": d / "nothing.mcap"})
    return out


def test_every_bad_file_gets_one_clear_line(hover_log, tmp_path):
    for name, p in corpus(hover_log, tmp_path).items():
        with pytest.raises(ReviewInputError) as err:
            open_recording(p)
        msg = str(err.value)
        assert "\n" not in msg and str(p) in msg, name
        if name == "part":
            assert "groundstation recover" in msg
    with pytest.raises(ReviewInputError, match="0 bytes"):
        open_recording(tmp_path / "zero.mcap")


def test_damage_inside_a_chunk_is_reported_not_raised(hover_log, tmp_path):
    data = bytearray(hover_log.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 4000] = os.urandom(4000)
    p = tmp_path / "damaged.mcap"
    p.write_bytes(bytes(data))
    with pytest.raises(ReviewInputError) as err:
        compute(open_recording(p))
    assert str(p) in str(err.value)


def test_a_good_file_opens(hover_log):
    with open_recording(hover_log) as log:
        assert "/reference" in log.topics()
