"""Operator and failsafe commands on a running mission: hold, resume, land.

The commands are the executor's own (:meth:`MissionExecutor.hold`, :meth:`~MissionExecutor.
resume`, :meth:`~MissionExecutor.land`): every command starts from the current reference
sample, so the reference stays continuous. :class:`CommandedExecutor` is the name the flight
session drives it by.
"""

from __future__ import annotations

from groundstation.mission.executor import MissionExecutor


class CommandedExecutor(MissionExecutor):
    """The :class:`MissionExecutor` the flight session drives: the mission's own steps plus
    what a UI or a failsafe asks for mid-flight."""
