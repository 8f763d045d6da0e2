"""Records that cross the controller boundary: what the vehicle is doing, what it should do,
what to send, and the nominal model the controllers invert.

Conventions (docs/frames.md): world x toward the wall, y left, z up; right-handed angles, so
roll > 0 is right side down (thrust toward −y), pitch > 0 is nose down (thrust toward +x, the
paper's θ > 0), yaw > 0 is counter-clockwise seen from above. SI units inside; degrees and
the 16-bit thrust only in :class:`Command`, which is in cflib ``send_setpoint`` units.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers.stages import Phase, Stage

_EMPTY_FLAGS: frozenset[str] = frozenset()
_NDARRAY = np.ndarray
_FLOAT64 = np.dtype(float)
_SHAPE3 = (3,)


def _vec3(name: str, value: object) -> np.ndarray:
    """A float 3-vector; NaN and inf are kept on purpose (the controllers must survive them).

    A float64 ndarray of shape (3,) is returned as it is (what ``np.asarray`` does with it),
    without the call: the records below take one or more every tick.
    """
    if type(value) is _NDARRAY and value.dtype is _FLOAT64 and value.shape == _SHAPE3:
        return value  # type: ignore[return-value]
    arr = np.asarray(value, dtype=float)
    if arr.shape != _SHAPE3:
        raise ValueError(f"{name} must have shape (3,), got {arr.shape}")
    return arr


def _zeros3() -> np.ndarray:
    return np.zeros(3)


def _slot_setters(cls: type, names: tuple[str, ...]) -> tuple[Callable[[Any, Any], None], ...]:
    """The slots' own ``__set__`` of a frozen slotted dataclass, for its ``__init__``.

    A frozen dataclass's generated ``__init__`` assigns every field through
    ``object.__setattr__``; setting the slot descriptors directly is the same assignment,
    about twice as fast, for the records built every tick. After construction the class's
    ``__setattr__`` refuses changes as before.
    """
    return tuple(cls.__dict__[n].__set__ for n in names)


@dataclass(frozen=True, slots=True, init=False)
class RateLoopState:
    """What the firmware's own loops hold, as logged: the roll and pitch rate PIDs' integral
    outputs and the yaw setpoint its RPYT yaw rate integrates.

    The perch's rate-mode stages command the firmware's rate loop so that its output is a
    chosen couple; they keep a copy of these integrators, which must start where the
    firmware's are (an integrator wound in free flight and assumed 0 is a couple nobody asked
    for, which costs the pitch-up motor headroom it needs at the weight's peak lever). Units:
    the rate PIDs' output units (the int16 mixer's), right-handed (roll > 0 right side down,
    pitch > 0 nose down); yaw in rad, counter-clockwise.
    """

    roll_i_out: float
    pitch_i_out: float
    yaw_setpoint_rad: float

    def __init__(self, roll_i_out: float, pitch_i_out: float, yaw_setpoint_rad: float) -> None:
        put_r, put_p, put_y = _RATE_LOOP_SETTERS
        put_r(self, roll_i_out)
        put_p(self, pitch_i_out)
        put_y(self, yaw_setpoint_rad)


_RATE_LOOP_SETTERS = _slot_setters(RateLoopState, (
    "roll_i_out", "pitch_i_out", "yaw_setpoint_rad",
))


@dataclass(frozen=True, slots=True, init=False)
class VehicleState:
    """One estimate of the vehicle's state, as the control loop sees it.

    ``rates_radps`` are body rates (p, q, r); pass zeros when they are not logged, the
    translational controllers do not use them. ``contact`` is the wall-contact detector's
    verdict and ``front_range_m`` the Multi-ranger front reading (None when invalid); the perch
    controller uses them to freeze the constrained channel and to place its x target.
    ``rate_loop`` is the firmware's loop state (None when not logged). ``acc_z_g`` is the
    accelerometer's body-z specific force in g (None when not logged): at rest on the wall it
    is cos(tilt), which is what the firmware's tumble rule watches (acc.z < 0.5 g for 1 s).
    """

    t_s: float
    pos_m: np.ndarray
    vel_mps: np.ndarray
    rpy_rad: np.ndarray
    rates_radps: np.ndarray = field(default_factory=_zeros3)
    contact: bool = False
    front_range_m: float | None = None
    rate_loop: RateLoopState | None = None
    acc_z_g: float | None = None

    def __init__(
        self,
        t_s: float,
        pos_m: np.ndarray,
        vel_mps: np.ndarray,
        rpy_rad: np.ndarray,
        rates_radps: np.ndarray | None = None,
        contact: bool = False,
        front_range_m: float | None = None,
        rate_loop: RateLoopState | None = None,
        acc_z_g: float | None = None,
    ) -> None:
        """The vectors as float 3-vectors (:func:`_vec3`); ``rates_radps`` None: zeros."""
        pos_m = _vec3("pos_m", pos_m)
        vel_mps = _vec3("vel_mps", vel_mps)
        rpy_rad = _vec3("rpy_rad", rpy_rad)
        rates_radps = np.zeros(3) if rates_radps is None else _vec3("rates_radps", rates_radps)
        put_t, put_p, put_v, put_rpy, put_w, put_c, put_f, put_l, put_a = _STATE_SETTERS
        put_t(self, t_s)
        put_p(self, pos_m)
        put_v(self, vel_mps)
        put_rpy(self, rpy_rad)
        put_w(self, rates_radps)
        put_c(self, contact)
        put_f(self, front_range_m)
        put_l(self, rate_loop)
        put_a(self, acc_z_g)


_STATE_SETTERS = _slot_setters(VehicleState, (
    "t_s", "pos_m", "vel_mps", "rpy_rad", "rates_radps", "contact", "front_range_m",
    "rate_loop", "acc_z_g",
))


@dataclass(frozen=True, slots=True, init=False)
class Reference:
    """What the mission executor wants now: position, its first two derivatives, and yaw.

    The derivatives are feed-forward terms of the feedback-linearising laws (ẍ_d in eq. 10),
    so a smooth reference is tracked without lag. ``phase`` selects the free-flight or the
    perch law; ``theta_d_rad`` is the perch pitch the paper prescribes (1 rad in its tests).
    """

    pos_m: np.ndarray
    vel_mps: np.ndarray = field(default_factory=_zeros3)
    acc_mps2: np.ndarray = field(default_factory=_zeros3)
    yaw_rad: float = 0.0
    yaw_rate_radps: float = 0.0
    phase: Phase = Phase.FREE
    theta_d_rad: float = 0.0
    stage: Stage = Stage.NONE
    """The perch sub-stage; :attr:`Stage.NONE` outside the wall-contact stages."""

    def __init__(
        self,
        pos_m: np.ndarray,
        vel_mps: np.ndarray | None = None,
        acc_mps2: np.ndarray | None = None,
        yaw_rad: float = 0.0,
        yaw_rate_radps: float = 0.0,
        phase: Phase = Phase.FREE,
        theta_d_rad: float = 0.0,
        stage: Stage = Stage.NONE,
    ) -> None:
        """The vectors as float 3-vectors (None: zeros); ``phase`` and ``stage`` as members
        (text is converted; ``ValueError`` names a bad one)."""
        pos_m = _vec3("pos_m", pos_m)
        vel_mps = np.zeros(3) if vel_mps is None else _vec3("vel_mps", vel_mps)
        acc_mps2 = np.zeros(3) if acc_mps2 is None else _vec3("acc_mps2", acc_mps2)
        # the executor passes members (every tick): convert only what arrives as text
        try:
            if type(phase) is not Phase:
                phase = Phase(phase)
            if type(stage) is not Stage:
                stage = Stage(stage)
        except ValueError as exc:
            raise ValueError(f"Reference: {exc}") from None
        _fill_reference(self, pos_m, vel_mps, acc_mps2, yaw_rad, yaw_rate_radps, phase,
                        theta_d_rad, stage)


_REFERENCE_SETTERS = _slot_setters(Reference, (
    "pos_m", "vel_mps", "acc_mps2", "yaw_rad", "yaw_rate_radps", "phase", "theta_d_rad",
    "stage",
))


def _fill_reference(ref: Reference, pos_m: np.ndarray, vel_mps: np.ndarray,
                    acc_mps2: np.ndarray, yaw_rad: float, yaw_rate_radps: float, phase: Phase,
                    theta_d_rad: float, stage: Stage) -> None:
    """Set ``ref``'s slots to values already checked and converted."""
    put_p, put_v, put_a, put_y, put_yr, put_ph, put_th, put_st = _REFERENCE_SETTERS
    put_p(ref, pos_m)
    put_v(ref, vel_mps)
    put_a(ref, acc_mps2)
    put_y(ref, yaw_rad)
    put_yr(ref, yaw_rate_radps)
    put_ph(ref, phase)
    put_th(ref, theta_d_rad)
    put_st(ref, stage)


