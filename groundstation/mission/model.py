"""The mission, declared once: pydantic v2 models that are both the file's schema and the
validated record the executor, the flight and the console read.

A mission file is YAML (``missions/*.yaml``). :mod:`groundstation.mission.loader` composes it,
validates it against :class:`Mission` (the step list against :data:`Step`, a union of one model
per :class:`StepKind`) and reports every problem as ``file:line:col: message``;
:mod:`groundstation.mission.schema` turns these models into ``missions/schema.json``.

Units are in the key names (``_m``, ``_s``, ``_rad``, ``_deg``, ``_hz``, ``_mps``, ``_kg``,
``_v``). Frames and signs are the project's (docs/frames.md): world x toward the wall, y left,
z up; θ > 0 nose down (toward the wall).

Conventions of these models:

- Records are frozen and refuse unknown keys (``extra="forbid"``).
- Numbers are strict (no ``"1.5"`` strings, no booleans) and finite; integers are integers.
- A section written as ``key:`` with no value means "all defaults".
- Fields marked runtime (``SkipJsonSchema``) are filled by the loader (where a step came from,
  the mission's text) and are not keys of the file.
- A field typed ``X | None`` without a meaning for null (``timeout_s``, the guard keys...) is
  None when left out; a file cannot write null there (:func:`~groundstation.mission.values.
  not_null`), code may pass None. The value types are :mod:`groundstation.mission.values`.
- Rules that need more than one field or section (a target inside the geofence, a perch the
  thrust can hold, the order of phases) are :mod:`groundstation.mission.checks`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StrictBool,
    StrictStr,
    model_validator,
)
from pydantic.fields import FieldInfo
from pydantic.json_schema import SkipJsonSchema
from pydantic_core import PydanticCustomError

from groundstation.mission.phases import MissionPhase
from groundstation.mission.values import (
    FRICTION_PROFILES,
    NUMBER,
    NonNegative,
    Pitch,
    Positive,
    Real,
    Side,
    Vec3,
    friction_value,
    not_null,
    shape,
)

TUMBLE_LIMIT_RAD = math.radians(60.0)
"""Firmware supervisor: tilt ≥ 60° for 1 s cuts the motors (docs/perch-physics.md, the tumble
rule)."""
THRUST_CAP_N = 0.44
"""Collective thrust the RPYT commander can ask for (docs/perch-physics.md)."""
MAX_EVENT_INTERVAL_S = 0.25
"""Event mode must re-send well inside the firmware's 0.5 s setpoint watchdog."""
G = 9.81
"""Gravity, m/s²."""


class StepKind(StrEnum):
    """What a step does; the YAML key of a step item (``- hover: {...}``)."""

    TAKEOFF = "takeoff"
    HOVER = "hover"
    APPROACH = "approach"
    PERCH = "perch"
    POSE_CHANGE = "pose_change"
    RELEASE = "release"
    LAND = "land"
    WAIT = "wait"


class FailurePolicy(StrEnum):
    """What a step does when its timeout expires or a guard fails: hold the current reference,
    land where it is, cut the motors (emergency stop), or abort the mission (land, exit 1)."""

    HOLD = "hold"
    LAND = "land"
    CUT = "cut"
    ABORT = "abort"


class TransmissionMode(StrEnum):
    """Setpoints every loop tick, or only on change (the paper's event mode)."""

    PERIODIC = "periodic"
    EVENT = "event"


class ControllerName(StrEnum):
    """The controllers a mission can name as its shadow."""

    CHNN = "chnn"
    FL = "fl"
    PID = "pid"


class WorldProfile(StrEnum):
    """The simulator's vehicle profiles."""

    CF21 = "cf21"
    PAPER = "paper"


STEP_KINDS = tuple(StepKind)
FAILURE_POLICIES = tuple(FailurePolicy)
PHASES = tuple(MissionPhase)
GUARD_KEYS = (
    "front_range_below_m", "front_range_above_m", "z_above_m", "z_below_m", "contact",
    "perched", "speed_below_mps",
)
"""Telemetry conditions an ``until:`` guard may combine (all must hold)."""


# ------------------------------------------------------------------------------ records


