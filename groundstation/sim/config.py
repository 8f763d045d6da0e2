"""Simulator configuration from a URI query, a dict, or a YAML/JSON file.

All three use the same flat keys, the fields of ``SimSettings``, so what works in
``sim://?wall_x=1.2`` works in a config file as ``wall_x: 1.2`` and in ``groundstation sim
--set wall_x=1.2``. A mapping of keys is one layer applied on top of a base ``SimConfig``
(the defaults, or the layer below: a ``config`` file goes under the keys beside it).

Unknown keys and bad values raise ``ValueError`` naming the key. The texts are the ones users
know (``sim config: loss_down must be within 0..1, got 2``); a profile or friction name that is
not known reads as ``profiles`` and ``scene`` word it. When several keys are bad, the first one
in the mapping's order is reported (unknown keys before bad values, the sorted-first one).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any
from urllib.parse import parse_qsl, urlsplit

import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    InstanceOf,
    ValidationError,
    ValidationInfo,
)
from pydantic_core import ErrorDetails, PydanticCustomError

from groundstation.sim.faults import Faults
from groundstation.sim.profiles import ProfileName, VehicleProfile, get_profile
from groundstation.sim.scene import FrictionProfile, Scene, friction_from

LOCKSTEP = 0.0
"""``speed`` value meaning: virtual time, advanced only by the caller."""

_PREFIX = "sim config: "


@dataclass(frozen=True)
class StartPose:
    """Where the vehicle boots: on the floor at (x, y), facing yaw (m, m, rad; world frame)."""

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class SimConfig:
    """One vehicle's resolved configuration: what ``SimVehicle`` is built from.

    ``faults`` is the vehicle's live fault set (tests and the operator change it at run time),
    so two vehicles must not share one ``SimConfig``'s faults unless they mean to.
    """

    profile: VehicleProfile = field(default_factory=lambda: get_profile(ProfileName.CF21))
    scene: Scene = field(default_factory=Scene)
    faults: Faults = field(default_factory=Faults)
    start: StartPose = field(default_factory=StartPose)
    seed: int = 0
    speed: float = 1.0
    """Real-time factor; ``LOCKSTEP`` (0) for a caller-driven virtual clock."""
    sensor_noise_scale: float = 1.0
    """Multiplier of every sensor's white noise (IMU, flow, rangers, battery voltage) as the
    fake generates it; the onboard estimator keeps assuming the nominal noise. 1 = nominal."""

    @property
    def lockstep(self) -> bool:
        return self.speed == LOCKSTEP


# --------------------------------------------------------------------------- value parsers
# Each parser takes the raw value (a URI's text, or whatever YAML/JSON made of it) and
# returns the field's type, or raises the error users see for that key.


def _bad(text: str) -> PydanticCustomError:
    """A bad value; ``text`` names the key and is shown after ``sim config: ``."""
    return PydanticCustomError("sim_setting", "{text}", {"text": text})


def _to_float(key: str, value: Any) -> float:
    try:
        result = float(value)
    except (TypeError, ValueError):
        raise _bad(f"{key} must be a number, got {value!r}") from None
    if not math.isfinite(result):
        raise _bad(f"{key} must be finite, got {value!r}")
    return result


def _to_int(key: str, value: Any) -> int:
    try:
        return int(str(value), 0)
    except (TypeError, ValueError):
        raise _bad(f"{key} must be an integer, got {value!r}") from None


def _number(value: Any, info: ValidationInfo) -> float:
    """Anything ``float()`` takes, finite: ``1.5``, ``"1e-3"``, ``" 2 "``."""
    return _to_float(str(info.field_name), value)


def _integer(value: Any, info: ValidationInfo) -> int:
    """An integer literal in any base Python reads (``7``, ``"0x10"``); no fractions."""
    return _to_int(str(info.field_name), value)


def _flag(value: Any, info: ValidationInfo) -> bool:
    """``0/1``, ``true/false``, ``yes/no``, ``on/off`` (any case), or a YAML boolean."""
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in ("1", "true", "yes", "on"):
        return True
    if text in ("0", "false", "no", "off"):
        return False
    raise _bad(f"{info.field_name} must be 0/1 or true/false, got {value!r}")


def _speed(value: Any, info: ValidationInfo) -> float:
    """A real-time factor > 0, or ``lockstep`` / ``max`` (→ ``LOCKSTEP``)."""
    if str(value).strip().lower() in ("lockstep", "max"):
        return LOCKSTEP
    speed = _to_float("speed", value)
    if speed <= 0:
        raise _bad("speed must be > 0, or lockstep")
    return speed


def _wall_x(value: Any, info: ValidationInfo) -> float | None:
    """A number, or ``none`` / empty for no wall."""
    if str(value).strip().lower() in ("none", ""):
        return None
    return _to_float("wall_x", value)


def _profile(value: Any) -> ProfileName:
    get_profile(str(value))  # the profiles' own "unknown vehicle profile" error
    return ProfileName(str(value))


def _motor(value: Any, info: ValidationInfo) -> tuple[int, float]:
    """``INDEX:FRACTION`` (``2:0.7``); a bare ``INDEX`` means fraction 0 (the motor is dead).
    The ranges are the faults' own check, made once all keys are applied."""
    index, _, fraction = str(value).partition(":")
    return _to_int("motor index", index), _to_float("motor fraction", fraction or "0")


