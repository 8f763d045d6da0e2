"""The per-tick series a review needs, gathered while streaming: the reference joined with
the estimate (``/cf/pose``) and the simulator's truth on the control tick's own log time.

The session records ``/reference``, ``/cf/pose`` and ``/sim/truth`` with one timestamp per
tick, so an exact join is the right alignment (no interpolation error). Arrival order can put
the members of one tick in different chunks: unmatched entries wait until the other topic has
passed their time. What is kept is compact numpy (≈ 100 bytes a tick: 36 MB for an hour).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from groundstation.review.scan import Batch

REF, POSE, TRUTH = "/reference", "/cf/pose", "/sim/truth"


def quat_pitch(qx: float, qy: float, qz: float, qw: float) -> float:
    """Pitch (rad, the project's θ: > 0 nose down) of a Foxglove (x, y, z, w) quaternion."""
    return math.asin(max(-1.0, min(1.0, 2.0 * (qw * qy - qz * qx))))


def _ref_rows(data: list[dict[str, Any]], codes: dict[str, int], steps: dict[str, int]
              ) -> np.ndarray:
    # a list of tuples, then one array: several times faster than filling rows one by one
    nan = math.nan
    empty: dict[str, Any] = {}
    rows = []
    for d in data:
        r = d.get("r", empty)
        rows.append((codes.setdefault(str(d.get("phase", "")), len(codes)),
                     steps.setdefault(str(d.get("step", "")), len(steps)),
                     r.get("x", nan), r.get("y", nan), r.get("z", nan),
                     d.get("theta_d_rad", nan)))
    return np.array(rows, dtype=float).reshape(len(rows), 6)


def _pose_rows(data: list[dict[str, Any]]) -> np.ndarray:
    rows = []
    for d in data:
        pose = d["pose"]
        p = pose["position"]
        q = pose["orientation"]
        rows.append((p["x"], p["y"], p["z"], quat_pitch(q["x"], q["y"], q["z"], q["w"])))
    return np.array(rows, dtype=float).reshape(len(rows), 4)


def _truth_rows(data: list[dict[str, Any]]) -> np.ndarray:
    nan = math.nan
    rows = [(d.get("x_m", nan), d.get("y_m", nan), d.get("z_m", nan), d.get("pitch_rad", nan),
             1.0 if d.get("wall_contact") else 0.0) for d in data]
    return np.array(rows, dtype=float).reshape(len(rows), 5)


class _Joiner:
    """Exact join of two time-ordered streams of rows arriving in pieces."""

    def __init__(self, width_a: int, width_b: int) -> None:
        self.a_t = np.zeros(0, np.int64)
        self.a = np.zeros((0, width_a))
        self.b_t = np.zeros(0, np.int64)
        self.b = np.zeros((0, width_b))
        self.out_t: list[np.ndarray] = []
        self.out: list[np.ndarray] = []

    def add(self, side: str, t: np.ndarray, rows: np.ndarray) -> None:
        if side == "a":
            self.a_t, self.a = np.concatenate([self.a_t, t]), np.vstack([self.a, rows])
        else:
            self.b_t, self.b = np.concatenate([self.b_t, t]), np.vstack([self.b, rows])
        if not len(self.a_t) or not len(self.b_t):
            return
        _, ia, ib = np.intersect1d(self.a_t, self.b_t, assume_unique=False, return_indices=True)
        if len(ia):
            order = np.argsort(self.a_t[ia], kind="stable")
            ia, ib = ia[order], ib[order]
            self.out_t.append(self.a_t[ia])
            self.out.append(np.hstack([self.a[ia], self.b[ib]]))
        a_max, b_max = self.a_t.max(), self.b_t.max()
        keep_a = np.ones(len(self.a_t), bool)
        keep_a[ia] = False
        keep_a &= self.a_t > b_max  # the other stream may still bring these
        keep_b = np.ones(len(self.b_t), bool)
        keep_b[ib] = False
        keep_b &= self.b_t > a_max
        self.a_t, self.a = self.a_t[keep_a], self.a[keep_a]
        self.b_t, self.b = self.b_t[keep_b], self.b[keep_b]

    def result(self, width: int) -> tuple[np.ndarray, np.ndarray]:
        if not self.out:
            return np.zeros(0, np.int64), np.zeros((0, width))
        return np.concatenate(self.out_t), np.vstack(self.out)


@dataclass(frozen=True, slots=True)
class Tracking:
    """The reference joined with the estimate, one row per tick (views of one array)."""

    t_ns: np.ndarray
    """Log time, ns."""
    phase: np.ndarray
    """The reference's phase, as its code in :attr:`TickSeries.phase_codes`."""
    step: np.ndarray
    """The step's name, as its code in :attr:`TickSeries.step_codes`."""
    ref: np.ndarray
    """(n, 3) reference position, m."""
    theta_d: np.ndarray
    """The reference's θd, rad."""
    pos: np.ndarray
    """(n, 3) the estimate the controller saw, m."""
    pitch: np.ndarray
    """The estimate's pitch θ, rad."""

    @classmethod
    def of(cls, t_ns: np.ndarray, rows: np.ndarray) -> Tracking:
        return cls(t_ns, rows[:, 0], rows[:, 1], rows[:, 2:5], rows[:, 5], rows[:, 6:9],
                   rows[:, 9])

    def __len__(self) -> int:
        return len(self.t_ns)


@dataclass(frozen=True, slots=True)
class TruthJoin:
    """The estimate joined with the simulator's truth, one row per tick."""

    t_ns: np.ndarray
    pos: np.ndarray
    """(n, 3) the estimate, m."""
    pitch: np.ndarray
    truth_pos: np.ndarray
    """(n, 3) the true position, m."""
    truth_pitch: np.ndarray
    wall_contact: np.ndarray
    """1.0 in contact with the wall, else 0.0."""

    @classmethod
    def of(cls, t_ns: np.ndarray, rows: np.ndarray) -> TruthJoin:
        return cls(t_ns, rows[:, 0:3], rows[:, 3], rows[:, 4:7], rows[:, 7], rows[:, 8])

    def __len__(self) -> int:
        return len(self.t_ns)


class TickSeries:
    """Feeds on /reference, /cf/pose, /sim/truth; :meth:`tracking` and :meth:`truth` give
    the joins."""

    topics = (REF, POSE, TRUTH)

    def __init__(self) -> None:
        self.phase_codes: dict[str, int] = {}
        self.step_codes: dict[str, int] = {}
        self._track = _Joiner(6, 4)
        self._truth = _Joiner(4, 5)
        self.truth_messages = 0

    def feed(self, batch: Batch) -> None:
        if batch.topic == REF:
            self._track.add("a", batch.times, _ref_rows(batch.data, self.phase_codes,
                                                          self.step_codes))
        elif batch.topic == POSE:
            rows = _pose_rows(batch.data)
            self._track.add("b", batch.times, rows)
            self._truth.add("a", batch.times, rows)
        elif batch.topic == TRUTH:
            self.truth_messages += len(batch.data)
            self._truth.add("b", batch.times, _truth_rows(batch.data))

    def tracking(self) -> Tracking:
        return Tracking.of(*self._track.result(10))

    def truth(self) -> TruthJoin:
        return TruthJoin.of(*self._truth.result(9))