def _nullable_object(schema: dict[str, Any]) -> None:
    """JSON Schema: ``key:`` with no value is allowed where every key has a default."""
    if not schema.get("required"):
        schema["type"] = ["object", "null"]


class Record(BaseModel):
    """Base of every mission record: frozen, unknown keys refused, null means defaults."""

    model_config = ConfigDict(frozen=True, extra="forbid", json_schema_extra=_nullable_object)

    @model_validator(mode="before")
    @classmethod
    def _null_is_defaults(cls, data: Any) -> Any:
        return {} if data is None else data


def runtime_field(info: FieldInfo) -> bool:
    """A field the loader fills (not a key of the file)."""
    return any(isinstance(m, SkipJsonSchema) for m in info.metadata)


def file_keys(cls: type[BaseModel]) -> tuple[str, ...]:
    """The keys a file may write for this record, in the order messages list them (a step's
    own parameters first, then those every step has)."""
    own = [n for n, f in cls.model_fields.items() if not runtime_field(f)]
    common = [n for n in _StepBase.model_fields if n in own] if issubclass(cls, _StepBase) else []
    return tuple([n for n in own if n not in common] + common)


@dataclass(frozen=True)
class SourcePos:
    """Where a value came from, for messages: 1-based line and column."""

    file: str
    line: int
    col: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


class Guard(Record):
    """``until:`` — the step ends (successfully) as soon as all its conditions hold."""

    model_config = ConfigDict(json_schema_extra=None)

    front_range_below_m: Annotated[Positive | None, NUMBER] = Field(
        None, description="front ToF range below this, m")
    front_range_above_m: Annotated[Positive | None, NUMBER] = Field(
        None, description="front ToF range above this, m")
    z_above_m: Annotated[Real | None, NUMBER] = Field(None, description="height above this, m")
    z_below_m: Annotated[Real | None, NUMBER] = Field(None, description="height below this, m")
    contact: Annotated[StrictBool | None, not_null("true or false")] = Field(
        None, description="wall contact detected (true) or lost (false)")
    perched: Annotated[StrictBool | None, not_null("true or false")] = Field(
        None, description="perched: contact, still, pitch settled (true) or not")
    speed_below_mps: Annotated[Positive | None, NUMBER] = Field(
        None, description="speed below this, m/s")

    def is_empty(self) -> bool:
        return all(getattr(self, k) is None for k in GUARD_KEYS)


class PoseTarget(Record):
    """One pose of a ``pose_change``: pitch and/or height while perched, reached in
    ``duration_s``. A file must give at least one of the two (a check)."""

    model_config = ConfigDict(json_schema_extra={
        "description": "One pose while perched: pitch and/or height, reached in duration_s.",
        "anyOf": [{"required": ["theta_d_rad"]}, {"required": ["z_m"]}]})

    theta_d_rad: Annotated[Pitch | None, NUMBER] = Field(
        None, description="pitch, rad (> 0 nose toward the wall)")
    z_m: Annotated[Real | None, NUMBER] = Field(None, description="height, m")
    duration_s: Positive = Field(description="time to move to this pose and hold it, s")


# --------------------------------------------------------------------------------- steps


_OTHER_KINDS: dict[str, Any] = {
    "duration_s": None, "height_m": None, "target_m": None, "standoff_m": None,
    "speed_mps": None, "theta_d_rad": None, "ramp_s": None, "hold_s": None, "targets": (),
}
"""What a step answers for a parameter of another kind."""


class _StepBase(Record):
    """What every step has. A step also answers the parameters of the other kinds (None;
    ``targets``: empty), so code that reads a parameter after looking at ``kind`` need not
    know which model it holds."""

    model_config = ConfigDict(json_schema_extra=_nullable_object)

    name: StrictStr = Field("", description="label for logs and the summary; default "
                                            "'<n>:<kind>'")
    until: Guard = Field(default_factory=Guard, description="End the step (successfully) as "
                         "soon as all these telemetry conditions hold.")
    timeout_s: Annotated[Positive | None, NUMBER] = Field(
        None, description="fail the step after this long, s")
    on_failure: FailurePolicy = Field(
        FailurePolicy.ABORT,
        description="on timeout or a failed guard: hold the reference, land, cut the motors, "
                    "abort")
    pos: SkipJsonSchema[SourcePos]
    """Where the step's list item is in the file."""

    def __getattr__(self, name: str) -> Any:
        if name in _OTHER_KINDS:
            return _OTHER_KINDS[name]
        return super().__getattr__(name)  # type: ignore[misc]