Number = Annotated[float | None, BeforeValidator(_number)]
Integer = Annotated[int | None, BeforeValidator(_integer)]
Flag = Annotated[bool | None, BeforeValidator(_flag)]


@dataclass(frozen=True)
class OutOfRange:
    """How a key reads when its value breaks the field's bounds: ``below`` for ``ge``,
    ``above`` (default: the same) for ``le``. Templates see ``key``, ``value`` and the bounds
    ``lo`` / ``hi`` as ``:g`` text."""

    below: str
    above: str = ""

    def text(self, key: str, value: float, lo: float, hi: float, too_high: bool) -> str:
        template = self.above if too_high and self.above else self.below
        return template.format(key=key, value=value, lo=f"{lo:g}", hi=f"{hi:g}")


_SPAN = OutOfRange("{key} {value:g} out of range {lo}..{hi}")
_PROBABILITY = OutOfRange("{key} must be within 0..1, got {value:g}")
_NON_NEGATIVE = OutOfRange("{key} must be >= 0, got {value:g}")


class SimSettings(BaseModel):
    """One layer of flat simulator settings; a field left out leaves the base as it is."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    profile: Annotated[ProfileName | None, BeforeValidator(_profile)] = Field(
        None, description="vehicle profile: cf21 | paper"
    )
    mass_kg: Annotated[Number, OutOfRange("{key} {value} out of range {lo}..{hi}")] = Field(
        None, ge=0.005, le=0.2, description="override the profile's mass"
    )
    thrust_scale: Annotated[Number, _SPAN] = Field(
        None, ge=0.5, le=1.5,
        description="true thrust over the firmware's thrust map (0.5..1.5; 1.15 = +15 %)",
    )
    drag_scale: Annotated[Number, _SPAN] = Field(
        None, ge=0.0, le=10.0,
        description="multiplier of the translational drag coefficients (0..10)",
    )
    noise_scale: Annotated[Number, OutOfRange(_NON_NEGATIVE.below, _SPAN.below)] = Field(
        None, ge=0.0, le=10.0,
        description="multiplier of every sensor's white noise: IMU, flow, rangers, battery (0..10)",
    )
    seed: Integer = Field(None, description="random seed (integer)")
    speed: Annotated[float | None, BeforeValidator(_speed)] = Field(
        None, ge=LOCKSTEP, description="real-time factor (1 = real time), or lockstep | max"
    )
    wall_x: Annotated[float | None, BeforeValidator(_wall_x)] = Field(
        None, description="wall plane x in metres, or none"
    )
    friction: Annotated[InstanceOf[FrictionProfile] | None, BeforeValidator(friction_from)] = (
        Field(None, description="wall material: rubber | plastic | wet, or a static friction "
              "coefficient")
    )
    wind_x: Number = Field(None, description="constant wind along x, m/s")
    wind_y: Number = Field(None, description="constant wind along y, m/s")
    wind_z: Number = Field(None, description="constant wind along z, m/s")
    gust: Annotated[Number, _NON_NEGATIVE] = Field(
        None, ge=0.0, description="gust standard deviation, m/s"
    )
    gust_tau_s: Number = Field(
        None, description="gust correlation time, s (at least 1 ms is used)"
    )
    loss: Annotated[Number, _PROBABILITY] = Field(
        None, ge=0.0, le=1.0,
        description="packet loss both ways (0..1); a later loss_up / loss_down overrides one way",
    )
    loss_up: Annotated[Number, _PROBABILITY] = Field(
        None, ge=0.0, le=1.0, description="uplink (setpoint) loss (0..1)"
    )
    loss_down: Annotated[Number, _PROBABILITY] = Field(
        None, ge=0.0, le=1.0, description="downlink (log/echo) loss (0..1)"
    )
    latency_ms: Annotated[Number, _NON_NEGATIVE] = Field(
        None, ge=0.0, description="one-way added latency, ms"
    )
    jitter_ms: Annotated[Number, _NON_NEGATIVE] = Field(
        None, ge=0.0, description="one-way added jitter, ms"
    )
    tof_dropout: Flag = Field(None, description="all rangers invalid (0/1)")
    flow_dropout: Flag = Field(None, description="flow deck invalid (0/1)")
    battery_sag_v: Annotated[Number, _NON_NEGATIVE] = Field(
        None, ge=0.0, description="extra battery sag, V"
    )
    motor: Annotated[tuple[int, float] | None, BeforeValidator(_motor)] = Field(
        None, description="degraded motor as INDEX:FRACTION, e.g. 2:0.7"
    )
    x: Number = Field(None, description="start x, m")
    y: Number = Field(None, description="start y, m")
    yaw: Number = Field(None, description="start yaw, deg")
    config: str | None = Field(None, description="path of a YAML or JSON file with these keys")

    @classmethod
    def parse(cls, values: Mapping[Any, Any]) -> SimSettings:
        """Validate one mapping of keys; ``ValueError`` with the first problem's text."""
        order = list(values)
        try:
            settings = cls.model_validate(dict(values))
        except ValidationError as exc:
            raise ValueError(_first_problem(exc.errors(), order)) from None
        if "loss" in values:  # the later of ``loss`` and ``loss_up`` / ``loss_down`` wins
            earlier = [k for k in ("loss_up", "loss_down")
                       if k in values and order.index(k) < order.index("loss")]
            settings = settings.model_copy(update=dict.fromkeys(earlier))
        return settings

    def apply(self, base: SimConfig) -> SimConfig:
        """``base`` with the keys of this layer changed (the faults copied, never shared)."""
        given = self.model_fields_set
        profile = base.profile
        if self.profile is not None:
            profile = get_profile(self.profile)
        if self.mass_kg is not None:
            profile = replace(profile, mass_kg=self.mass_kg)
        scales = {
            k: v for k in ("thrust_scale", "drag_scale") if (v := getattr(self, k)) is not None
        }
        if scales:  # on whichever profile this layer ends up with
            profile = replace(profile, **scales)
        scene = base.scene
        if "wall_x" in given:
            scene = replace(scene, wall_x_m=self.wall_x)
        if self.friction is not None:
            scene = replace(scene, friction=self.friction)
        wind = scene.wind
        mean = list(wind.mean_mps)
        for axis, value in enumerate((self.wind_x, self.wind_y, self.wind_z)):
            if value is not None:
                mean[axis] = value
        wind = replace(wind, mean_mps=(mean[0], mean[1], mean[2]))
        if self.gust is not None:
            wind = replace(wind, gust_std_mps=self.gust)
        if self.gust_tau_s is not None:
            wind = replace(wind, gust_tau_s=max(1e-3, self.gust_tau_s))
        scene = replace(scene, wind=wind)
        faults = self._faults(replace(base.faults))
        start = base.start
        if self.x is not None:
            start = replace(start, x_m=self.x)
        if self.y is not None:
            start = replace(start, y_m=self.y)
        if self.yaw is not None:
            start = replace(start, yaw_rad=math.radians(self.yaw))
        return SimConfig(
            profile=profile,
            scene=scene,
            faults=faults,
            start=start,
            seed=base.seed if self.seed is None else self.seed,
            speed=base.speed if self.speed is None else self.speed,
            sensor_noise_scale=(
                base.sensor_noise_scale if self.noise_scale is None else self.noise_scale
            ),
        )

    def _faults(self, faults: Faults) -> Faults:
        """This layer's fault keys written into ``faults`` (a copy), then checked as a whole."""
        if self.loss is not None:
            faults.uplink_loss = faults.downlink_loss = self.loss
        for key in ("loss_up", "loss_down", "latency_ms", "jitter_ms", "tof_dropout",
                    "flow_dropout", "battery_sag_v"):
            value = getattr(self, key)
            if value is not None:
                setattr(faults, _FAULT_FIELD.get(key, key), value)
        if self.motor is not None:
            faults.motor_index, faults.motor_fraction = self.motor
        try:
            faults.validate()
        except ValueError as exc:
            raise ValueError(f"{_PREFIX}{exc}") from None
        return faults


