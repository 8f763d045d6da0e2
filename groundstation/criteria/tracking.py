"""Tracking and thrust figures of a flight, on its trace: the flight's tracking RMSE and the
per-run figures an evaluation reduces.

Errors are estimate (or truth) − reference, world frame, metres; an RMSE of 3-D errors is
√(mean ‖e‖²). *free*: the ticks of the ``free`` phase; *approach*: the free ticks of the
approach steps; *perch*: the ticks of the ``perch`` phase; *after the release*: the free ticks
from the first one after the last ``perch`` tick to the touchdown (the end of that free run),
in x and y only (:class:`ReleaseTracking`). The thrust is at the cap when
the command is within 0.5 % of the mission's ``vehicle.thrust_cap_cmd``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from groundstation.criteria.columns import CONTACT_N, PHASES, tilt_deg, truth_position
from groundstation.criteria.folded import Folded, StepSums
from groundstation.criteria.trace import FlightTrace
from groundstation.mission.model import Mission, StepKind
from groundstation.mission.phases import MissionPhase

_PERCH_CODE = PHASES.index(MissionPhase.PERCH)
_FREE_CODE = PHASES.index(MissionPhase.FREE)

DEFAULT_THRUST_CAP = 60000
AT_CAP = 0.995
"""A thrust command at or above this fraction of the cap counts as at the cap."""


def rmse(d: np.ndarray) -> float | None:
    """RMSE of 1-D errors, or of (n, 3) errors as √(mean ‖e‖²); None when empty."""
    if d.size == 0:
        return None
    if d.ndim == 1:
        return float(math.sqrt(float(np.mean(d * d))))
    return float(math.sqrt(float(np.mean(np.sum(d * d, axis=1)))))


def _rmse_with(d: np.ndarray, sq: float, n: int) -> float | None:
    """:func:`rmse` of ``d`` with folded squares ``sq`` over ``n`` more ticks."""
    if n == 0:
        return rmse(d)
    total = float(np.sum(d * d)) + sq
    return float(math.sqrt(total / (n + (d.shape[0] if d.size else 0))))


def _folded_sums(folded: Folded | None, steps: Iterable[int] | None = None) -> StepSums:
    """The folded free-phase sums over ``steps`` (every step: None)."""
    out = StepSums()
    if folded is None:
        return out
    for s, acc in folded.free.items():
        if steps is None or s in steps:
            out.sq += acc.sq
            out.sq_z += acc.sq_z
            out.truth_sq += acc.truth_sq
            out.truth_sq_z += acc.truth_sq_z
            out.n += acc.n
    return out


def free_rmse_m(trace: FlightTrace) -> float | None:
    """The flight's tracking RMSE: estimate against reference over the free phase."""
    free = trace.in_phase(MissionPhase.FREE)
    f = _folded_sums(trace.folded)
    return _rmse_with(trace.pos[free] - trace.ref[free], f.sq, f.n)


@dataclass(frozen=True, slots=True)
class ReleaseTracking:
    """x/y tracking of the free flight after the perch, from the first free tick after the
    wall phase to the touchdown (m): whether leaving the wall and re-anchoring the estimate
    kicked the vehicle. Errors are 2-D, (x, y) − the reference's (x, y)."""

    rmse_xy_m: float
    """The estimate (what the controller saw) against the reference."""
    rmse_x_m: float
    rmse_y_m: float
    truth_rmse_xy_m: float | None = None
    """sim:// only: the truth against the reference (in the estimate's frame, so it carries
    the estimate's error at the release, e.g. the y it drifted by on the wall)."""
    truth_swing_xy_m: float | None = None
    """sim:// only: the truth against the reference, less the truth − estimate offset at the
    first free tick: how far the vehicle really swung about its path, whatever the frame's
    error when it left the wall."""
    duration_s: float = 0.0


def release_ticks(trace: FlightTrace) -> np.ndarray | None:
    """Row indices (of the trace's window) of the free flight after the release: the free
    run that starts at the first tick after the last ``perch`` tick (None when the flight
    never left the perch phase for free flight in the window)."""
    phase = trace.ticks["phase"]
    perch = np.flatnonzero(phase == _PERCH_CODE)
    if perch.size == 0:
        return None
    start = int(perch[-1]) + 1
    if start >= len(phase) or phase[start] != _FREE_CODE:
        return None
    rest = np.flatnonzero(phase[start:] != _FREE_CODE)
    end = start + int(rest[0]) if rest.size else len(phase)
    return np.arange(start, end)


