"""``recover`` only ever writes a new file: a complete recording is left byte for byte, a
``.part`` is salvaged beside it and moved only as a verified copy, a damaged chunk costs that
chunk. Real recordings (the acceptance mix, in small chunks so that a file has many)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from mcap.reader import make_reader

from groundstation.cli import main
from groundstation.recording import FlightLog, Recorder, recover
from groundstation.recording import recorder as recorder_module
from tests.recording.util import declare_log_blocks, emit

N = 20_000


def _tree(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete recording of 20 000 messages in some thirty 32 KiB chunks."""
    mp = pytest.MonkeyPatch()
    mp.setattr(recorder_module, "CHUNK_SIZE", 32 * 1024)
    try:
        rec = Recorder(tmp_path_factory.mktemp("good"), "recover me")
        rec.start()
        declare_log_blocks(rec)
        t0 = rec.timebase.now_ns()
        for k in range(N):
            assert emit(rec, k, t0 + k * 1_000_000)
        path = rec.close()
    finally:
        mp.undo()
    assert path is not None
    return path


def _chunks(path: Path) -> list:
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    return sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)


def _footerless(good: Path, folder: Path) -> tuple[Path, bytes]:
    """``good`` cut after its last chunk (what a crash leaves), as ``.mcap.part``."""
    last = _chunks(good)[-1]
    data = good.read_bytes()[:last.chunk_start_offset + last.chunk_length
                             + last.message_index_length]
    part = folder / "flight.mcap.part"
    part.write_bytes(data)
    return part, data


def test_a_complete_recording_is_left_byte_identical(good: Path, capsys):
    before = _tree(good.parent)
    assert main(["recover", str(good)]) == 0
    assert "already complete" in capsys.readouterr().out
    assert _tree(good.parent) == before


def test_recover_on_a_folder_of_good_flights_changes_nothing(good: Path, tmp_path: Path, capsys):
    folder = tmp_path / "logs"
    folder.mkdir()
    for name in ("a.mcap", "b.mcap", "c.recovered.mcap"):
        (folder / name).write_bytes(good.read_bytes())
    before = _tree(folder)
    assert main(["recover", *map(str, sorted(folder.iterdir()))]) == 0
    out = capsys.readouterr().out
    assert out.count("already complete") == 3
    assert _tree(folder) == before


def test_a_part_is_salvaged_beside_it_and_moved_only_as_a_copy(good: Path, tmp_path: Path):
    part, data = _footerless(good, tmp_path)
    result = recover(part)
    assert result.output == tmp_path / "flight.mcap" and result.chunks_lost == 0
    assert result.stopped_because == "end of file"
    assert not part.exists() and result.moved_to == tmp_path / "corrupt" / part.name
    assert result.moved_to.read_bytes() == data  # the source, byte for byte
    with FlightLog(result.output) as log:
        assert sum(log.message_counts().values()) == result.messages
        assert result.messages >= N  # the mix, and the recorder's self-reports
    assert recover(result.output).complete  # and the new file is complete


def test_one_damaged_chunk_costs_about_that_chunk(good: Path, tmp_path: Path):
    part, data = _footerless(good, tmp_path)
    chunks = _chunks(good)
    mid = chunks[len(chunks) // 2]
    damaged = bytearray(data)
    at = mid.chunk_start_offset + mid.chunk_length // 2
    for i in range(64):
        damaged[at + i] ^= 0xFF
    part.write_bytes(bytes(damaged))
    (tmp_path / "intact").mkdir()
    whole = recover(_footerless(good, tmp_path / "intact")[0], move_source=False)
    result = recover(part, move_source=False)
    assert len(chunks) >= 20 and result.chunks_lost == 1
    per_chunk = whole.messages / len(chunks)
    assert whole.messages - 2.5 * per_chunk <= result.messages < whole.messages
    assert part.read_bytes() == bytes(damaged)  # the source untouched


def test_a_damaged_mcap_is_salvaged_into_a_new_name_and_left_in_place(good: Path,
                                                                       tmp_path: Path):
    cut = tmp_path / "flight.mcap"
    part, data = _footerless(good, tmp_path)
    part.rename(cut)
    result = recover(cut)
    assert result.output == tmp_path / "flight.recovered.mcap"
    assert cut.read_bytes() == data and result.moved_to is None
    again = recover(cut)
    assert again.output == tmp_path / "flight.recovered-2.mcap"


def test_what_is_not_a_recording_is_refused_in_one_line(tmp_path: Path, capsys):
    text = tmp_path / "notes.mcap"
    text.write_text("not a recording\n")
    assert main(["recover", str(text), str(tmp_path), str(tmp_path / "missing.mcap")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and "not an MCAP recording" in err[0] and "directory" in err[1]
    assert text.read_text() == "not a recording\n"