class TakeoffStep(_StepBase):
    """Climb from the ground to height_m."""

    kind: SkipJsonSchema[Literal[StepKind.TAKEOFF]] = StepKind.TAKEOFF
    height_m: Positive = Field(description="target height, m")
    duration_s: Positive = Field(2.0, description="climb time, s")


class HoverStep(_StepBase):
    """Hold the current position."""

    kind: SkipJsonSchema[Literal[StepKind.HOVER]] = StepKind.HOVER
    duration_s: NonNegative = Field(description="how long, s")


class ApproachStep(_StepBase):
    """Fly to target_m, or toward the wall until the front ToF reads standoff_m."""

    model_config = ConfigDict(json_schema_extra=lambda s: (
        _nullable_object(s), s.update(oneOf=[{"required": ["target_m"]},
                                             {"required": ["standoff_m"]}])))

    kind: SkipJsonSchema[Literal[StepKind.APPROACH]] = StepKind.APPROACH
    target_m: Annotated[Vec3 | None, not_null("a list of 3 numbers")] = Field(
        None, description="target position [x, y, z], m")
    standoff_m: Annotated[Positive | None, NUMBER] = Field(
        None, description="stop this far from the wall (front ToF), m")
    speed_mps: Positive = Field(0.3, description="speed limit of the reference, m/s")
    duration_s: SkipJsonSchema[float | None] = None
    """Derived by the loader: the distance to the goal over the speed (None: not known)."""


class PerchStep(_StepBase):
    """Pitch up to theta_d_rad against the wall, detect contact, hold."""

    kind: SkipJsonSchema[Literal[StepKind.PERCH]] = StepKind.PERCH
    theta_d_rad: Pitch = Field(description="pitch, rad (> 0 nose toward the wall)")
    ramp_s: Positive = Field(0.1, description="pitch-up ramp time, s (touching the wall "
                             "first, the pivot law's reference: 0.1 s slips least)")
    hold_s: NonNegative = Field(5.0, description="time to hold once perched, s")


class PoseChangeStep(_StepBase):
    """While perched, move through a sequence of pitch and/or height targets."""

    kind: SkipJsonSchema[Literal[StepKind.POSE_CHANGE]] = StepKind.POSE_CHANGE
    targets: tuple[PoseTarget, ...] = Field(min_length=1, description="poses in order")


class ReleaseStep(_StepBase):
    """Leave the wall and return to hover."""

    kind: SkipJsonSchema[Literal[StepKind.RELEASE]] = StepKind.RELEASE
    duration_s: Positive = Field(1.5, description="time to pitch back and back off, s")


class LandStep(_StepBase):
    """Descend and stop the motors."""

    kind: SkipJsonSchema[Literal[StepKind.LAND]] = StepKind.LAND
    duration_s: Positive = Field(3.0, description="descent time, s")


class WaitStep(_StepBase):
    """Keep the current reference (any phase)."""

    kind: SkipJsonSchema[Literal[StepKind.WAIT]] = StepKind.WAIT
    duration_s: NonNegative = Field(description="how long, s")


STEP_TYPES: dict[StepKind, type[_StepBase]] = {
    StepKind.TAKEOFF: TakeoffStep, StepKind.HOVER: HoverStep, StepKind.APPROACH: ApproachStep,
    StepKind.PERCH: PerchStep, StepKind.POSE_CHANGE: PoseChangeStep,
    StepKind.RELEASE: ReleaseStep, StepKind.LAND: LandStep, StepKind.WAIT: WaitStep,
}
"""The model of each step kind, in the order of :class:`StepKind`."""

Step = Annotated[
    TakeoffStep | HoverStep | ApproachStep | PerchStep | PoseChangeStep | ReleaseStep | LandStep
    | WaitStep,
    Field(discriminator="kind"),
]
"""One mission step: the model of its ``kind``."""


