"""A worker's heap across runs: what a flight froze is released every few runs."""

from __future__ import annotations

import gc

import pytest

from groundstation.evaluate import runner


def test_a_worker_unfreezes_the_heap_every_few_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(runner, "_runs_frozen", 0)
    gc.freeze()  # what a flight does before take-off
    try:
        for _ in range(runner.UNFREEZE_EVERY_RUNS - 1):
            runner._release_frozen()
            assert gc.get_freeze_count() > 0  # the runs between pay no full collection
        runner._release_frozen()
        assert gc.get_freeze_count() == 0  # the next collection reaches the runs' garbage
        assert runner._runs_frozen == 0
    finally:
        gc.unfreeze()
