"""The mission file's key tables: one description that both the loader and ``schema.json`` use.

The loader walks these specs to validate a YAML node tree (with positions); :func:`json_schema`
turns the same specs into the JSON Schema that editors use for completion. Keeping one source
is why the committed ``missions/schema.json`` can be tested to equal the generated one.
Units are in the key names (``_m``, ``_s``, ``_rad``, ``_deg``, ``_hz``, ``_mps``, ``_kg``,
``_v``) so a file reads unambiguously without the docs.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from groundstation.mission.model import (
    FAILURE_POLICIES,
    GUARD_KEYS,
    PHASES,
    STEP_KINDS,
    Geofence,
    Safety,
    Transmission,
    VehicleSection,
    World,
)

TUMBLE_LIMIT_RAD = math.radians(60.0)
"""Firmware supervisor: tilt ≥ 60° for 1 s cuts the motors (physics doc §2.6)."""
THRUST_CAP_N = 0.44
"""Collective thrust the RPYT commander can ask for (physics doc §4.2)."""
MAX_EVENT_INTERVAL_S = 0.25
"""Event mode must re-send well inside the firmware's 0.5 s setpoint watchdog."""
FRICTION_PROFILES = {"rubber": 0.8, "plastic": 0.35, "wet": 0.3}
"""Static friction μ_s of the named world profiles (physics doc §4.2 test profiles)."""
WORLD_PROFILES = ("cf21", "paper")
TRANSMISSION_MODES = ("periodic", "event")
G = 9.81


@dataclass(frozen=True)
class Num:
    """A number (or an integer) with optional bounds."""

    doc: str
    default: float | int | None = None
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    integer: bool = False
    nullable: bool = False


@dataclass(frozen=True)
class Bool:
    doc: str
    default: bool | None = None


@dataclass(frozen=True)
class Text:
    doc: str
    default: str | None = None


@dataclass(frozen=True)
class Choice:
    doc: str
    choices: tuple[str, ...]
    default: str | None = None


@dataclass(frozen=True)
class Vec:
    """A fixed-length list of numbers (positions, inertia)."""

    doc: str
    n: int
    item: Num
    default: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Interval:
    """``[lo, hi]`` with lo < hi (geofence sides)."""

    doc: str
    default: tuple[float, float] | None = None


@dataclass(frozen=True)
class Friction:
    """A named friction profile or a number μ_s ≥ 0."""

    doc: str
    default: str = "rubber"


@dataclass(frozen=True)
class Opaque:
    """A mapping validated elsewhere (the controller section: ``controllers.load_config``)."""

    doc: str


@dataclass(frozen=True)
class Obj:
    """A mapping with known keys; ``nullable`` lets ``key:`` (null) mean "all defaults"."""

    doc: str
    fields: dict[str, Any]
    required: tuple[str, ...] = ()
    nullable: bool = False


@dataclass(frozen=True)
class ListOf:
    doc: str
    item: Any
    min_items: int = 0


@dataclass(frozen=True)
class Steps:
    """The step list: each item is a one-key mapping ``{kind: {parameters}}``."""

    doc: str
    kinds: dict[str, Obj] = field(default_factory=dict)


_V, _T, _G, _S, _W = VehicleSection(), Transmission(), Geofence(), Safety(), World()

GUARD = Obj(
    "End the step (successfully) as soon as all these telemetry conditions hold.",
    {
        "front_range_below_m": Num("front ToF range below this, m", gt=0.0),
        "front_range_above_m": Num("front ToF range above this, m", gt=0.0),
        "z_above_m": Num("height above this, m"),
        "z_below_m": Num("height below this, m"),
        "contact": Bool("wall contact detected (true) or lost (false)"),
        "perched": Bool("perched: contact, still, pitch settled (true) or not"),
        "speed_below_mps": Num("speed below this, m/s", gt=0.0),
    },
)
assert tuple(GUARD.fields) == GUARD_KEYS

COMMON: dict[str, Any] = {
    "name": Text("label for logs and the summary; default '<n>:<kind>'"),
    "until": GUARD,
    "timeout_s": Num("fail the step after this long, s", gt=0.0),
    "on_failure": Choice(
        "on timeout or a failed guard: hold the reference, land, cut the motors, abort",
        FAILURE_POLICIES,
        "abort",
    ),
}

PITCH = Num("pitch, rad (> 0 nose toward the wall)", gt=0.0, lt=math.pi / 2)

POSE = Obj(
    "One pose while perched: pitch and/or height, reached in duration_s.",
    {
        "theta_d_rad": PITCH,
        "z_m": Num("height, m"),
        "duration_s": Num("time to move to this pose and hold it, s", gt=0.0),
    },
    required=("duration_s",),
)


def _kind(doc: str, params: dict[str, Any], required: tuple[str, ...] = ()) -> Obj:
    return Obj(doc, {**params, **COMMON}, required=required, nullable=not required)


