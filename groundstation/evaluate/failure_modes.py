"""How an evaluated run failed: the failure modes an evaluation counts, and the rule that
names a run's.

:class:`FailureMode` is a :class:`enum.StrEnum`: a member equals, prints and serialises as
its text (``tumble cut``, ``geofence``, ...), which is what the tables, the JSON and the
progress line show.
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import StrEnum
from typing import Any

from groundstation.criteria.criterion import TruthCondition
from groundstation.criteria.outcome import StepOutcome
from groundstation.criteria.steps import CRITERIA_NOT_MET
from groundstation.criteria.truth import CONTACT_N


class FailureMode(StrEnum):
    """In precedence order: the first that applies names the run's failure."""

    OK = "ok"
    """The mission succeeded."""
    TUMBLE_CUT = "tumble cut"
    """The tumble failsafe (or an e-stop, or the firmware's tumble lock)."""
    GEOFENCE = "geofence"
    """The geofence failsafe."""
    WATCHDOG = "watchdog"
    """The link-loss / NaN / overrun failsafes, or the firmware's setpoint or e-stop
    watchdog (whatever leaves the loop without telemetry or commands in time)."""
    SLIDE_DOWN = "slide-down"
    """The perch touched the wall, then the bumper slid (truth: sliding over a fifth of the
    perch phase, or ≥ 5 cm of height lost in it)."""
    BOUNCE_OFF = "bounce-off"
    """It touched but stayed in contact for under half the perch phase."""
    THRUST_SATURATION = "thrust saturation"
    """The pitch-up stalled (truth pitch within 0.1 rad of θd in under 5 % of the perch
    phase) with the thrust at the cap for over a third of it."""
    TIMEOUT = "timeout"
    """A step timed out (anything else not perched in time)."""
    CRITERIA = "criteria"
    """The mission finished but a success criterion failed (e.g. the 3 cm position)."""
    ERROR = "error"
    """The run raised."""
    OTHER = "other"
    """None of these."""


_WATCHDOG_CAUSES = {"link_loss", "nan", "overruns", "ui_loss", "low_battery"}
"""The failsafe causes (``groundstation.flight.safety``) that count as a watchdog."""
SLIDING_FRACTION = 0.2
Z_DROP_M = 0.05
CONTACT_FRACTION = 0.5
THETA_REACHED_FRACTION = 0.05
THRUST_CAP_FRACTION = 1 / 3


def classify(s: Mapping[str, Any]) -> FailureMode:
    """The failure mode of one run summary (:class:`~groundstation.evaluate.runner.RunSummary`;
    ``OK`` if it succeeded)."""
    if s.get("error"):
        return FailureMode.ERROR
    if s.get("ok"):
        return FailureMode.OK
    causes = set(s.get("failsafes") or [])
    reason = str(s.get("reason", "")).lower()
    estop = s.get("estop") or {}
    if "tumble" in causes or "tumble" in reason or estop:
        return FailureMode.TUMBLE_CUT
    if "geofence" in causes:
        return FailureMode.GEOFENCE
    if causes & _WATCHDOG_CAUSES or "watchdog" in reason:
        return FailureMode.WATCHDOG
    truth = s.get("truth") or {}
    frac = s.get("truth_fractions") or {}
    m = s.get("metrics") or {}
    perch_reached = "perch_contact_fraction" in m
    touched = bool(truth.get("peak_normal_n", 0.0) > CONTACT_N)
    if perch_reached and touched and not truth.get("perched_but_y"):
        if (m.get("perch_sliding_fraction", 0.0) > SLIDING_FRACTION
                or m.get("perch_z_drop_m", 0.0) >= Z_DROP_M):
            return FailureMode.SLIDE_DOWN
        if m.get("perch_contact_fraction", 1.0) < CONTACT_FRACTION:
            return FailureMode.BOUNCE_OFF
        theta_d_miss = frac.get(TruthCondition.THETA, 1.0) < THETA_REACHED_FRACTION
        if theta_d_miss and m.get("perch_thrust_cap_fraction", 0.0) > THRUST_CAP_FRACTION:
            return FailureMode.THRUST_SATURATION
    outcomes = [st.get("outcome") for st in s.get("steps") or []]
    if StepOutcome.TIMEOUT in outcomes:
        return FailureMode.TIMEOUT
    if CRITERIA_NOT_MET in reason:
        return FailureMode.CRITERIA
    return FailureMode.OTHER
