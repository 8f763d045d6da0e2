"""What a caller of the executor may tune.

Everything else that shapes the references is a named constant beside the logic it
belongs to (``track.py``, ``approach.py``, ``close_in.py``, ``align.py``, ``perch.py``,
``retry.py``, ``landing.py``, ``steps.py``), each with its reason: no mission file sets those
and the flight flies the defaults.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from groundstation.mission.detection import DetectionConfig


@dataclass(frozen=True, slots=True)
class RetryConfig:
    """How many tries a perch step makes, and how long each may take."""

    attempts: int = 3
    """Touches a perch step may make (1: no retry). An attempt fails when the pitch-up has
    not perched within ``attempt_s`` of the touch. The retry stays on the wall (see
    ``retry.py``)."""
    attempt_s: float = 5.0
    """Longest time from a touch to perched before the attempt counts as failed (s)."""


@dataclass(frozen=True, slots=True)
class ExecutorConfig:
    """The executor's tunables, grouped by what they shape."""

    retry: RetryConfig = field(default_factory=RetryConfig)
    detection: DetectionConfig = field(default_factory=DetectionConfig)
    """Contact and perched detection (``groundstation.mission.detection``)."""