def new_step(kind: StepKind | str, **fields: Any) -> Any:
    """The step of that kind with these fields (validated): ``new_step("hover", name="h",
    pos=..., duration_s=2.0)``."""
    return STEP_TYPES[StepKind(kind)](**fields)


# ------------------------------------------------------------------------------ sections


class VehicleSection(Record):
    """The controller's nominal model (not the simulator's truth)."""

    mass_kg: float = Field(0.032, strict=True, allow_inf_nan=False, gt=0.0, le=0.1,
                           description="mass, kg")
    inertia_kgm2: Annotated[tuple[Positive, Positive, Positive], shape(3)] = Field(
        (1.112951e-5, 1.114361e-5, 2.162056e-5),
        description="principal inertia [Ixx, Iyy, Izz], kg m²")
    arm_m: Positive = Field(0.046, description="motor arm length, m")
    thrust_max_per_motor_n: Positive = Field(0.12,
                                             description="thrust of one motor at full PWM, N")
    thrust_cap_cmd: int = Field(60000, strict=True, ge=1, le=65535,
                                description="highest RPYT thrust command")


class Loop(Record):
    """The host control loop."""

    rate_hz: float = Field(100.0, strict=True, allow_inf_nan=False, ge=10.0, le=500.0,
                           description="loop rate, Hz")


class Transmission(Record):
    """How setpoints go out: every loop tick (``periodic``), or the paper's ``event`` mode
    (only when the command changed by more than ``threshold``, and at least every
    ``max_interval_s``, which must stay well inside the firmware's 0.5 s watchdog)."""

    mode: TransmissionMode = Field(TransmissionMode.PERIODIC, description="periodic | event")
    threshold: Positive = Field(
        0.5, description="event: change that triggers a send (deg, or % thrust)")
    max_interval_s: float = Field(
        0.1, strict=True, allow_inf_nan=False, gt=0.0, le=MAX_EVENT_INTERVAL_S,
        description="event: re-send at least this often, s (≤ 0.25: watchdog is 0.5 s)")


class Geofence(Record):
    """Box the drone must stay inside, m."""

    x_m: Side = Field((-1.0, 1.5), description="[min, max] x, m")
    y_m: Side = Field((-1.5, 1.5), description="[min, max] y, m")
    z_m: Side = Field((0.0, 2.5), description="[min, max] z, m")

    def contains(self, p: tuple[float, float, float] | list[float]) -> bool:
        (x, y, z), ((x0, x1), (y0, y1), (z0, z1)) = p, (self.x_m, self.y_m, self.z_m)
        return x0 <= x <= x1 and y0 <= y <= y1 and z0 <= z <= z1


class LinkLoss(Record):
    """Policy per phase when the link is lost. Reads as a mapping too
    (``dict(safety.link_loss)``, ``link_loss["free"]``)."""

    ground: FailurePolicy = Field(FailurePolicy.CUT, description="ground phase")
    free: FailurePolicy = Field(FailurePolicy.LAND, description="free phase")
    perch: FailurePolicy = Field(FailurePolicy.HOLD, description="perch phase")

    def keys(self) -> tuple[MissionPhase, ...]:
        return PHASES

    def __getitem__(self, phase: str) -> FailurePolicy:
        return getattr(self, MissionPhase(phase).value)

    def get(self, phase: str, default: Any = None) -> Any:
        return self[phase] if phase in PHASES else default


class Safety(Record):
    """Limits the safety envelope enforces."""

    geofence: Geofence = Field(default_factory=Geofence,
                               description="Box the drone must stay inside, m.")
    max_speed_mps: float = Field(1.5, strict=True, allow_inf_nan=False, gt=0.0, le=3.0,
                                 description="speed limit, m/s")
    max_tilt_deg: float = Field(30.0, strict=True, allow_inf_nan=False, gt=0.0, lt=60.0,
                                description="tilt limit outside the perch, deg")
    """Outside the perch; the perch itself is bounded by the tumble rule (< 60°)."""
    min_battery_v: float = Field(3.2, strict=True, allow_inf_nan=False, ge=3.0, le=4.2,
                                 description="land below this battery voltage, V")
    link_timeout_s: float = Field(0.1, strict=True, allow_inf_nan=False, ge=0.03, le=2.0,
                                  description="no state telemetry for this long = link lost, s")
    """No state telemetry for this long (10 samples at 100 Hz) means the link is lost."""
    link_loss: LinkLoss = Field(default_factory=LinkLoss,
                                description="Policy per phase when the link is lost.")