def trusted_reference(
    pos_m: np.ndarray,
    vel_mps: np.ndarray,
    acc_mps2: np.ndarray,
    yaw_rad: float,
    yaw_rate_radps: float,
    phase: Phase,
    theta_d_rad: float,
    stage: Stage,
) -> Reference:
    """A :class:`Reference` from values that already are what its ``__init__`` makes of its
    arguments: float64 arrays of shape (3,) and :class:`Phase`/:class:`Stage` members.

    Nothing is checked or converted (the caller guarantees the types): for the mission
    executor, which builds one every tick from a reference sample's own arrays.
    """
    ref = _new_reference(Reference)
    _fill_reference(ref, pos_m, vel_mps, acc_mps2, yaw_rad, yaw_rate_radps, phase,
                    theta_d_rad, stage)
    return ref


_new_reference = object.__new__


@dataclass(frozen=True, slots=True, init=False)
class Command:
    """One RPYT setpoint in cflib ``Commander.send_setpoint`` units.

    ``pitch_deg`` > 0 is nose down (cflib negates it on the wire, so this is the paper's θ),
    ``roll_deg`` > 0 right side down, ``yawrate_dps`` > 0 CLOCKWISE seen from above (the
    firmware inverts the RPYT yaw rate), ``thrust`` the 16-bit collective command. ``flags``
    say what shaped the command (saturations, freezes, safe output) so that the safety envelope
    and the recording can tell a clean command from a limited one.
    """

    roll_deg: float
    pitch_deg: float
    yawrate_dps: float
    thrust: int
    flags: frozenset[str] = _EMPTY_FLAGS
    rate_mode: bool = False
    """True: ``roll_deg`` and ``pitch_deg`` are body RATES in deg/s (RH: pitch rate > 0 nose
    down, the sign of ``gyro.y``), for the firmware's rate stabilisation mode
    (``flightmode.stabModeRoll/Pitch`` = 0); the flight session switches the mode before the
    first such command and back before the next angle command."""

    def __init__(
        self,
        roll_deg: float,
        pitch_deg: float,
        yawrate_dps: float,
        thrust: int,
        flags: frozenset[str] = _EMPTY_FLAGS,
        rate_mode: bool = False,
    ) -> None:
        put_r, put_p, put_y, put_t, put_f, put_m = _COMMAND_SETTERS
        put_r(self, roll_deg)
        put_p(self, pitch_deg)
        put_y(self, yawrate_dps)
        put_t(self, thrust)
        put_f(self, flags)
        put_m(self, rate_mode)

    def as_setpoint(self) -> tuple[float, float, float, int]:
        """The argument tuple of ``send_setpoint(roll, pitch, yawrate, thrust)``."""
        return (self.roll_deg, self.pitch_deg, self.yawrate_dps, self.thrust)