KINDS: dict[str, Obj] = {
    "takeoff": _kind(
        "Climb from the ground to height_m.",
        {
            "height_m": Num("target height, m", gt=0.0),
            "duration_s": Num("climb time, s", 2.0, gt=0.0),
        },
        ("height_m",),
    ),
    "hover": _kind(
        "Hold the current position.",
        {"duration_s": Num("how long, s", ge=0.0)},
        ("duration_s",),
    ),
    "approach": _kind(
        "Fly to target_m, or toward the wall until the front ToF reads standoff_m.",
        {
            "target_m": Vec("target position [x, y, z], m", 3, Num("m")),
            "standoff_m": Num("stop this far from the wall (front ToF), m", gt=0.0),
            "speed_mps": Num("speed limit of the reference, m/s", 0.3, gt=0.0),
        },
    ),
    "perch": _kind(
        "Pitch up to theta_d_rad against the wall, detect contact, hold.",
        {
            "theta_d_rad": PITCH,
            "ramp_s": Num("pitch-up ramp time, s (touching the wall first, the pivot law's "
                          "reference: 0.1 s slips least)", 0.1, gt=0.0),
            "hold_s": Num("time to hold once perched, s", 5.0, ge=0.0),
        },
        ("theta_d_rad",),
    ),
    "pose_change": _kind(
        "While perched, move through a sequence of pitch and/or height targets.",
        {"targets": ListOf("poses in order", POSE, min_items=1)},
        ("targets",),
    ),
    "release": _kind(
        "Leave the wall and return to hover.",
        {"duration_s": Num("time to pitch back and back off, s", 1.5, gt=0.0)},
    ),
    "land": _kind(
        "Descend and stop the motors.",
        {"duration_s": Num("descent time, s", 3.0, gt=0.0)},
    ),
    "wait": _kind(
        "Keep the current reference (any phase).",
        {"duration_s": Num("how long, s", ge=0.0)},
        ("duration_s",),
    ),
}
assert tuple(KINDS) == STEP_KINDS

POLICY = Choice("link-loss policy", FAILURE_POLICIES)

MISSION = Obj(
    "A groundstation mission: sections, then the steps in order.",
    {
        "name": Text("mission name; default: the file name"),
        "description": Text("free text for the operator"),
        "vehicle": Obj(
            "The controller's nominal model (not the simulator's truth).",
            {
                "mass_kg": Num("mass, kg", _V.mass_kg, gt=0.0, le=0.1),
                "inertia_kgm2": Vec(
                    "principal inertia [Ixx, Iyy, Izz], kg m²", 3, Num("kg m²", gt=0.0),
                    _V.inertia_kgm2,
                ),
                "arm_m": Num("motor arm length, m", _V.arm_m, gt=0.0),
                "thrust_max_per_motor_n": Num(
                    "thrust of one motor at full PWM, N", _V.thrust_max_per_motor_n, gt=0.0
                ),
                "thrust_cap_cmd": Num(
                    "highest RPYT thrust command", _V.thrust_cap_cmd, ge=1, le=65535,
                    integer=True,
                ),
            },
            nullable=True,
        ),
        "controller": Opaque("controller type and gains: see controllers/config.py"),
        "shadow_controller": Choice(
            "a second controller run on the same state every tick, recorded, never sent",
            ("chnn", "fl", "pid"),
        ),
        "loop": Obj(
            "The host control loop.",
            {"rate_hz": Num("loop rate, Hz", 100.0, ge=10.0, le=500.0)},
            nullable=True,
        ),
        "transmission": Obj(
            "How setpoints go out: every tick, or on change (event).",
            {
                "mode": Choice("periodic | event", TRANSMISSION_MODES, _T.mode),
                "threshold": Num(
                    "event: change that triggers a send (deg, or % thrust)", _T.threshold,
                    gt=0.0,
                ),
                "max_interval_s": Num(
                    "event: re-send at least this often, s (≤ 0.25: watchdog is 0.5 s)",
                    _T.max_interval_s, gt=0.0, le=MAX_EVENT_INTERVAL_S,
                ),
            },
            nullable=True,
        ),
        "safety": Obj(
            "Limits the safety envelope enforces.",
            {
                "geofence": Obj(
                    "Box the drone must stay inside, m.",
                    {
                        "x_m": Interval("[min, max] x, m", _G.x_m),
                        "y_m": Interval("[min, max] y, m", _G.y_m),
                        "z_m": Interval("[min, max] z, m", _G.z_m),
                    },
                    nullable=True,
                ),
                "max_speed_mps": Num("speed limit, m/s", _S.max_speed_mps, gt=0.0, le=3.0),
                "max_tilt_deg": Num(
                    "tilt limit outside the perch, deg", _S.max_tilt_deg, gt=0.0, lt=60.0
                ),
                "min_battery_v": Num(
                    "land below this battery voltage, V", _S.min_battery_v, ge=3.0, le=4.2
                ),
                "link_timeout_s": Num(
                    "no state telemetry for this long = link lost, s", _S.link_timeout_s,
                    ge=0.03, le=2.0,
                ),
                "link_loss": Obj(
                    "Policy per phase when the link is lost.",
                    {p: Choice(f"{p} phase", FAILURE_POLICIES, _S.link_loss[p]) for p in PHASES},
                    nullable=True,
                ),
            },
            nullable=True,
        ),
        "world": Obj(
            "Simulator only: becomes its sim:// settings.",
            {
                "profile": Choice("vehicle profile", WORLD_PROFILES, _W.profile),
                "seed": Num("random seed", _W.seed, ge=0, le=2**32 - 1, integer=True),
                "wall_x_m": Num("wall plane x, m; null: no wall", _W.wall_x_m, nullable=True),
                "friction": Friction(
                    "wall friction: rubber (μ 0.8) | plastic (0.35) | wet (0.3) | a number μ_s"
                ),
                "wind_mps": Vec("steady wind [x, y, z], m/s", 3, Num("m/s"), _W.wind_mps),
                "gust_mps": Num("gust amplitude, m/s", _W.gust_mps, ge=0.0),
            },
            nullable=True,
        ),
        "steps": Steps("the mission's steps, in order", KINDS),
    },
    required=("steps",),
)


