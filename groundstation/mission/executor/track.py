"""The reference track: the segment the reference follows now, the stages planned after it,
and what the steps share about the wall.

**Continuity.** Every new segment starts from the current *reference* sample (p, v, a, θ, θ̇,
θ̈), never from the measured state, so r, ṙ and θ are continuous across steps, stages, guards,
timeouts and failure policies; the controllers see tracking error, not jumps. A stage is
planned as a builder (:class:`PlannedStage`) and built only when it starts, from the sample
the previous one ended on.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from controllers.stages import Phase, Stage
from groundstation.mission.detection import Telemetry
from groundstation.mission.executor.records import EventKind
from groundstation.mission.executor.states import WALL_STAGE_TRANSITIONS, StateMachine
from groundstation.mission.references import (
    RefSample,
    Segment,
    blend_duration_s,
    min_jerk_duration_s,
)

ACCEL_MPS2 = 1.0
"""Peak acceleration of the speed changes in free flight (approach cruise start and stop,
the stop of a hold)."""
MIN_SEGMENT_S = 0.3
"""Shortest move or stop, so that a tiny distance never becomes a violent one."""

Build = Callable[[RefSample, float], Segment]
"""Makes a stage's segment from the sample it starts on and the time (s)."""
Emit = Callable[[float, str, str], None]
"""Records an event: (time in s, kind, detail)."""


@dataclass(slots=True)
class PlannedStage:
    """One stage of a step: what the reference does (``activity``), in which reference
    phase, and how its segment is built when it starts."""

    activity: str
    phase: Phase
    build: Build


@dataclass(slots=True)
class WallContact:
    """What the perch learnt at its last touch; it outlives the perch step (the flight
    re-anchors the estimate on it until the vehicle is off the wall)."""

    attempt: int = 0
    """Touches made in the current perch step (1 at the first)."""
    z_m: float | None = None
    """The estimated height at the touch (level, the down ranger on the floor): the height
    while on the wall, where the estimate is off by decimetres."""
    y_m: float | None = None
    """The estimated y at the touch, the mean over the close-in's last
    ``TOUCH_Y_WINDOW_S``: the wall holds y from then on while the estimate drifts."""
    x_m: float | None = None
    """The estimated x at the touch (the wall holds it)."""

    def forget_touch(self) -> None:
        self.z_m = self.y_m = self.x_m = None


class Track:
    """The reference's segment and stage queue, its phase, the perch sub-stage, and the latest
    telemetry; the step logics plan on it and the executor samples it every tick."""

    def __init__(self, start: RefSample, emit: Emit) -> None:
        self.start = start
        """Where the reference rests before the first tick."""
        self.segment: Segment | None = None
        self.stages: deque[PlannedStage] = deque()
        self.activity = "idle"
        self.phase = Phase.FREE
        """The reference phase (the controllers' law family)."""
        self._wall_stage = StateMachine("wall stage", Stage.NONE, WALL_STAGE_TRANSITIONS)
        self.airborne = False
        self.last_tel: Telemetry | None = None
        """The latest telemetry seen (a stage built later plans from it)."""
        self.contact = WallContact()
        self._emit = emit
        self._sampled: tuple[Segment, float, RefSample] | None = None
        """The latest :meth:`current`: its (immutable) segment, instant and sample."""

    @property
    def wall_stage(self) -> Stage:
        """``Reference.stage`` while in the perch phase; set by the perch's stages and kept
        until the next close-in."""
        return self._wall_stage.state

    def set_wall_stage(self, stage: Stage) -> None:
        """Change the perch sub-stage (along ``WALL_STAGE_TRANSITIONS`` only)."""
        self._wall_stage.to(stage)

    def emit(self, t: float, event: str, detail: str = "") -> None:
        self._emit(t, event, detail)

    def current(self, t: float) -> RefSample:
        """The segment's sample at ``t``; asked again for the same segment and instant (the
        step logics and the executor's output, in one tick) the same sample, computed once,
        so read-only."""
        seg = self.segment
        assert seg is not None
        last = self._sampled
        if last is not None and last[0] is seg and last[1] == t:
            return last[2]
        s = seg.sample(t)
        self._sampled = (seg, t, s)
        return s

    @staticmethod
    def stop_s(s: RefSample) -> float:
        """Duration of a smooth stop from ``s`` at ``ACCEL_MPS2``."""
        return max(MIN_SEGMENT_S, blend_duration_s(s.speed_mps, ACCEL_MPS2))

    @staticmethod
    def move_s(distance_m: float, speed_mps: float) -> float:
        """Duration of a rest-to-rest move whose peak speed is ``speed_mps``."""
        return max(MIN_SEGMENT_S, min_jerk_duration_s(distance_m, speed_mps))

    def set_stages(self, stages: list[PlannedStage], t: float) -> None:
        """Replace the plan with ``stages``; the first starts now."""
        self.stages = deque(stages)
        self._next_stage(t)

    def advance(self, t: float) -> None:
        """Start each planned stage whose predecessor has finished by ``t``."""
        while self.stages and self.segment is not None and self.segment.finished(t):
            self._next_stage(t)

    def stages_done(self, t: float) -> bool:
        return not self.stages and self.segment is not None and self.segment.finished(t)

    def hold_stage(self, activity: str, phase: Phase | None = None) -> PlannedStage:
        """Stop smoothly where the reference is and stay (in the current phase by default)."""
        return PlannedStage(activity, phase or self.phase,
                            lambda s, t: Segment.stop(s, t, self.stop_s(s)))

    def _next_stage(self, t: float) -> None:
        stage = self.stages.popleft()
        s = self.current(t)
        self.segment = stage.build(s, t)
        self.activity = stage.activity
        if stage.phase != self.phase:
            self.emit(t, EventKind.PHASE, f"{self.phase} -> {stage.phase}")
            self.phase = stage.phase