def release_tracking(trace: FlightTrace) -> ReleaseTracking | None:
    """:class:`ReleaseTracking` of ``trace`` (None without a release in its window)."""
    rows = release_ticks(trace)
    if rows is None:
        return None
    e = trace.pos[rows, :2] - trace.ref[rows, :2]
    truth_rmse = swing = None
    tr = trace.truth
    if trace.has_truth and len(tr) == len(trace.pos):
        tpos = truth_position(tr)[rows, :2]
        te = tpos - trace.ref[rows, :2]
        truth_rmse = rmse(te)
        swing = rmse(te - (tpos[0] - trace.pos[rows[0], :2]))
    t = trace.t_s
    return ReleaseTracking(
        rmse_xy_m=rmse(e) or 0.0, rmse_x_m=rmse(e[:, 0]) or 0.0, rmse_y_m=rmse(e[:, 1]) or 0.0,
        truth_rmse_xy_m=truth_rmse, truth_swing_xy_m=swing,
        duration_s=float(t[rows[-1]] - t[rows[0]]))


@dataclass(frozen=True, slots=True)
class TruthTracking:
    """The truth's tracking (present when the truth has a row for every tick)."""

    rmse_free_m: float | None
    rmse_z_m: float | None
    rmse_approach_m: float | None
    max_tilt_deg: float


@dataclass(frozen=True, slots=True)
class PerchTruthFigures:
    """The truth over the perch phase (present when the flight reached it)."""

    max_pitch_rad: float
    contact_fraction: float
    """Of the perch phase's ticks, the fraction with the wall's normal force > 0.05 N."""
    sliding_fraction: float
    """Of the perch phase's ticks, the fraction with the bumper sliding."""
    z_drop_m: float
    """z at the perch phase's first tick minus its lowest z in the phase."""


@dataclass(frozen=True, slots=True)
class TraceFigures:
    """One flight's figures (m, rad, deg; fractions of ticks)."""

    rmse_free_m: float | None
    rmse_z_m: float | None
    rmse_approach_m: float | None
    rmse_approach_z_m: float | None
    thrust_cap_fraction: float
    """Of the flying (not ``ground``) ticks, the fraction with the thrust at the cap."""
    truth: TruthTracking | None = None
    perch_truth: PerchTruthFigures | None = None
    perch_thrust_cap_fraction: float | None = None
    """None when the flight never reached the perch phase."""
    release: ReleaseTracking | None = None
    """None when the flight did not leave the wall for free flight."""

    def as_dict(self) -> dict[str, float | None]:
        """Flat, in the evaluation's keys (absent where not measured)."""
        out: dict[str, float | None] = {
            "rmse_free_m": self.rmse_free_m, "rmse_z_m": self.rmse_z_m,
            "rmse_approach_m": self.rmse_approach_m, "rmse_approach_z_m": self.rmse_approach_z_m,
        }
        if self.truth is not None:
            out.update({"truth_rmse_free_m": self.truth.rmse_free_m,
                        "truth_rmse_z_m": self.truth.rmse_z_m,
                        "truth_rmse_approach_m": self.truth.rmse_approach_m,
                        "max_tilt_deg": self.truth.max_tilt_deg})
        if self.perch_truth is not None:
            p = self.perch_truth
            out.update({"perch_max_pitch_rad": p.max_pitch_rad,
                        "perch_contact_fraction": p.contact_fraction,
                        "perch_sliding_fraction": p.sliding_fraction,
                        "perch_z_drop_m": p.z_drop_m})
        if self.release is not None:
            r = self.release
            out.update({"release_rmse_xy_m": r.rmse_xy_m, "release_rmse_x_m": r.rmse_x_m,
                        "release_rmse_y_m": r.rmse_y_m})
            if r.truth_rmse_xy_m is not None:
                out.update({"truth_release_rmse_xy_m": r.truth_rmse_xy_m,
                            "truth_release_swing_xy_m": r.truth_swing_xy_m})
        out["thrust_cap_fraction"] = self.thrust_cap_fraction
        if self.perch_thrust_cap_fraction is not None:
            out["perch_thrust_cap_fraction"] = self.perch_thrust_cap_fraction
        return out