_COMMAND_SETTERS = _slot_setters(Command, (
    "roll_deg", "pitch_deg", "yawrate_dps", "thrust", "flags", "rate_mode",
))


@dataclass(frozen=True, slots=True)
class VehicleModel:
    """The controller's nominal model: what f_nom and g⁻¹ are computed from.

    Defaults: 32 g (CF2.1 with flow and multi-ranger decks), the paper's inertia, the firmware's
    0.046 m arm (the paper's 0.010 m is wrong), 0.12 N per motor through the
    battery-compensated linear map, the RPYT cap of 60000 and a linear drag
    (docs/perch-physics.md, the vehicle).
    The plant may differ from this; the network learns the difference.
    """

    mass_kg: float = 0.032
    inertia_kgm2: tuple[float, float, float] = (1.112951e-5, 1.114361e-5, 2.162056e-5)
    arm_m: float = 0.046
    thrust_max_per_motor_n: float = 0.12
    thrust_cap_cmd: int = 60000
    drag_nspm: tuple[float, float, float] = (0.01, 0.01, 0.012)
    g_mps2: float = 9.81

    def __post_init__(self) -> None:
        object.__setattr__(self, "inertia_kgm2", tuple(float(j) for j in self.inertia_kgm2))
        object.__setattr__(self, "drag_nspm", tuple(float(k) for k in self.drag_nspm))
        checks = {
            "mass_kg": self.mass_kg,
            "arm_m": self.arm_m,
            "thrust_max_per_motor_n": self.thrust_max_per_motor_n,
            "g_mps2": self.g_mps2,
        }
        for name, value in checks.items():
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"vehicle model: {name} must be > 0, got {value!r}")
        if len(self.inertia_kgm2) != 3 or not all(
            math.isfinite(j) and j > 0.0 for j in self.inertia_kgm2
        ):
            raise ValueError("vehicle model: inertia_kgm2 must be three values > 0")
        if len(self.drag_nspm) != 3 or not all(
            math.isfinite(k) and k >= 0.0 for k in self.drag_nspm
        ):
            raise ValueError("vehicle model: drag_nspm must be three values >= 0")
        if not 1000 <= int(self.thrust_cap_cmd) <= 65535:
            raise ValueError("vehicle model: thrust_cap_cmd must be within 1000..65535")

    @property
    def g(self) -> float:
        """Alias of ``g_mps2``."""
        return self.g_mps2

    @property
    def lever_arm_m(self) -> float:
        """Per-axis lever arm of the X frame, arm/√2 (0.0325 m): what a roll/pitch torque sees."""
        return self.arm_m / math.sqrt(2.0)

    @property
    def newtons_per_cmd(self) -> float:
        """Collective thrust per unit of the 16-bit command: 4·F_max/65535."""
        return 4.0 * self.thrust_max_per_motor_n / 65535.0

    @property
    def u1_cap_n(self) -> float:
        """The largest collective thrust the RPYT cap lets through (0.4395 N by default)."""
        return self.thrust_cap_cmd * self.newtons_per_cmd

    @property
    def hover_thrust_n(self) -> float:
        return self.mass_kg * self.g_mps2

    def thrust_cmd(self, u1_n: float) -> int:
        """The battery-compensated map: round(65535·U1/(4·F_max)), within 0..cap."""
        if not math.isfinite(u1_n) or u1_n <= 0.0:
            return 0
        # newtons_per_cmd, spelled out: the same value without the property's call
        return min(self.thrust_cap_cmd,
                   round(u1_n / (4.0 * self.thrust_max_per_motor_n / 65535.0)))

    def u1_from_cmd(self, cmd: float) -> float:
        """Inverse of :meth:`thrust_cmd` (without the cap)."""
        return float(cmd) * (4.0 * self.thrust_max_per_motor_n / 65535.0)
