"""The simple step kinds (take-off, hover and wait, pose changes) and the factory that makes
each step's logic."""

from __future__ import annotations

from controllers.stages import Phase
from groundstation.mission.detection import Telemetry
from groundstation.mission.executor.approach import ApproachStep
from groundstation.mission.executor.base import StepContext, StepLogic
from groundstation.mission.executor.landing import LandStep, ReleaseStep, Touchdown
from groundstation.mission.executor.perch import PerchStep
from groundstation.mission.executor.records import COMPLETE, RUNNING, Verdict
from groundstation.mission.executor.track import MIN_SEGMENT_S, PlannedStage
from groundstation.mission.model import PoseTarget
from groundstation.mission.references import RefSample, Segment

TAKEOFF_HEIGHT_M = 1.0
"""A take-off's height when the mission leaves it open (m)."""
TAKEOFF_S = 2.0
"""A take-off's duration when the mission leaves it open (s)."""
HOVER_S = 2.0
"""A hover's or a wait's duration when the mission leaves it open (s)."""

FLYING_KINDS = frozenset({"takeoff", "hover", "approach", "perch", "pose_change", "release"})
"""Step kinds that are flown: from the first of them the vehicle is airborne."""


class TakeoffStep(StepLogic):
    """Climb straight up to the step's height over its duration."""

    def start(self, t: float) -> None:
        step = self.ctx.step
        height = step.height_m if step.height_m is not None else TAKEOFF_HEIGHT_M
        dur = step.duration_s or TAKEOFF_S

        def build(s: RefSample, t0: float) -> Segment:
            goal = (s.pos_m[0], s.pos_m[1], height)
            return Segment.to_pose(s, t0, goal, 0.0, max(dur, MIN_SEGMENT_S))

        self.ctx.track.set_stages([PlannedStage("climb", Phase.FREE, build)], t)


class HoverStep(StepLogic):
    """Stop smoothly and stay for the step's duration (``hover`` and ``wait``)."""

    def start(self, t: float) -> None:
        track = self.ctx.track
        track.set_stages([track.hold_stage(self.ctx.step.kind)], t)

    def tick(self, t: float, tel: Telemetry | None) -> Verdict:
        step = self.ctx.step
        dur = step.duration_s if step.duration_s is not None else HOVER_S
        return COMPLETE if t - self.ctx.t0_s >= dur - 1e-9 else RUNNING


class PoseChangeStep(StepLogic):
    """Each target in turn: height and θ_d over its duration, x and y kept (on the wall, in
    the perch phase: the pose changes of a perched vehicle)."""

    def start(self, t: float) -> None:
        track = self.ctx.track
        stages = [self._stage(k, p) for k, p in enumerate(self.ctx.step.targets)]
        track.set_stages(stages or [track.hold_stage("pose")], t)

    def _stage(self, k: int, target: PoseTarget) -> PlannedStage:
        def build(s: RefSample, t0: float) -> Segment:
            goal = s.pos_m.copy()
            if target.z_m is not None:
                goal[2] = target.z_m
            theta = target.theta_d_rad if target.theta_d_rad is not None else s.theta_rad
            T = max(target.duration_s, MIN_SEGMENT_S)
            return Segment.to_pose(s, t0, goal, theta, T)

        track = self.ctx.track
        phase = track.phase if track.airborne else Phase.FREE
        return PlannedStage(f"pose {k + 1}", phase, build)


class UnknownStep(StepLogic):
    """A kind the loader would have rejected: hold rather than crash mid-flight."""

    def start(self, t: float) -> None:
        track = self.ctx.track
        track.set_stages([track.hold_stage(f"unknown {self.ctx.step.kind}")], t)


def make_logic(ctx: StepContext, touchdown: Touchdown) -> StepLogic:
    """The logic of ``ctx.step``'s kind."""
    kind = ctx.step.kind
    if kind == "takeoff":
        return TakeoffStep(ctx)
    if kind in ("hover", "wait"):
        return HoverStep(ctx)
    if kind == "approach":
        return ApproachStep(ctx)
    if kind == "perch":
        return PerchStep(ctx)
    if kind == "pose_change":
        return PoseChangeStep(ctx)
    if kind == "release":
        return ReleaseStep(ctx)
    if kind == "land":
        return LandStep(ctx, touchdown)
    return UnknownStep(ctx)
