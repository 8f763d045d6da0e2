"""The executor's sub-states and the one rule they share: a state changes only along a
transition its table allows.

Each state machine here is a :class:`enum.StrEnum` (its member equals its text, so a log or a
test may compare it with a string) and a table of the transitions allowed from each state.
:class:`StateMachine` holds the current state; :meth:`StateMachine.to` is the only way to
change it, and an illegal transition raises :class:`IllegalTransition`: it is a bug in the
executor, never a flight condition.
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import StrEnum
from typing import Generic, TypeVar

from controllers.stages import Stage

S = TypeVar("S", bound=StrEnum)


class IllegalTransition(RuntimeError):
    """A state machine was asked for a transition its table does not allow."""


class StateMachine(Generic[S]):
    """A current state and the table of allowed transitions (``table[a]``: the states ``a``
    may go to)."""

    __slots__ = ("_name", "_state", "_table")

    def __init__(self, name: str, initial: S, table: Mapping[S, frozenset[S]]) -> None:
        self._name = name
        self._state = initial
        self._table = table

    @property
    def state(self) -> S:
        return self._state

    def to(self, new: S) -> None:
        """Go to ``new``; raises :class:`IllegalTransition` if the table does not allow it."""
        if new not in self._table.get(self._state, frozenset()):
            raise IllegalTransition(f"{self._name}: {self._state!r} -> {new!r}")
        self._state = new

    def __repr__(self) -> str:
        return f"StateMachine({self._name}: {self._state!r})"


class Mode(StrEnum):
    """What the executor as a whole is doing."""

    STEPS = "steps"
    """Walking the mission's steps."""
    LANDING = "landing"
    """A failure policy or a command is landing the vehicle; the steps are over."""
    HELD = "held"
    """Stopped where the reference was (a ``hold`` policy or an operator's hold)."""
    FINISHED = "finished"
    """The mission is over (``done``)."""


MODE_TRANSITIONS: Mapping[Mode, frozenset[Mode]] = {
    Mode.STEPS: frozenset({Mode.LANDING, Mode.HELD, Mode.FINISHED}),
    Mode.LANDING: frozenset({Mode.HELD, Mode.FINISHED}),
    Mode.HELD: frozenset({Mode.STEPS, Mode.LANDING}),
    Mode.FINISHED: frozenset(),
}


class ApproachState(StrEnum):
    """An approach step: to a target, or cruising along +x to the wall's stand-off."""

    TARGET = "target"
    """Flying to ``target_m`` (the step ends on arrival)."""
    CRUISE = "cruise"
    """Cruising along +x, watching the front range for the stand-off."""
    STOP = "stop"
    """Stopping at the stand-off (the step ends when the stop does)."""
    BLOCKED = "blocked"
    """Stopping short of the geofence without having seen the wall (the step fails)."""


APPROACH_TRANSITIONS: Mapping[ApproachState, frozenset[ApproachState]] = {
    ApproachState.TARGET: frozenset(),
    ApproachState.CRUISE: frozenset({ApproachState.STOP, ApproachState.BLOCKED}),
    ApproachState.STOP: frozenset(),
    ApproachState.BLOCKED: frozenset(),
}


class PerchState(StrEnum):
    """A perch step: close in level, pitch up on the wall, or retry along the wall."""

    CLOSE_IN = "close-in"
    """Level, in free flight, toward the wall until the touch (see ``close_in.py``)."""
    PITCH = "pitch"
    """On the wall: pitching up about the bumper, then holding the perch."""
    RETRY = "retry"
    """A failed attempt: back to a light press, settling and climbing along the wall."""


PERCH_TRANSITIONS: Mapping[PerchState, frozenset[PerchState]] = {
    PerchState.CLOSE_IN: frozenset({PerchState.PITCH}),
    PerchState.PITCH: frozenset({PerchState.RETRY}),
    PerchState.RETRY: frozenset({PerchState.CLOSE_IN, PerchState.PITCH}),
}


class AlignState(StrEnum):
    """The close-in's y pause (see ``align.py``)."""

    APPROACHING = ""
    """Not paused yet: closing in toward the pause's range."""
    HOLD = "hold"
    """Paused: holding the range, level, until the estimated y settles."""
    CLOSING = "closing"
    """Closing in after the pause: the touch comes wherever y is."""


ALIGN_TRANSITIONS: Mapping[AlignState, frozenset[AlignState]] = {
    AlignState.APPROACHING: frozenset({AlignState.HOLD}),
    AlignState.HOLD: frozenset({AlignState.HOLD, AlignState.CLOSING}),
    AlignState.CLOSING: frozenset({AlignState.HOLD}),
}


WALL_STAGE_TRANSITIONS: Mapping[Stage, frozenset[Stage]] = {
    # a close-in starts from wherever the last wall contact ended
    Stage.NONE: frozenset({Stage.NONE, Stage.CONTACT_PITCH}),
    Stage.CONTACT_PITCH: frozenset({Stage.CONTACT_HOLD, Stage.WALL_LEAVE, Stage.NONE}),
    Stage.CONTACT_HOLD: frozenset({Stage.WALL_LEAVE, Stage.NONE}),
    # leaving again: a release or a landing resumed after a hold while leaving
    Stage.WALL_LEAVE: frozenset({Stage.WALL_LEAVE, Stage.WALL_SETTLE, Stage.NONE}),
    Stage.WALL_SETTLE: frozenset({Stage.WALL_LEAVE, Stage.WALL_CLIMB, Stage.NONE}),
    # a retry's climb ends in a new pitch-up (still on the wall) or a new close-in
    Stage.WALL_CLIMB: frozenset({Stage.CONTACT_PITCH, Stage.WALL_LEAVE, Stage.NONE}),
    # never the held stage: the reference says close-in from the perch step's own state,
    # back-off from the release's activity (both in free flight)
    Stage.CLOSE_IN: frozenset(),
    Stage.BACK_OFF: frozenset(),
}
"""The perch sub-stage (``Reference.stage`` in the perch phase): touch, pitch-up, hold,
leave, settle, and a retry's climb back to a pitch-up."""
