"""A tick's records as rows (``Recorder.record_rows``): the flight queues a tuple of values and
the function that makes the payloads; the writer calls it when it writes them, so a deferring
recorder whose recording is not kept never makes them, and one that is kept makes each once."""

from __future__ import annotations

import time
from pathlib import Path

from groundstation.recording import FlightLog, Recorder

calls: list[int] = []


def _messages(values: tuple) -> list[tuple[str, dict]]:
    calls.append(values[0])
    return [("/loop/timing", {"tick": values[0]}), ("/reference", {"step": values[1]})]


def _fly(rec: Recorder, n: int) -> None:
    rec.start()
    t = rec.timebase.now_ns()
    for k in range(n):
        assert rec.record_rows(t + k, _messages, (k, f"s{k}"))


def test_rows_not_kept_are_never_made_into_payloads(tmp_path: Path):
    calls.clear()
    rec = Recorder(tmp_path, "rows", defer=True)
    _fly(rec, 200)
    time.sleep(0.05)  # the writer has taken the queue: it holds, it does not make payloads
    assert calls == []
    assert rec.close("completed", keep=False) is None
    assert calls == [] and list(tmp_path.iterdir()) == []


def test_rows_kept_are_written_once_each_at_their_time(tmp_path: Path):
    calls.clear()
    rec = Recorder(tmp_path, "rows", defer=True)
    _fly(rec, 200)
    final = rec.close("failed", keep=True)
    assert final is not None, rec.stats.error
    assert calls == list(range(200))
    with FlightLog(final) as log:
        timing = list(log.messages("/loop/timing"))
        refs = [s.data["step"] for s in log.messages("/reference")]
    assert [s.data["tick"] for s in timing] == list(range(200))
    assert [s.log_time_ns for s in timing] == sorted(s.log_time_ns for s in timing)
    assert refs == [f"s{k}" for k in range(200)]
