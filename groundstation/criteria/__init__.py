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

The flight's summary, the recording's review and the evaluation read them from here.
"""

from groundstation.criteria.criterion import Criterion, TruthCondition
from groundstation.criteria.outcome import StepOutcome
from groundstation.criteria.trace import FlightTrace

__all__ = ["Criterion", "FlightTrace", "StepOutcome", "TruthCondition"]
