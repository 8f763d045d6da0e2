"""The vocabulary of a reference: its phase and its perch sub-stage.

The mission executor names them in :class:`controllers.types.Reference`; the controllers pick
their law by them; the flight's estimation and the recording read them. They are
:class:`enum.StrEnum`, so a member equals its string value and is recorded as that string
(``Stage.CONTACT_PITCH == "contact-pitch"``): recordings and their readers see the same text
as before, and no package spells the text itself.
"""

from __future__ import annotations

from enum import StrEnum


class Phase(StrEnum):
    """Which family of laws applies: ``free`` flight (take-off, approach, hover, land) or the
    ``perch`` (close-in, pitch-up, contact, hold)."""

    FREE = "free"
    PERCH = "perch"


class Stage(StrEnum):
    """The perch sub-stage; :attr:`NONE` outside the wall-contact stages.

    - ``close-in``: the last few centimetres to the wall, level, in angle mode.
    - ``contact-pitch``: the bumper is on the wall; pitch up about it in the firmware's RATE
      mode.
    - ``contact-hold``: perched (or changing θ) in rate mode.
    - ``wall-leave``: back in angle mode, pitching back to level on the wall; the height
      estimate is not trusted.
    - ``wall-settle``: level (or pressing) beside the wall while that estimate recovers.
    - ``wall-climb``: a retry's climb along the wall in angle mode, pressing it, z tracked.
    - ``back-off``: the release's free flight away from the wall (angle mode, phase free):
      it may pitch nose up as it needs to, where the close-in may not.

    Each member carries three constant facts as plain attributes, set once below the class
    (the controllers, the executor and the estimation read them every tick).
    """

    on_wall: bool
    """The vehicle is held by the wall: the flow and height estimates are not trusted as
    in free flight, and the free-flight failsafes that assume no contact do not apply."""
    rate_mode: bool
    """The firmware flies this stage in its RATE mode (pitch commanded as a rate)."""
    angle_on_wall: bool
    """On the wall, but back in the firmware's angle mode (leaving, settling, climbing)."""

    NONE = ""
    CLOSE_IN = "close-in"
    CONTACT_PITCH = "contact-pitch"
    CONTACT_HOLD = "contact-hold"
    WALL_LEAVE = "wall-leave"
    WALL_SETTLE = "wall-settle"
    WALL_CLIMB = "wall-climb"
    BACK_OFF = "back-off"


_RATE_MODE = frozenset({Stage.CONTACT_PITCH, Stage.CONTACT_HOLD, Stage.WALL_LEAVE})
_ANGLE_ON_WALL = frozenset({Stage.WALL_SETTLE, Stage.WALL_CLIMB})
_ON_WALL = _RATE_MODE | _ANGLE_ON_WALL

for _stage in Stage:
    _stage.rate_mode = _stage in _RATE_MODE
    _stage.angle_on_wall = _stage in _ANGLE_ON_WALL
    _stage.on_wall = _stage in _ON_WALL
del _stage