_FAULT_FIELD = {"loss_up": "uplink_loss", "loss_down": "downlink_loss"}

KEYS: dict[str, str] = {
    name: info.description or "" for name, info in SimSettings.model_fields.items()
}
"""Every settings key and what it does."""


def _first_problem(errors: list[ErrorDetails], order: list[Any]) -> str:
    """The text of the problem users see: an unknown key first, else the earliest bad key."""
    unknown = [e["loc"][0] for e in errors if e["type"] in ("extra_forbidden", "invalid_key")]
    if unknown:
        key = sorted(unknown, key=str)[0]
        return f"{_PREFIX}unknown key {key!r}; known keys: {', '.join(sorted(KEYS))}"

    def position(e: ErrorDetails) -> int:
        at = order.index(e["loc"][0])
        if e["loc"][0] == "mass_kg" and e["type"] == "sim_setting" and "profile" in order:
            at = min(at, order.index("profile"))  # a profile key reads the mass beside it
        return at

    error = min(errors, key=position)
    key = str(error["loc"][0])
    ctx = error.get("ctx", {})
    if error["type"] == "sim_setting":
        return _PREFIX + ctx["text"]
    if error["type"] == "value_error":  # a profile or friction name: their own wording
        return str(ctx["error"])
    metadata = SimSettings.model_fields[key].metadata
    style = next((m for m in metadata if isinstance(m, OutOfRange)), None)
    if style is not None and error["type"] in ("greater_than_equal", "less_than_equal"):
        # the field's bounds, as pydantic keeps them (annotated_types' Ge / Le)
        lo = next((m.ge for m in metadata if hasattr(m, "ge")), -math.inf)
        hi = next((m.le for m in metadata if hasattr(m, "le")), math.inf)
        too_high = error["type"] == "less_than_equal"
        return _PREFIX + style.text(key, error["input"], float(lo), float(hi), too_high)
    return f"{_PREFIX}{key}: {error['msg']}"