# ------------------------------------------------------------------------------ JSON Schema


def _json(spec: Any) -> dict[str, Any]:
    """One spec as a JSON Schema fragment."""
    out: dict[str, Any]
    if isinstance(spec, Num):
        out = {"type": "integer" if spec.integer else "number"}
        for rule, key in (("gt", "exclusiveMinimum"), ("ge", "minimum"),
                          ("lt", "exclusiveMaximum"), ("le", "maximum")):
            bound = getattr(spec, rule)
            if bound is not None:
                out[key] = bound
        if spec.nullable:
            out = {"anyOf": [out, {"type": "null"}]}
    elif isinstance(spec, Bool):
        out = {"type": "boolean"}
    elif isinstance(spec, Text):
        out = {"type": "string"}
    elif isinstance(spec, Choice):
        out = {"enum": list(spec.choices)}
    elif isinstance(spec, Vec):
        item = _json(spec.item)
        item.pop("description", None)
        out = {"type": "array", "items": item, "minItems": spec.n, "maxItems": spec.n}
    elif isinstance(spec, Interval):
        out = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
    elif isinstance(spec, Friction):
        out = {"anyOf": [{"enum": list(FRICTION_PROFILES)}, {"type": "number", "minimum": 0}]}
    elif isinstance(spec, Opaque):
        out = {"type": ["object", "null"]}
    elif isinstance(spec, ListOf):
        out = {"type": "array", "items": _json(spec.item), "minItems": spec.min_items}
    elif isinstance(spec, Steps):
        variants = [
            {
                "type": "object",
                "properties": {kind: _json(obj)},
                "required": [kind],
                "additionalProperties": False,
            }
            for kind, obj in spec.kinds.items()
        ]
        out = {"type": "array", "minItems": 1, "items": {"oneOf": variants}}
    elif isinstance(spec, Obj):
        out = {
            "type": ["object", "null"] if spec.nullable else "object",
            "properties": {k: _json(v) for k, v in spec.fields.items()},
            "additionalProperties": False,
        }
        if spec.required:
            out["required"] = list(spec.required)
        if "target_m" in spec.fields and "standoff_m" in spec.fields:
            out["oneOf"] = [{"required": ["target_m"]}, {"required": ["standoff_m"]}]
        if "theta_d_rad" in spec.fields and "z_m" in spec.fields:
            out["anyOf"] = [{"required": ["theta_d_rad"]}, {"required": ["z_m"]}]
    else:  # pragma: no cover - a new spec class without a JSON form is a bug here
        raise TypeError(f"no JSON Schema for {spec!r}")
    doc = getattr(spec, "doc", None)
    default = getattr(spec, "default", None)
    described = {"description": doc} if doc else {}
    if default is not None and not isinstance(spec, Obj | Steps | ListOf):
        described["default"] = list(default) if isinstance(default, tuple) else default
    return {**described, **out}


def json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a mission file, generated from :data:`MISSION`."""
    body = _json(MISSION)
    body["type"] = "object"
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "groundstation mission",
        **body,
    }


def json_schema_text() -> str:
    """The committed form of ``missions/schema.json`` (stable order, trailing newline)."""
    return json.dumps(json_schema(), indent=2, ensure_ascii=False) + "\n"


def write_schema(path: str | Path = "missions/schema.json") -> None:
    """Regenerate the committed schema: ``uv run python -m groundstation.mission.schema``."""
    Path(path).write_text(json_schema_text(), encoding="utf-8")


if __name__ == "__main__":
    write_schema()
