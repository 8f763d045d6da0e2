"""The names of the success criteria (the ground station's per step, and the conditions of
the simulator-truth perch check), and the vocabulary of a criterion's record: the direction
of its rule (:class:`Op`) and the unit of its value and limit (:class:`Unit`).

They are :class:`enum.StrEnum`, so a member equals, prints and serialises as its text: the
flight's result, its JSON, the review's reading of a recorded reason and the evaluation's
tables carry the same text as the names themselves, and no package spells that text.
"""

from __future__ import annotations

from enum import StrEnum


class Op(StrEnum):
    """Which way a criterion's rule points: it holds when ``value OP limit``."""

    LE = "≤"
    GE = "≥"
    LT = "<"
    GT = ">"
    EQ = "="

    def holds(self, value: float, limit: float, slack: float = 0.0) -> bool:
        """``value OP limit``, ``slack`` (≥ 0, in the value's unit) allowed in the rule's
        favour: ``value ≥ limit − slack``, ``value ≤ limit + slack``, ``|value − limit| ≤
        slack``."""
        if self is Op.LE:
            return value <= limit + slack
        if self is Op.LT:
            return value < limit + slack
        if self is Op.GE:
            return value >= limit - slack
        if self is Op.GT:
            return value > limit - slack
        return abs(value - limit) <= slack


class Unit(StrEnum):
    """The SI unit a criterion's value and limit are recorded in (the summaries show them in
    a pilot's units: :mod:`groundstation.criteria.display`)."""

    M = "m"
    S = "s"
    RAD = "rad"


class Criterion(StrEnum):
    """A success criterion of one mission step, judged on what the ground station measured
    (the estimate, the rangers, the perched detection); see :mod:`groundstation.criteria.steps`.
    The member's text is the key in the flight's result and reason; :attr:`label` is what a
    summary calls it.
    """

    HEIGHT = "height"
    """take-off: |z − height| at the step's end (m)."""
    POSITION = "position"
    """approach: ‖p − target‖ at the step's end (m)."""
    PERCHED_HOLD = "perched_hold"
    """perch: the longest continuous perched detection against the step's ``hold_s`` (s)."""
    THETA = "theta"
    """perch: max |θ − θd| over the last perched run (rad)."""
    POSITION_YZ = "position_yz"
    """perch: (y, z) against the approach target, y where it touched, z while perched (m)."""
    LANDED = "landed"
    """land: z at the step's end (m)."""

    @property
    def label(self) -> str:
        """The criterion as a summary names it: what its value measures."""
        return _LABELS[self]


_LABELS = {
    Criterion.HEIGHT: "height error",
    Criterion.POSITION: "position error",
    Criterion.PERCHED_HOLD: "held",
    Criterion.THETA: "θ error",
    Criterion.POSITION_YZ: "(y, z) error",
    Criterion.LANDED: "landed height",
}


class TruthCondition(StrEnum):
    """A condition of the perch check on the simulator's ground truth (see
    docs/perch-physics.md, the perched state); each is judged per tick."""

    CONTACT = "contact N > 0.05 N"
    """The wall's normal force above 0.05 N, gaps of contact loss up to 50 ms bridged."""
    STICK = "stick"
    """The bumper is not sliding and the friction is inside the friction cone μs·N."""
    THETA = "|θ-θd| < 0.1"
    """The pitch within 0.1 rad of the perch's θd."""
    ROLL_YAW = "|φ|,|ψ| < 0.1"
    """Roll and yaw within 0.1 rad of level."""
    SPEED = "|v| < 0.05"
    """The speed under 0.05 m/s."""
    Z = "z ±0.05"
    """The height within 5 cm of the target's."""
    Y = "y ±0.05"
    """The position along the wall within 5 cm of the target's."""
    TILT = "tilt < 60°"
    """The tilt (the angle between the body's z axis and the world's) under 60°."""
    THRUST = "thrust < cap"
    """The commanded thrust below the cap."""
