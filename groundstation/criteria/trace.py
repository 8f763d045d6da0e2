"""The flight's per-tick trace: what the end-of-flight criteria are computed on.

The flight appends one row per control tick (100 Hz) and the criteria read whole columns at
the end. An append keeps the row's tuple (a few µs, no numpy call); the columns are numpy
structured arrays with named fields (:data:`TICK_DTYPE`, :data:`TRUTH_DTYPE`), built from
the rows appended since they were last read. Memory: about 90 bytes a tick in the arrays
(the truth about 90 more); the pending tuples cost a few times that until read.

Frames and units are the project's (docs/frames.md): world frame, metres, radians, θ > 0
nose down; the thrust is the command sent (0-65535).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from groundstation.mission.phases import MissionPhase

PHASES: tuple[MissionPhase, ...] = tuple(MissionPhase)
"""A tick's phase is stored as its index in this tuple (a phase not in it: ``len(PHASES)``,
read back as "")."""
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


class _Rows:
    """Rows of one dtype: ``append`` keeps the tuple (a list append: well under a µs, the
    cost that matters at 100 Hz), ``view`` turns the rows appended since the last view into
    the structured array once."""

    __slots__ = ("_array", "_dtype", "_pending")

    def __init__(self, dtype: np.dtype) -> None:
        self._dtype = dtype
        self._array = np.zeros(0, dtype)
        self._pending: list[tuple[object, ...]] = []

    def append(self, row: tuple[object, ...]) -> None:
        self._pending.append(row)

    def __len__(self) -> int:
        return len(self._array) + len(self._pending)

    def view(self) -> np.ndarray:
        if self._pending:
            self._array = np.concatenate([self._array, np.array(self._pending, self._dtype)])
            self._pending = []
        return self._array


class FlightTrace:
    """The per-tick trace of one flight: the ground station's view of every tick
    (:data:`TICK_DTYPE`) and, on ``sim://``, the simulator's truth (:data:`TRUTH_DTYPE`).

    The truth has a row for every tick the vehicle gave one (all of them on ``sim://``, none
    on hardware); the criteria that join the two assume they align row for row.
    """

    def __init__(self) -> None:
        self._ticks = _Rows(TICK_DTYPE)
        self._truth = _Rows(TRUTH_DTYPE)

    def add(self, t_s: float, m: _Measured, out: _Output, sp: _Setpoint, detector: _Detector,
            truth: _Truth | None) -> None:
        """Append one tick: the estimate ``m``, the executor's output ``out`` (its step, its
        phase, the reference), the setpoint sent ``sp``, the perched ``detector``, and the
        simulator's ``truth`` (None on hardware). The phase is ``ground`` while the executor
        says so, else the reference's."""
        phase = MissionPhase.GROUND if out.phase == MissionPhase.GROUND else out.reference.phase
        p, r = m.pos_m, out.reference.pos_m
        self._ticks.append((
            t_s, int(out.step_index), _PHASE_CODE.get(phase, _UNKNOWN_PHASE),
            (float(p[0]), float(p[1]), float(p[2])), (float(r[0]), float(r[1]), float(r[2])),
            float(m.rpy_rad[1]), float(out.reference.theta_d_rad), bool(detector.perched),
            int(sp.thrust)))
        if truth is not None:
            self._truth.append((
                truth.x_m, truth.y_m, truth.z_m, truth.vx_mps, truth.vy_mps, truth.vz_mps,
                truth.roll_rad, truth.pitch_rad, truth.yaw_rad, truth.wall_normal_n,
                truth.wall_friction_n, bool(truth.wall_contact), bool(truth.wall_sliding),
                bool(truth.on_floor)))

    def __len__(self) -> int:
        """Ticks traced."""
        return len(self._ticks)

    @property
    def ticks(self) -> np.ndarray:
        """The ticks so far, a structured array of :data:`TICK_DTYPE` (a view)."""
        return self._ticks.view()

    @property
    def truth(self) -> np.ndarray:
        """The truth so far, a structured array of :data:`TRUTH_DTYPE` (a view; empty on
        hardware)."""
        return self._truth.view()

    @property
    def has_truth(self) -> bool:
        return len(self._truth) > 0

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


def truth_position(truth: np.ndarray) -> np.ndarray:
    """(n, 3) true position (x, y, z), m, of a :data:`TRUTH_DTYPE` array."""
    return np.stack([truth["x"], truth["y"], truth["z"]], axis=1) if len(truth) else \
        np.zeros((0, 3))


def tilt_deg(roll_rad: np.ndarray, pitch_rad: np.ndarray) -> np.ndarray:
    """The tilt: the angle between the body's z axis and the world's, in degrees."""
    return np.degrees(np.arccos(np.clip(np.cos(roll_rad) * np.cos(pitch_rad), -1, 1)))
