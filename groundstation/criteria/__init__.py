"""The end-of-flight criteria, computed once, on a typed per-tick trace.

- :mod:`~groundstation.criteria.trace`: :class:`FlightTrace`, the flight's ticks (and the
  simulator's truth) as named numpy columns; the flight appends to it every tick.
- :mod:`~groundstation.criteria.criterion`: the criteria's names (:class:`Criterion`,
  :class:`TruthCondition`); :mod:`~groundstation.criteria.outcome`: how a step ended
  (:class:`StepOutcome`).
- :mod:`~groundstation.criteria.steps`: the ground station's criteria per step (they decide
  the exit code) and the steps' spans.
- :mod:`~groundstation.criteria.truth`: the perch check on the simulator's ground truth.
- :mod:`~groundstation.criteria.tracking`: tracking RMSE and thrust figures.

- :mod:`~groundstation.criteria.display`: the criteria and figures in a pilot's units.

The flight's summary, the recording's review and the evaluation read them from here. The
names and their display import no numpy (a summary printed by the parent of a flight
process needs no more); :class:`FlightTrace` is imported when first asked for.
"""

from typing import Any

from groundstation.criteria.criterion import Criterion, Op, TruthCondition, Unit
from groundstation.criteria.outcome import StepOutcome

__all__ = ["Criterion", "FlightTrace", "Op", "StepOutcome", "TruthCondition", "Unit"]


def __getattr__(name: str) -> Any:
    if name == "FlightTrace":
        from groundstation.criteria.trace import FlightTrace

        return FlightTrace
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
