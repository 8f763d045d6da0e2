"""The mission executor: from the mission's steps to a reference every control tick.

``core.py`` sequences the steps and applies the failure policies and the operator's commands;
``track.py`` keeps the reference continuous; each step kind's logic has its own module
(``steps.py``, ``approach.py``, ``perch.py`` with ``close_in.py``, ``align.py`` and
``retry.py``, ``landing.py``); ``states.py`` holds the sub-state machines, ``records.py`` what
the executor reports, ``config.py`` what a caller may tune.
"""

from groundstation.mission.executor.config import ExecutorConfig, RetryConfig
from groundstation.mission.executor.core import MissionExecutor
from groundstation.mission.executor.records import (
    EVENT_KINDS,
    Action,
    EventKind,
    ExecutorOutput,
    MissionEvent,
)
from groundstation.mission.executor.states import IllegalTransition, Mode

__all__ = [
    "EVENT_KINDS",
    "Action",
    "EventKind",
    "ExecutorConfig",
    "ExecutorOutput",
    "IllegalTransition",
    "MissionEvent",
    "MissionExecutor",
    "Mode",
    "RetryConfig",
]
