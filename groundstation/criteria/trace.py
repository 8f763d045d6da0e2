"""The flight's per-tick trace: what the end-of-flight criteria are computed on.

The flight appends one row per control tick (100 Hz) and the criteria read whole columns at
the end. An append keeps the row's tuple (a few µs, no numpy call); every
:data:`BATCH_TICKS` rows are written into numpy structured arrays with named fields
(:data:`TICK_DTYPE`, :data:`TRUTH_DTYPE`). Memory is bounded whatever the flight's length:
the arrays hold a window of the last :data:`WINDOW_TICKS` ticks, reserved when the trace is
made, and older ticks are folded into running totals (:mod:`groundstation.criteria.folded`).

Frames and units are the project's (docs/frames.md): world frame, metres, radians, θ > 0
nose down; the thrust is the command sent (0-65535).
"""

from __future__ import annotations

from operator import attrgetter
from typing import Any, Protocol

import numpy as np

from groundstation.criteria.columns import PHASES
from groundstation.criteria.folded import Folded
from groundstation.mission.phases import MissionPhase

_PHASE_CODE = {p: i for i, p in enumerate(PHASES)}
_UNKNOWN_PHASE = len(PHASES)
_PHASE_TEXT = np.asarray([*(p.value for p in PHASES), ""])

TICK_DTYPE = np.dtype([
    ("t_s", "f8"),          # mission time, s
    ("step", "i8"),         # the executor's step index
    ("phase", "i1"),        # index into PHASES
    ("pos", "f8", (3,)),    # the estimate the controller saw (x, y, z), m
    ("ref", "f8", (3,)),    # the reference position (x, y, z), m
    ("pitch", "f8"),        # the estimate's pitch θ, rad
    ("theta_d", "f8"),      # the reference's θd, rad
    ("perched", "?"),       # the perched detection
    ("thrust", "i8"),       # the thrust command sent
])
"""One control tick as the ground station knew it."""

TRUTH_DTYPE = np.dtype([
    ("x", "f8"), ("y", "f8"), ("z", "f8"),            # position, m
    ("vx", "f8"), ("vy", "f8"), ("vz", "f8"),         # velocity, m/s
    ("roll", "f8"), ("pitch", "f8"), ("yaw", "f8"),   # attitude, rad
    ("normal_n", "f8"),                               # the wall's normal force N, newtons
    ("friction_n", "f8"),                             # the wall's friction force, newtons
    ("contact", "?"), ("sliding", "?"), ("on_floor", "?"),
])
"""One control tick of the simulator's ground truth (``sim://`` only)."""


def _flattened(dtype: np.dtype) -> np.dtype:
    """``dtype`` with each sub-array field as that many scalar fields (``pos`` → ``pos0``,
    ``pos1``, ``pos2``): the same bytes, row for row."""
    fields: list[tuple[str, np.dtype]] = []
    for name in dtype.names or ():
        sub = dtype[name]
        if sub.shape:
            fields += [(f"{name}{i}", sub.base) for i in range(int(np.prod(sub.shape)))]
        else:
            fields.append((name, sub))
    flat = np.dtype(fields)
    assert flat.itemsize == dtype.itemsize
    return flat


_FLAT_TICK = _flattened(TICK_DTYPE)
"""A tick's row as :meth:`FlightTrace.add` makes it: :data:`TICK_DTYPE`, vectors flattened."""


class _Measured(Protocol):
    pos_m: tuple[float, float, float]
    rpy_rad: tuple[float, float, float]


class _Reference(Protocol):
    pos_m: tuple[float, float, float]
    phase: str
    theta_d_rad: float


class _Output(Protocol):
    step_index: int
    phase: str
    reference: _Reference


class _Setpoint(Protocol):
    thrust: int


class _Detector(Protocol):
    perched: bool


class _Truth(Protocol):
    x_m: float
    y_m: float
    z_m: float
    vx_mps: float
    vy_mps: float
    vz_mps: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    wall_normal_n: float
    wall_friction_n: float
    wall_contact: bool
    wall_sliding: bool
    on_floor: bool


