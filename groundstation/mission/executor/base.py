"""The interface between the executor's core and a step kind's logic.

The core starts a step by making its logic (:func:`groundstation.mission.executor.steps.
make_logic`) and calling :meth:`StepLogic.start`; then, once a tick while the step runs,
:meth:`StepLogic.tick` plans on the shared :class:`~.track.Track` and says how the step
stands (:class:`~.records.Verdict`). The core checks the step's ``until:`` guard and its
timeout after the verdict, and applies the failure policy.
"""

from __future__ import annotations

from dataclasses import dataclass

from groundstation.mission.detection import ContactDetector, Telemetry
from groundstation.mission.executor.config import ExecutorConfig
from groundstation.mission.executor.records import COMPLETE, RUNNING, Verdict
from groundstation.mission.executor.track import Track
from groundstation.mission.model import Mission, Step


@dataclass(frozen=True, slots=True)
class StepContext:
    """What a step's logic may read and plan on."""

    track: Track
    mission: Mission
    step: Step
    index: int
    """The step's index in ``mission.steps``."""
    t0_s: float
    """When the step started (loop time, s)."""
    config: ExecutorConfig
    detector: ContactDetector


class StepLogic:
    """A step kind's logic; the default ends the step when its planned stages have."""

    def __init__(self, ctx: StepContext) -> None:
        self.ctx = ctx

    @property
    def closing_in(self) -> bool:
        """The step is a perch closing in (level, free flight, toward the wall): a landing
        from here backs off the wall first, and the reference's stage says ``close-in``."""
        return False

    def start(self, t: float) -> None:
        """Plan the step's first stages at ``t``."""
        raise NotImplementedError

    def tick(self, t: float, tel: Telemetry | None) -> Verdict:
        """Once a tick while the step runs (``tel`` None: no telemetry yet or now)."""
        return COMPLETE if self.ctx.track.stages_done(t) else RUNNING
