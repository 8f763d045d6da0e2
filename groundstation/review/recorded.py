"""What a recording says about how it was flown: the ``flight`` metadata and the mission YAML
attached to it.

The figure needs the mission's vehicle model (mass for the weight line, inertia and arm for
the torques) and the re-fly needs the whole mission, so both read it from the recording itself:
the file on disk may have changed since the flight, the attachment cannot.
"""

from __future__ import annotations

import hashlib

from groundstation.mission import loader
from groundstation.mission.model import Mission, VehicleSection
from groundstation.recording.reader import FlightLog

MISSION_ATTACHMENT = "mission.yaml"


def flight_info(log: FlightLog) -> dict[str, str]:
    """The ``flight`` metadata record (uri, controller, seed, speed, mission, …); {} if none."""
    return log.metadata().get("flight", {})


def mission_text(log: FlightLog) -> str | None:
    """The mission YAML recorded with the flight, or None if the recording has none."""
    data = log.attachments().get(MISSION_ATTACHMENT)
    return None if data is None else data.decode("utf-8", errors="replace")


def recorded_mission(log: FlightLog) -> Mission:
    """The mission as flown, validated again. Raises ValueError when the recording carries no
    mission, its text does not match the recorded SHA-256, or it no longer validates."""
    text = mission_text(log)
    if text is None:
        raise ValueError(f"{log.path}: the recording has no {MISSION_ATTACHMENT} attachment")
    sha = flight_info(log).get("mission_sha256")
    if sha and hashlib.sha256(text.encode()).hexdigest() != sha:
        raise ValueError(f"{log.path}: the attached mission does not match its recorded SHA-256")
    mission, problems = loader.check_text(text, source=f"{log.path}:{MISSION_ATTACHMENT}")
    if mission is None:
        first = problems[0] if problems else "invalid"
        raise ValueError(f"{log.path}: the recorded mission no longer validates: {first}")
    return mission


def vehicle_model(log: FlightLog) -> VehicleSection:
    """The recorded mission's vehicle model, or the defaults when it cannot be read (a figure
    should still be drawn from a recording whose mission is missing)."""
    try:
        return recorded_mission(log).vehicle
    except ValueError:
        return VehicleSection()