WINDOW_TICKS = 30_000
"""The ticks the trace keeps row by row: 5 min at 100 Hz (about 5.4 MB with the truth,
reserved when the trace is made). Every figure of a flight up to this long is computed on
all its rows; beyond, the oldest ticks are folded into :class:`~groundstation.criteria.
folded.Folded` (see there for what stays exact)."""
FOLD_TICKS = 1_000
"""When the window is full, its oldest 10 s (at 100 Hz) are folded and the rest moved down:
under a millisecond every 10 s (a minute's block took about 3 ms, all in one tick)."""
BATCH_TICKS = 100
"""Appended tuples are written into the arrays this many at a time (a fraction of a ms)."""


class FlightTrace:
    """The per-tick trace of one flight: the ground station's view of every tick
    (:data:`TICK_DTYPE`) and, on ``sim://``, the simulator's truth (:data:`TRUTH_DTYPE`).

    Memory is bounded: the last :data:`WINDOW_TICKS` ticks are kept row by row in arrays
    reserved (and touched) when the trace is made; older ticks leave the window in blocks of
    :data:`FOLD_TICKS` and are kept as the running totals of :attr:`folded` (None while
    nothing has left). The columns below are the window's.

    The truth has a row for every tick the vehicle gave one (all of them on ``sim://``, none
    on hardware); the criteria that join the two assume they align row for row.
    """

    def __init__(self, window_ticks: int = WINDOW_TICKS, fold_ticks: int = FOLD_TICKS) -> None:
        if not 0 < fold_ticks <= window_ticks:
            raise ValueError("need 0 < fold_ticks <= window_ticks")
        self._fold = fold_ticks
        self._ticks = _reserve(TICK_DTYPE, window_ticks)
        self._flat_ticks = self._ticks.view(_FLAT_TICK)
        """The same rows with every 3-vector as three scalar fields (what :meth:`add` makes:
        numpy converts flat tuples twice as fast as tuples holding lists)."""
        self._truth = _reserve(TRUTH_DTYPE, window_ticks)
        self._has_truth = np.zeros(window_ticks, bool)
        self._n = 0
        """Rows of the window written."""
        self._pending: list[tuple[tuple[object, ...], tuple[object, ...] | None]] = []
        self._truth_rows = 0
        """Ticks traced with a truth, in all."""
        self.folded: Folded | None = None
        """The totals of the ticks that left the window (None: none has)."""
        self._spare: Folded | None = Folded()
        """The folded totals to be, reserved with the rest."""

    def add(self, t_s: float, m: _Measured, out: _Output, sp: _Setpoint, detector: _Detector,
            truth: _Truth | None) -> None:
        """Append one tick: the estimate ``m``, the executor's output ``out`` (its step, its
        phase, the reference), the setpoint sent ``sp``, the perched ``detector``, and the
        simulator's ``truth`` (None on hardware). The phase is ``ground`` while the executor
        says so, else the reference's."""
        ref = out.reference
        phase = MissionPhase.GROUND if out.phase == MissionPhase.GROUND else ref.phase
        row = (t_s, int(out.step_index), _PHASE_CODE.get(phase, _UNKNOWN_PHASE),
               *_xyz(m.pos_m), *_xyz(ref.pos_m), float(m.rpy_rad[1]), float(ref.theta_d_rad),
               bool(detector.perched), int(sp.thrust))  # a _FLAT_TICK row
        true_row = None
        if truth is not None:
            self._truth_rows += 1
            true_row = _TRUE_ROW(truth)  # the flags as numpy's "?" takes them: bool()
        self._pending.append((row, true_row))
        if len(self._pending) >= BATCH_TICKS:
            self._flush()

    def _flush(self) -> None:
        """Write the pending rows into the window, folding its oldest block when full."""
        pending, self._pending = self._pending, []
        i = 0
        while i < len(pending):
            if self._n == len(self._ticks):
                self._fold_oldest()
            k = min(len(pending) - i, len(self._ticks) - self._n)
            part = pending[i:i + k]
            lo, hi = self._n, self._n + k
            self._flat_ticks[lo:hi] = np.array([r for r, _ in part], _FLAT_TICK)
            has = np.fromiter((tr is not None for _, tr in part), bool, k)
            self._has_truth[lo:hi] = has
            if has.all():
                self._truth[lo:hi] = np.array([tr for _, tr in part], TRUTH_DTYPE)
            else:
                self._truth[lo:hi] = np.zeros(k, TRUTH_DTYPE)
                for j, (_, tr) in enumerate(part):
                    if tr is not None:
                        self._truth[lo + j] = tr
            self._n = hi
            i += k

    def _fold_oldest(self) -> None:
        f = self._fold
        if self.folded is None:
            self.folded, self._spare = self._spare, None
        ok = self._has_truth[:f]
        self.folded.add(self._ticks[:f], self._truth[:f] if ok.all() else None)
        n = self._n
        for a in (self._ticks, self._truth, self._has_truth):
            # as bytes, a block of f rows at a time: no copy overlaps its source, so numpy
            # needs no temporary (a one-off 5 MB that the heap would then keep)
            raw, size = a.view(np.uint8), a.itemsize
            for lo in range(0, n - f, f):
                hi = min(lo + f, n - f)
                raw[lo * size:hi * size] = raw[(lo + f) * size:(hi + f) * size]
        self._n = n - f

    def __len__(self) -> int:
        """Ticks traced, in all (the window's and the folded)."""
        folded = self.folded.ticks if self.folded is not None else 0
        return folded + self._n + len(self._pending)

    @property
    def complete(self) -> bool:
        """Every tick is still in the window (every figure is computed on all the rows)."""
        return self.folded is None

    @property
    def ticks(self) -> np.ndarray:
        """The window's ticks, a structured array of :data:`TICK_DTYPE` (a view)."""
        if self._pending:
            self._flush()
        return self._ticks[:self._n]

    @property
    def truth(self) -> np.ndarray:
        """The window's truth, a structured array of :data:`TRUTH_DTYPE` (a view when every
        tick had one; empty on hardware)."""
        if self._pending:
            self._flush()
        if not self._truth_rows:
            return self._truth[:0]
        has = self._has_truth[:self._n]
        return self._truth[:self._n] if has.all() else self._truth[:self._n][has]

    @property
    def has_truth(self) -> bool:
        return self._truth_rows > 0

    # -- named columns of the ticks (views) ---------------------------------------------
    @property
    def t_s(self) -> np.ndarray:
        return self.ticks["t_s"]

    @property
    def step(self) -> np.ndarray:
        return self.ticks["step"]

    @property
    def phase(self) -> np.ndarray:
        """Each tick's phase as text (``ground``, ``free``, ``perch``): a new array."""
        return _PHASE_TEXT[self.ticks["phase"]]

    def in_phase(self, phase: MissionPhase) -> np.ndarray:
        """The mask of the ticks in ``phase``."""
        return self.ticks["phase"] == _PHASE_CODE[phase]

    @property
    def pos(self) -> np.ndarray:
        """(n, 3) estimate, m."""
        return self.ticks["pos"]

    @property
    def ref(self) -> np.ndarray:
        """(n, 3) reference, m."""
        return self.ticks["ref"]

    @property
    def pitch(self) -> np.ndarray:
        return self.ticks["pitch"]

    @property
    def theta_d(self) -> np.ndarray:
        return self.ticks["theta_d"]

    @property
    def perched(self) -> np.ndarray:
        return self.ticks["perched"]

    @property
    def thrust(self) -> np.ndarray:
        return self.ticks["thrust"]


_TRUE_ROW = attrgetter("x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps", "roll_rad", "pitch_rad",
                       "yaw_rad", "wall_normal_n", "wall_friction_n", "wall_contact",
                       "wall_sliding", "on_floor")
"""A truth's :data:`TRUTH_DTYPE` row, in one call."""


def _xyz(v: Any) -> list[float]:
    """A 3-vector's values as Python floats: one call for a numpy array (the flight's), else
    each converted."""
    return v.tolist() if type(v) is np.ndarray else [float(v[0]), float(v[1]), float(v[2])]


def _reserve(dtype: np.dtype, n: int) -> np.ndarray:
    """``n`` zeroed rows of ``dtype``, their pages touched now (not during the flight)."""
    a = np.zeros(n, dtype)
    a.view(np.uint8).fill(0)
    return a