def load_file(path: str | Path) -> dict[str, Any]:
    """Read a flat mapping of config keys from YAML or JSON."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ValueError(f"{_PREFIX}cannot read {p}: {exc.strerror}") from None
    data = json.loads(text) if p.suffix == ".json" else yaml.safe_load(text)
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ValueError(f"{_PREFIX}{p} must hold a mapping of keys, not {type(data).__name__}")
    return dict(data)


def from_mapping(values: Mapping[str, Any], base: SimConfig | None = None) -> SimConfig:
    """Apply flat config keys on top of ``base`` (defaults if None); a ``config`` file's keys
    go first, under the others."""
    cfg = base or SimConfig()
    values = dict(values)
    if "config" in values:
        cfg = from_mapping(load_file(values.pop("config")), cfg)
    return SimSettings.parse(values).apply(cfg)


def parse_sim_uri(uri: str) -> tuple[str, SimConfig]:
    """Split ``sim://ID?key=value&...`` into the vehicle id and its configuration."""
    parts = urlsplit(uri)
    if parts.scheme != "sim":
        raise ValueError(f"not a sim:// URI: {uri!r}")
    vehicle_id = (parts.netloc + parts.path).strip("/") or "0"
    pairs = parse_qsl(parts.query, keep_blank_values=True)
    seen: dict[str, str] = {}
    for key, value in pairs:
        if key in seen:
            raise ValueError(f"sim URI {uri!r}: key {key!r} given twice")
        seen[key] = value
    try:
        return vehicle_id, from_mapping(seen)
    except ValueError as exc:
        raise ValueError(f"sim URI {uri!r}: {exc}") from None
