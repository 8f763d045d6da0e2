"""The validated mission, in SI units: what the loader produces and the executor consumes.

A mission file is YAML (``missions/*.yaml``); ``groundstation.mission.loader`` turns it into
these records or reports every problem as ``file:line:col: message``. Frames and signs are the
project's (design.md §4): world x toward the wall, y left, z up; θ > 0 nose down (toward the
wall).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

STEP_KINDS = ("takeoff", "hover", "approach", "perch", "pose_change", "release", "land", "wait")
FAILURE_POLICIES = ("hold", "land", "cut", "abort")
"""What a step does when its timeout expires or a guard fails: hold the current reference,
land where it is, cut the motors (emergency stop), or abort the mission (land, exit 1)."""
PHASES = ("ground", "free", "perch")
GUARD_KEYS = (
    "front_range_below_m", "front_range_above_m", "z_above_m", "z_below_m", "contact",
    "perched", "speed_below_mps",
)
"""Telemetry conditions an ``until:`` guard may combine (all must hold)."""


@dataclass(frozen=True)
class SourcePos:
    """Where a value came from, for messages: 1-based line and column."""

    file: str
    line: int
    col: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


@dataclass(frozen=True)
class Guard:
    """``until:`` — the step ends (successfully) as soon as all its conditions hold."""

    front_range_below_m: float | None = None
    front_range_above_m: float | None = None
    z_above_m: float | None = None
    z_below_m: float | None = None
    contact: bool | None = None
    perched: bool | None = None
    speed_below_mps: float | None = None

    def is_empty(self) -> bool:
        return all(getattr(self, k) is None for k in GUARD_KEYS)


@dataclass(frozen=True)
class PoseTarget:
    """One pose of a ``pose_change``: pitch and/or height while perched."""

    theta_d_rad: float | None
    z_m: float | None
    duration_s: float


@dataclass(frozen=True)
class Step:
    """One mission step. Only the fields of its ``kind`` are meaningful; the loader sets the
    documented defaults for those and leaves the others None."""

    kind: str
    name: str
    pos: SourcePos
    duration_s: float | None = None
    """takeoff, hover, land, wait, release: how long; approach: derived from the speed."""
    height_m: float | None = None
    """takeoff: target height."""
    target_m: tuple[float, float, float] | None = None
    """approach: target position (or None with ``standoff_m``)."""
    standoff_m: float | None = None
    """approach: stop this far from the wall, measured by the front ToF."""
    speed_mps: float | None = None
    """approach: speed limit of the reference."""
    theta_d_rad: float | None = None
    """perch: final pitch."""
    ramp_s: float | None = None
    """perch: pitch-up ramp time."""
    hold_s: float | None = None
    """perch: time to hold once perched."""
    targets: tuple[PoseTarget, ...] = ()
    """pose_change: poses in order."""
    until: Guard = field(default_factory=Guard)
    timeout_s: float | None = None
    on_failure: str = "abort"


@dataclass(frozen=True)
class VehicleSection:
    """The controller's nominal model (not the simulator's truth)."""

    mass_kg: float = 0.032
    inertia_kgm2: tuple[float, float, float] = (1.112951e-5, 1.114361e-5, 2.162056e-5)
    arm_m: float = 0.046
    thrust_max_per_motor_n: float = 0.12
    thrust_cap_cmd: int = 60000


@dataclass(frozen=True)
class Transmission:
    """How setpoints go out: every loop tick (``periodic``), or the paper's ``event`` mode
    (only when the command changed by more than ``threshold``, and at least every
    ``max_interval_s``, which must stay well inside the firmware's 0.5 s watchdog)."""

    mode: str = "periodic"
    threshold: float = 0.5
    """event mode: the change (deg, or per cent of thrust) that triggers a send."""
    max_interval_s: float = 0.1


@dataclass(frozen=True)
class Geofence:
    x_m: tuple[float, float] = (-1.0, 1.5)
    y_m: tuple[float, float] = (-1.5, 1.5)
    z_m: tuple[float, float] = (0.0, 2.5)

    def contains(self, p: tuple[float, float, float]) -> bool:
        return all(lo <= v <= hi for v, (lo, hi) in zip(p, (self.x_m, self.y_m, self.z_m),
                                                        strict=True))


@dataclass(frozen=True)
class Safety:
    geofence: Geofence = field(default_factory=Geofence)
    max_speed_mps: float = 1.5
    max_tilt_deg: float = 30.0
    """Outside the perch; the perch itself is bounded by the tumble rule (< 60°)."""
    min_battery_v: float = 3.2
    link_timeout_s: float = 0.1
    """No state telemetry for this long (10 samples at 100 Hz) means the link is lost."""
    link_loss: dict[str, str] = field(
        default_factory=lambda: {"ground": "cut", "free": "land", "perch": "hold"}
    )
    """Policy per phase when the link is lost."""


@dataclass(frozen=True)
class World:
    """Used only when flying the simulator: becomes its sim:// settings."""

    profile: str = "paper"
    seed: int = 0
    wall_x_m: float | None = 1.05
    friction: str | float = "rubber"
    wind_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_mps: float = 0.0


@dataclass(frozen=True)
class Mission:
    name: str
    source: str
    """The file it was loaded from."""
    text: str
    """The YAML as written (recorded with the flight)."""
    description: str = ""
    vehicle: VehicleSection = field(default_factory=VehicleSection)
    controller: dict[str, Any] = field(default_factory=dict)
    """The ``controller:`` section, validated by ``controllers.load_config``."""
    shadow_controller: str | None = None
    """Shadow mode: this controller also runs on the same state every tick and is recorded
    (``/shadow/*``) but never sent, to judge a new law on real flights before trusting it."""
    loop_rate_hz: float = 100.0
    transmission: Transmission = field(default_factory=Transmission)
    safety: Safety = field(default_factory=Safety)
    world: World = field(default_factory=World)
    steps: tuple[Step, ...] = ()
