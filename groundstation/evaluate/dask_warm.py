"""The Dask side of the warm workers: a worker plugin that runs
:func:`groundstation.evaluate.runner.warm_up` once in every worker of the cluster, those there
when the evaluation starts and those that join later. Imported only with ``--cluster`` (Dask
is an optional extra)."""

from __future__ import annotations

from typing import Any

from distributed import WorkerPlugin


class WarmWorkers(WorkerPlugin):
    """Warm each worker once (the flight stack, cflib, the simulator's kernels); registered
    under :attr:`name`, so that a second evaluation on the same cluster replaces it rather
    than adding another."""

    name = "groundstation-warm-up"

    def setup(self, worker: Any) -> None:
        from groundstation.evaluate.runner import warm_up

        warm_up()
