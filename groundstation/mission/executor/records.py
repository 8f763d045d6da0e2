"""What the executor reports: its events, its per-tick output, and a step's verdict."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from controllers import Reference
from groundstation.mission.model import FailurePolicy
from groundstation.mission.phases import MissionPhase
from groundstation.mission.references import RefSample


class EventKind(StrEnum):
    """What happened, as recorded on ``/mission/event``."""

    START = "start"
    """A step started (detail: its kind)."""
    COMPLETE = "complete"
    """A step ended as it should (detail: its kind)."""
    TIMEOUT = "timeout"
    """The step failed: its ``timeout_s`` expired, or an approach or a close-in reached the
    geofence without seeing the wall. Its ``on_failure`` policy follows (detail: why, and the
    policy)."""
    GUARD = "guard"
    """An ``until:`` guard was met and ended the step (a success)."""
    ABORT = "abort"
    """The mission will fail: it lands first (a failure policy, the operator, a failsafe)."""
    CONTACT = "contact"
    CONTACT_LOST = "contact_lost"
    PERCHED = "perched"
    """From the contact detector (``groundstation.mission.detection``)."""
    DONE = "done"
    """The mission is over (detail: ``ok`` or ``failed``)."""
    PHASE = "phase"
    """The reference phase changed (detail: ``a -> b``)."""
    TOUCH = "touch"
    """The close-in judged the bumper on the wall (detail: the evidence) and the pitch-up
    starts; after an on-wall retry's climb: ``still on the wall …``."""
    RETRY = "retry"
    """A perch attempt failed (detail: why): the vehicle pitches back to a light press on the
    wall, climbs or sinks along it to the touch height and pitches up again."""
    ALIGN = "align"
    """The close-in paused off the wall until the estimated y settled (detail: the range),
    went on to the touch (detail: settled or not, after how long), or its y gate sent it back
    to the pause."""
    TOUCHDOWN = "touchdown"
    """A landing reached the floor before its reference did (detail: the height); the landing
    ends there and the flight stops the motors."""
    HOLD = "hold"
    RESUME = "resume"
    LAND = "land"
    """The operator's and the failsafes' commands (:meth:`MissionExecutor.hold` etc.)."""


EVENT_KINDS: tuple[str, ...] = tuple(EventKind)


Action = FailurePolicy
"""A step's failure policy (``on_failure``), which the flight session applies: the mission
file's own vocabulary (:class:`groundstation.mission.model.FailurePolicy`)."""


@dataclass(frozen=True, slots=True)
class MissionEvent:
    t_s: float
    """Loop time of the tick that produced it (s)."""
    step_index: int
    step_name: str
    event: str
    """One of :class:`EventKind`."""
    detail: str = ""


@dataclass(slots=True)
class ExecutorOutput:
    """One tick of the executor; read-only once made (one is built every tick, and a frozen
    dataclass's checked assignments cost twice a plain one's)."""

    reference: Reference
    phase: MissionPhase
    """``ground`` (not flying: before the first flying step, after landing or a cut), else
    the reference phase; the safety envelope keys its link-loss policy on it."""
    step_index: int
    step_name: str
    events: list[MissionEvent]
    action: Action | None
    """The failure policy to apply now (only on the tick it is decided), else None."""
    done: bool
    failed: bool
    """Set with ``done`` when the mission ends on a failure (cut, or abort once landed)."""
    activity: str = ""
    """What the reference is doing within the step (e.g. ``cruise``, ``pitch-up``, ``held``)."""
    sample: RefSample | None = None
    """The full reference sample, with θ̇ and θ̈ (for the recording)."""


class Status(StrEnum):
    RUNNING = "running"
    """The step goes on; its guards and timeout are checked."""
    REPLANNED = "replanned"
    """The step goes on with a new plan made this tick (a perch retry); its guards and
    timeout wait for the next tick."""
    COMPLETE = "complete"
    FAILED = "failed"


@dataclass(frozen=True, slots=True)
class Verdict:
    """What a step's logic says after a tick (see :class:`Status`); ``why`` for a failure."""

    status: Status
    why: str = ""


RUNNING = Verdict(Status.RUNNING)
REPLANNED = Verdict(Status.REPLANNED)
COMPLETE = Verdict(Status.COMPLETE)


def failed(why: str) -> Verdict:
    return Verdict(Status.FAILED, why)
