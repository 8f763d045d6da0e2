"""The accumulator protocol and the single pass that feeds several of them.

Summary and metrics each need a handful of topics; running them as accumulators over one
``iter_batches`` pass decompresses every chunk once, not once per question.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

from groundstation.recording.reader import FlightLog
from groundstation.review.scan import Batch, iter_batches


class Accumulator(Protocol):
    """Reduces the batches of its ``topics`` (in file order); ``result`` once at the end."""

    topics: tuple[str, ...]

    def feed(self, batch: Batch) -> None: ...

    def result(self) -> Mapping[str, Any]: ...


def run(log: FlightLog, *accumulators: Accumulator) -> list[Any]:
    """Feed every accumulator its topics in one pass; their results, in order."""
    routes: dict[str, list[Accumulator]] = {}
    for acc in accumulators:
        for topic in acc.topics:
            routes.setdefault(topic, []).append(acc)
    for batch in iter_batches(log, routes):
        for acc in routes[batch.topic]:
            acc.feed(batch)
    return [acc.result() for acc in accumulators]
