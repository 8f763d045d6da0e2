"""The running totals of the ticks that left a :class:`~groundstation.criteria.trace.FlightTrace`'s
window: what keeps a long flight's memory bounded and its figures whole-flight.

A flight up to the window's length (5 min at 100 Hz) never folds: every figure is computed
on all its rows, as numpy reduces them. Beyond, the figures combine these totals with the
window's rows:

- exact (the same numbers as if every row were kept): the ticks, whether the vehicle ever
  perched, the perched holds per step (the same float operations, carried across blocks),
  each step's last estimate (the take-off, approach and land criteria), the largest tilt,
  the thrust-at-cap fractions (integer counts), the perch phase's truth figures (max pitch,
  contact and sliding fractions, its first z and lowest z);
- equal to rounding: the RMSEs, from sums of squared errors per block (numpy's pairwise sum
  over the whole series cannot be continued block by block: the last bits may differ);
- on the window only: the perch step's θ and (y, z) criteria over its last perched run, and
  the perch check on the truth (:mod:`groundstation.criteria.truth`): a perch step's ticks
  are bounded by its timeout, which missions keep well under the window.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from groundstation.criteria.columns import CONTACT_N, PHASES, tilt_deg, truth_position
from groundstation.mission.phases import MissionPhase

THRUST_BINS = 65536
"""Thrust commands are 16-bit: one bin per command value (256 kB a histogram)."""


def _bins() -> np.ndarray:
    """A thrust histogram, its pages touched now (not in the flight's first fold)."""
    a = np.zeros(THRUST_BINS, np.int32)
    a.fill(0)
    return a


def extend_holds(t: list[float], steps: list[int], perched: list[bool],
                 holds: dict[int, float], run_start: float | None) -> float | None:
    """Continue the perched holds over rows (``t`` s, their step, the perched detection):
    per step index, the longest continuous run measured from its first tick, a run that
    crosses into the next step counting there too. Updates ``holds``; returns the run's
    start carried to the next rows (None: not perched at the last row)."""
    for k, p in enumerate(perched):
        s = steps[k]
        if p and run_start is None:
            run_start = t[k]
        if run_start is not None:
            holds[s] = max(holds.get(s, 0.0), t[k] - run_start)
        if not p:
            run_start = None
    return run_start


@dataclass(slots=True)
class StepSums:
    """Sums of squared errors (m²) over a step's free-phase ticks: 3-D and z, of the
    estimate and of the truth, and the ticks."""

    sq: float = 0.0
    sq_z: float = 0.0
    truth_sq: float = 0.0
    truth_sq_z: float = 0.0
    n: int = 0


@dataclass(slots=True)
class Folded:
    """The totals of the folded ticks (see the module docstring); positions in m, angles in
    rad, the tilt in degrees."""

    ticks: int = 0
    all_truth: bool = True
    """Every folded tick had a truth."""
    perched_any: bool = False
    holds: dict[int, float] = field(default_factory=dict)
    run_start: float | None = None
    last_pos: dict[int, np.ndarray] = field(default_factory=dict)
    """Per step index, the estimate at its last folded tick."""
    free: dict[int, StepSums] = field(default_factory=dict)
    max_tilt_deg: float = -np.inf
    flying_thrust: np.ndarray = field(default_factory=_bins)
    perch_thrust: np.ndarray = field(default_factory=_bins)
    perch_ticks: int = 0
    perch_contact: int = 0
    perch_sliding: int = 0
    perch_max_pitch: float = -np.inf
    perch_first_z: float | None = None
    perch_min_z: float = np.inf

    def add(self, ticks: np.ndarray, truth: np.ndarray | None) -> None:
        """Fold a block of rows (``truth``: aligned with them, None if some tick had none)."""
        self.ticks += len(ticks)
        self.all_truth = self.all_truth and truth is not None
        perched = ticks["perched"]
        self.perched_any = self.perched_any or bool(perched.any())
        step = ticks["step"]
        self.run_start = extend_holds(ticks["t_s"].tolist(), step.tolist(), perched.tolist(),
                                      self.holds, self.run_start)
        for s in set(step.tolist()):
            self.last_pos[s] = ticks["pos"][np.flatnonzero(step == s)[-1]].copy()
        phase = ticks["phase"]
        free = phase == PHASES.index(MissionPhase.FREE)
        perch = phase == PHASES.index(MissionPhase.PERCH)
        flying = phase != PHASES.index(MissionPhase.GROUND)
        d = ticks["pos"] - ticks["ref"]
        td = truth_position(truth) - ticks["ref"] if truth is not None else None
        for s in set(step[free].tolist()):
            sel = free & (step == s)
            acc = self.free.setdefault(s, StepSums())
            acc.sq += float(np.sum(d[sel] * d[sel]))
            acc.sq_z += float(np.sum(d[sel, 2] * d[sel, 2]))
            acc.n += int(sel.sum())
            if td is not None:
                acc.truth_sq += float(np.sum(td[sel] * td[sel]))
                acc.truth_sq_z += float(np.sum(td[sel, 2] * td[sel, 2]))
        thrust = np.clip(ticks["thrust"], 0, THRUST_BINS - 1)
        for hist, sel in ((self.flying_thrust, flying), (self.perch_thrust, perch)):
            np.add(hist, np.bincount(thrust[sel], minlength=THRUST_BINS), out=hist,
                   casting="unsafe")
        self.perch_ticks += int(perch.sum())
        if truth is None:
            return
        self.max_tilt_deg = max(self.max_tilt_deg,
                                float(tilt_deg(truth["roll"], truth["pitch"]).max()))
        if perch.any():
            tp = truth[perch]
            self.perch_contact += int(np.sum(tp["normal_n"] > CONTACT_N))
            self.perch_sliding += int(np.sum(tp["sliding"]))
            self.perch_max_pitch = max(self.perch_max_pitch, float(tp["pitch"].max()))
            if self.perch_first_z is None:
                self.perch_first_z = float(tp["z"][0])
            self.perch_min_z = min(self.perch_min_z, float(tp["z"].min()))

    def at_cap(self, threshold: float, perch: bool = False) -> int:
        """Folded flying (or perch-phase) ticks with the thrust command ≥ ``threshold``."""
        hist = self.perch_thrust if perch else self.flying_thrust
        return int(hist[max(0, int(np.ceil(threshold))):].sum())
