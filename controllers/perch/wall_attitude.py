"""Roll and yaw while the wall holds the vehicle: the yaw follow and the roll hold.

On the wall the bumper's friction holds the yaw, and a rotation about the wall normal (at
1 rad mostly one about body z) is the only way the airframe can still turn. The firmware's
loops know nothing of the wall: its yaw setpoint and its roll hold must be steered so that they
do not fight it (docs/perch-physics.md, rate mode).
"""

from __future__ import annotations

import math

from controllers.base import OutputStage, wrap_pi
from controllers.types import RateLoopState

_isfinite = math.isfinite

YAW_FOLLOW_PER_S = 5.0
"""Rate (1/s) at which the yaw-rate command moves the firmware's yaw setpoint onto the
measured yaw on the wall. The wall's friction holds the yaw; a yaw loop held against it winds
its integrator up until two diagonal motors saturate and the pitch hold is lost."""

ROLL_HOLD_PER_S = 2.0
"""Rate-mode stages: the roll-rate command turns the roll back toward its value at the
stages' entry at this rate beyond :data:`ROLL_BAND_RAD` (deg/s per deg)."""

ROLL_BAND_RAD = 0.05
"""The roll hold acts only this far from the entry's roll, rad: a roll the wall holds still is
left alone, since a rate asked against it would wind the firmware's roll-rate integral up to
its limit, a couple that takes the hold's motor headroom."""

ROLL_RATE_MAX_DPS = 30.0
"""Bound of the roll hold's rate command, deg/s."""


class WallYaw:
    """The host's copy of the firmware's yaw setpoint on the wall, and the rate that moves it
    onto the measured yaw."""

    __slots__ = ("following", "setpoint_rad", "stage")

    def __init__(self, stage: OutputStage) -> None:
        self.stage = stage
        self.setpoint_rad = 0.0
        """Host copy of the firmware's yaw setpoint (which integrates the commanded rate)."""
        self.following = False
        """The last tick was on the wall (its yaw followed): :attr:`setpoint_rad` is
        current."""

    def reset(self) -> None:
        self.setpoint_rad = 0.0
        self.following = False

    def sync(self, loop: RateLoopState | None, yaw: float) -> None:
        """The copy from the logged yaw setpoint if there is one, else the measured yaw."""
        if loop is not None and _isfinite(loop.yaw_setpoint_rad):
            self.setpoint_rad = wrap_pi(loop.yaw_setpoint_rad)
        else:
            self.setpoint_rad = yaw if _isfinite(yaw) else 0.0

    def release(self) -> None:
        """Off the wall: the yaw law holds the yaw, the copy goes stale."""
        self.following = False

    def follow(self, yaw: float, dt_s: float) -> float:
        """The yaw rate (CCW rad/s) that moves the firmware's yaw setpoint onto the measured
        yaw at :data:`YAW_FOLLOW_PER_S`, within the output stage's yaw-rate limit."""
        self.following = True
        if not (_isfinite(yaw) and _isfinite(dt_s)) or dt_s < 0.0:
            return 0.0
        lim = self.stage.yaw_max_radps
        rate = YAW_FOLLOW_PER_S * wrap_pi(yaw - self.setpoint_rad)
        rate = rate if rate > -lim else -lim
        rate = rate if rate < lim else lim  # min(lim, max(−lim, rate))
        self.setpoint_rad = wrap_pi(self.setpoint_rad + rate * dt_s)
        return rate


def roll_hold(roll: float) -> float:
    """The roll-rate command (deg/s) that turns the roll back toward level beyond
    :data:`ROLL_BAND_RAD`.

    Perched at 1 rad, a rotation about the wall normal is mostly one about body z. A front tip
    that slides lets the airframe turn about the other tip, which reads as roll and yaw
    growing together; the yaw follow does not resist it. Level is where both tips press the
    wall alike (and the perched state's roll): a touch's transient roll is not a reference.
    """
    if not _isfinite(roll):
        return 0.0
    band = ROLL_BAND_RAD
    if -band <= roll <= band:
        return 0.0
    excess = roll - band if roll > 0.0 else roll + band
    lim = ROLL_RATE_MAX_DPS
    rate = -ROLL_HOLD_PER_S * math.degrees(excess)
    rate = rate if rate > -lim else -lim
    return rate if rate < lim else lim  # min(lim, max(−lim, rate))
