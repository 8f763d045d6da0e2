"""The mission's phase: what the vehicle is doing as far as the failsafes are concerned.

``ground`` before take-off and after landing, ``free`` in free flight, ``perch`` from the
close-in to the release. The mission file's per-phase policies (``safety.link_loss``) are keyed
by these names; the executor reports the current one every tick.
"""

from __future__ import annotations

from enum import StrEnum


class MissionPhase(StrEnum):
    GROUND = "ground"
    FREE = "free"
    PERCH = "perch"
