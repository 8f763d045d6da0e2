"""What the trace's columns mean, shared by the trace, its folded totals and the criteria:
the phases' order, the contact threshold, the truth's position and tilt.

Frames and units are the project's (docs/frames.md): world frame, metres, radians.
"""

from __future__ import annotations

import numpy as np

from groundstation.mission.phases import MissionPhase

PHASES: tuple[MissionPhase, ...] = tuple(MissionPhase)
"""A tick's phase is stored as its index in this tuple (a phase not in it: ``len(PHASES)``,
read back as "")."""
CONTACT_N = 0.05
"""The wall's normal force (N) above which the bumper is pressed on the wall."""


def truth_position(truth: np.ndarray) -> np.ndarray:
    """(n, 3) true position (x, y, z), m, of a
    :data:`~groundstation.criteria.trace.TRUTH_DTYPE` array."""
    return np.stack([truth["x"], truth["y"], truth["z"]], axis=1) if len(truth) else \
        np.zeros((0, 3))


def tilt_deg(roll_rad: np.ndarray, pitch_rad: np.ndarray) -> np.ndarray:
    """The tilt: the angle between the body's z axis and the world's, in degrees."""
    return np.degrees(np.arccos(np.clip(np.cos(roll_rad) * np.cos(pitch_rad), -1, 1)))