def trace_figures(mission: Mission, trace: FlightTrace) -> TraceFigures | None:
    """The figures of a flight (None for an empty trace); a flight longer than the trace's
    window combines them with its folded totals (:mod:`groundstation.criteria.folded`)."""
    if not len(trace):
        return None
    pos, ref = trace.pos, trace.ref
    kinds = [s.kind for s in mission.steps]
    kind = np.asarray([kinds[i] if 0 <= i < len(kinds) else "" for i in trace.step.tolist()])
    free = trace.in_phase(MissionPhase.FREE)
    perch = trace.in_phase(MissionPhase.PERCH)
    approach = free & (kind == StepKind.APPROACH)
    folded = trace.folded
    fa = _folded_sums(folded)
    fp = _folded_sums(folded, {i for i, k in enumerate(kinds) if k == StepKind.APPROACH})
    truth_tracking = perch_truth = None
    tr = trace.truth
    if trace.has_truth and len(tr) == len(pos) and (folded is None or folded.all_truth):
        tpos = truth_position(tr)
        tilt = float(tilt_deg(tr["roll"], tr["pitch"]).max()) if len(tr) else -np.inf
        truth_tracking = TruthTracking(
            rmse_free_m=_rmse_with(tpos[free] - ref[free], fa.truth_sq, fa.n),
            rmse_z_m=_rmse_with(tpos[free, 2] - ref[free, 2], fa.truth_sq_z, fa.n),
            rmse_approach_m=_rmse_with(tpos[approach] - ref[approach], fp.truth_sq, fp.n),
            max_tilt_deg=max(tilt, folded.max_tilt_deg) if folded is not None else tilt)
        perch_truth = _perch_truth(tr, perch, folded)
    thrust = trace.thrust
    cap = getattr(mission.vehicle, "thrust_cap_cmd", None) or DEFAULT_THRUST_CAP
    flying = ~trace.in_phase(MissionPhase.GROUND)
    if folded is None:
        cap_fraction = float(np.mean(thrust[flying] >= AT_CAP * cap)) if flying.any() else 0.0
        perch_cap = float(np.mean(thrust[perch] >= AT_CAP * cap)) if perch.any() else None
    else:
        n_flying = int(folded.flying_thrust.sum()) + int(flying.sum())
        n_perch = folded.perch_ticks + int(perch.sum())
        at_cap = folded.at_cap(AT_CAP * cap) + int(np.sum(thrust[flying] >= AT_CAP * cap))
        perch_at = (folded.at_cap(AT_CAP * cap, perch=True)
                    + int(np.sum(thrust[perch] >= AT_CAP * cap)))
        cap_fraction = at_cap / n_flying if n_flying else 0.0
        perch_cap = perch_at / n_perch if n_perch else None
    return TraceFigures(
        rmse_free_m=_rmse_with(pos[free] - ref[free], fa.sq, fa.n),
        rmse_z_m=_rmse_with(pos[free, 2] - ref[free, 2], fa.sq_z, fa.n),
        rmse_approach_m=_rmse_with(pos[approach] - ref[approach], fp.sq, fp.n),
        rmse_approach_z_m=_rmse_with(pos[approach, 2] - ref[approach, 2], fp.sq_z, fp.n),
        thrust_cap_fraction=cap_fraction,
        truth=truth_tracking, perch_truth=perch_truth, perch_thrust_cap_fraction=perch_cap,
        release=release_tracking(trace),
    )


def _perch_truth(tr: np.ndarray, perch: np.ndarray, folded: Folded | None
                 ) -> PerchTruthFigures | None:
    """The truth over the perch phase: the window's ticks and the folded ones."""
    if folded is None or folded.perch_ticks == 0:
        if not perch.any():
            return None
        z = tr["z"][perch]
        return PerchTruthFigures(
            max_pitch_rad=float(tr["pitch"][perch].max()),
            contact_fraction=float(np.mean(tr["normal_n"][perch] > CONTACT_N)),
            sliding_fraction=float(np.mean(tr["sliding"][perch])),
            z_drop_m=float(z[0] - z.min()))
    tp = tr[perch]
    n = folded.perch_ticks + len(tp)
    z_first = folded.perch_first_z if folded.perch_first_z is not None else float(tp["z"][0])
    z_min = min(folded.perch_min_z, float(tp["z"].min()) if len(tp) else np.inf)
    return PerchTruthFigures(
        max_pitch_rad=max(folded.perch_max_pitch,
                          float(tp["pitch"].max()) if len(tp) else -np.inf),
        contact_fraction=(folded.perch_contact + int(np.sum(tp["normal_n"] > CONTACT_N))) / n,
        sliding_fraction=(folded.perch_sliding + int(np.sum(tp["sliding"]))) / n,
        z_drop_m=float(z_first - z_min))