class World(Record):
    """Simulator only: becomes its sim:// settings (``groundstation.flight.uri``)."""

    profile: WorldProfile = Field(WorldProfile.PAPER, description="vehicle profile")
    seed: int = Field(0, strict=True, ge=0, le=2**32 - 1, description="random seed")
    wall_x_m: Real | None = Field(1.05, description="wall plane x, m; null: no wall")
    friction: Annotated[Literal["rubber", "plastic", "wet"] | NonNegative,
                        BeforeValidator(friction_value)] = Field(
        "rubber",
        description="wall friction: rubber (μ 0.8) | plastic (0.35) | wet (0.3) | a number μ_s")
    wind_mps: Vec3 = Field((0.0, 0.0, 0.0), description="steady wind [x, y, z], m/s")
    gust_mps: NonNegative = Field(0.0, description="gust amplitude, m/s")


def _controller(data: Any) -> Any:
    """The ``controller:`` section, checked by ``controllers.load_config`` (which names the
    key path it refuses: ``controller.a.b must ...``); kept as the mapping it was."""
    import controllers  # the package of pure control laws: numpy only

    data = {} if data is None else data
    try:
        controllers.load_config(data)
    except (ValueError, TypeError) as exc:
        raise PydanticCustomError("controller", "{message}", {"message": str(exc)}) from None
    return data


class Mission(Record):
    """A groundstation mission: sections, then the steps in order."""

    model_config = ConfigDict(title="groundstation mission", json_schema_extra=None)

    name: StrictStr = Field("", description="mission name; default: the file name")
    description: StrictStr = Field("", description="free text for the operator")
    vehicle: VehicleSection = Field(
        default_factory=VehicleSection,
        description="The controller's nominal model (not the simulator's truth).")
    controller: Annotated[dict[str, Any], BeforeValidator(_controller)] = Field(
        default_factory=dict, description="controller type and gains: see controllers/config.py")
    """Validated by ``controllers.load_config``; kept as written."""
    shadow_controller: Annotated[ControllerName | None,
                                 not_null("one of " + ", ".join(ControllerName))] = Field(
        None, description="a second controller run on the same state every tick, recorded, "
                          "never sent")
    """Shadow mode: this controller also runs on the same state every tick and is recorded
    (``/shadow/*``) but never sent, to judge a new law on real flights before trusting it."""
    loop: Loop = Field(default_factory=Loop, description="The host control loop.")
    transmission: Transmission = Field(
        default_factory=Transmission,
        description="How setpoints go out: every tick, or on change (event).")
    safety: Safety = Field(default_factory=Safety,
                           description="Limits the safety envelope enforces.")
    world: World = Field(default_factory=World,
                         description="Simulator only: becomes its sim:// settings.")
    steps: tuple[Step, ...] = Field(description="the mission's steps, in order",
                                    json_schema_extra={"minItems": 1})
    source: SkipJsonSchema[str] = "<mission>"
    """The file it was loaded from."""
    text: SkipJsonSchema[str] = ""
    """The YAML as written (recorded with the flight)."""

    @property
    def loop_rate_hz(self) -> float:
        return self.loop.rate_hz


# ----------------------------------------------------------------------------- physics


def friction_mu(friction: str | float) -> float:
    """μ_s of a world friction setting (a profile name or a number)."""
    return FRICTION_PROFILES[friction] if isinstance(friction, str) else float(friction)


def perch_thrust_min_n(mass_kg: float, theta_rad: float, mu: float) -> float:
    """Least thrust that keeps a perch from sliding down: T (cos θ + μ sin θ) ≥ m g
    (docs/perch-physics.md, the friction window)."""
    return mass_kg * G / (math.cos(theta_rad) + mu * math.sin(theta_rad))
