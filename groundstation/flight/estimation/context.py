"""The one interface of the flight's state corrections, and what each tick tells them.

A correction takes this tick's :class:`~groundstation.flight.state.Measured` (SI, world
frame, docs/frames.md) and returns the view the rest of the tick uses; it may keep state from
tick to tick and may note a mission event (a ``/mission/event`` payload, docs/recording.md)
when it engages or lets go. It reads the mission only through :class:`CorrectionContext`:
what the executor said on the previous tick (the reference's stage and phase) and where the
vehicle touched the wall. It never sends, sleeps or records by itself.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from controllers.stages import Stage
from groundstation.flight.state import Measured
from groundstation.mission.executor import ExecutorOutput, MissionExecutor
from groundstation.mission.phases import MissionPhase

EventNote = Callable[[dict[str, Any]], None]
"""Where a correction's mission events go (the flight records them on ``/mission/event``)."""


@dataclass(slots=True)
class CorrectionContext:
    """The mission as the corrections see it at the start of a tick (before the executor
    runs this tick): the last reference, and the touch the executor recorded. A record
    nobody changes (not frozen: one is built every tick)."""

    has_reference: bool
    """False before the executor's first output."""
    stage: Stage
    """The last reference's perch sub-stage (``Stage.NONE`` before the first)."""
    phase: str
    """The last reference's phase, for the events ("" before the first)."""
    free_flight: bool
    """The executor's mission phase is free flight."""
    touch_x_m: float | None
    touch_y_m: float | None
    touch_z_m: float | None
    """Where the estimate was at the touch (world, m); None before a touch."""
    reference_z_m: float | None
    reference_vz_mps: float | None
    """The last reference's height (m) and vertical velocity (m/s, z up)."""

    @classmethod
    def of(cls, executor: MissionExecutor | None, last_out: ExecutorOutput | None,
           phase_now: MissionPhase | None = None) -> CorrectionContext:
        """From the executor (its ``phase`` and ``touch_*_m``) and its last output (None
        before the first tick); ``phase_now``: the executor's ``phase`` when the caller has
        just read it (the tick reads it anyway: a property that is not free)."""
        ref = last_out.reference if last_out is not None else None
        if ref is None:
            stage, phase, ref_z, ref_vz = _NO_STAGE, "", None, None
        else:
            stage, phase = ref.stage, ref.phase
            ref_z, ref_vz = float(ref.pos_m[2]), float(ref.vel_mps[2])
        if executor is None:
            return cls(last_out is not None, stage, phase, False, None, None, None, ref_z,
                       ref_vz)
        if phase_now is None:
            phase_now = executor.phase
        return cls(last_out is not None, stage, phase, phase_now == _FREE,
                   executor.touch_x_m, executor.touch_y_m, executor.touch_z_m, ref_z, ref_vz)


_NO_STAGE = Stage.NONE
_FREE = MissionPhase.FREE


class StateCorrection(Protocol):
    """One correction of the measured state (see the module docstring)."""

    def correct(self, measured: Measured, ctx: CorrectionContext) -> Measured:
        """This tick's corrected view of ``measured``."""
        ...
