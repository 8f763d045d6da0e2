"""Simulator configuration from a URI query, a dict, or a YAML/JSON file.

All three use the same flat keys, so what works in ``sim://?wall_x=1.2`` works in a config file
as ``wall_x: 1.2``. Unknown keys and bad values raise ``ValueError`` naming the key.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any
from urllib.parse import parse_qsl, urlsplit

import yaml

from groundstation.sim.faults import Faults
from groundstation.sim.profiles import VehicleProfile, get_profile
from groundstation.sim.scene import Scene, friction_from

LOCKSTEP = 0.0
"""``speed`` value meaning: virtual time, advanced only by the caller."""


@dataclass(frozen=True)
class StartPose:
    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0


@dataclass
class SimConfig:
    profile: VehicleProfile = field(default_factory=lambda: get_profile("cf21"))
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


KEYS: dict[str, str] = {
    "profile": "vehicle profile: cf21 | paper",
    "mass_kg": "override the profile's mass",
    "thrust_scale": "true thrust over the firmware's thrust map (0.5..1.5; 1.15 = +15 %)",
    "drag_scale": "multiplier of the translational drag coefficients (0..10)",
    "noise_scale": "multiplier of every sensor's white noise: IMU, flow, rangers, battery (0..10)",
    "seed": "random seed (integer)",
    "speed": "real-time factor (1 = real time), or lockstep | max",
    "wall_x": "wall plane x in metres, or none",
    "friction": "wall material: rubber | plastic | wet, or a static friction coefficient",
    "wind_x": "constant wind along x, m/s",
    "wind_y": "constant wind along y, m/s",
    "wind_z": "constant wind along z, m/s",
    "gust": "gust standard deviation, m/s",
    "gust_tau_s": "gust correlation time, s",
    "loss": "packet loss both ways (0..1)",
    "loss_up": "uplink (setpoint) loss (0..1)",
    "loss_down": "downlink (log/echo) loss (0..1)",
    "latency_ms": "one-way added latency, ms",
    "jitter_ms": "one-way added jitter, ms",
    "tof_dropout": "all rangers invalid (0/1)",
    "flow_dropout": "flow deck invalid (0/1)",
    "battery_sag_v": "extra battery sag, V",
    "motor": "degraded motor as INDEX:FRACTION, e.g. 2:0.7",
    "x": "start x, m",
    "y": "start y, m",
    "yaw": "start yaw, deg",
    "config": "path of a YAML or JSON file with these keys",
}


def _bool(key: str, value: Any) -> bool:
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in ("1", "true", "yes", "on"):
        return True
    if text in ("0", "false", "no", "off"):
        return False
    raise ValueError(f"sim config: {key} must be 0/1 or true/false, got {value!r}")


def _float(key: str, value: Any) -> float:
    try:
        result = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"sim config: {key} must be a number, got {value!r}") from None
    if not math.isfinite(result):
        raise ValueError(f"sim config: {key} must be finite, got {value!r}")
    return result


def _int(key: str, value: Any) -> int:
    try:
        return int(str(value), 0)
    except (TypeError, ValueError):
        raise ValueError(f"sim config: {key} must be an integer, got {value!r}") from None


def _probability(key: str, value: Any) -> float:
    p = _float(key, value)
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"sim config: {key} must be within 0..1, got {p:g}")
    return p


def _non_negative(key: str, value: Any) -> float:
    x = _float(key, value)
    if x < 0.0:
        raise ValueError(f"sim config: {key} must be >= 0, got {x:g}")
    return x


def load_file(path: str | Path) -> dict[str, Any]:
    """Read a flat mapping of config keys from YAML or JSON."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ValueError(f"sim config: cannot read {p}: {exc.strerror}") from None
    data = json.loads(text) if p.suffix == ".json" else yaml.safe_load(text)
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ValueError(f"sim config: {p} must hold a mapping of keys, not {type(data).__name__}")
    return dict(data)


def from_mapping(values: Mapping[str, Any], base: SimConfig | None = None) -> SimConfig:
    """Apply flat config keys on top of ``base`` (defaults if None)."""
    cfg = base or SimConfig()
    values = dict(values)
    if "config" in values:
        file_values = load_file(values.pop("config"))
        cfg = from_mapping(file_values, cfg)
    unknown = sorted(set(values) - set(KEYS))
    if unknown:
        raise ValueError(
            f"sim config: unknown key {unknown[0]!r}; known keys: {', '.join(sorted(KEYS))}"
        )
    profile = cfg.profile
    scene = cfg.scene
    wind = scene.wind
    faults = replace(cfg.faults)
    start = cfg.start
    seed, speed = cfg.seed, cfg.speed
    noise_scale = cfg.sensor_noise_scale
    scales: dict[str, float] = {}
    for key, value in values.items():
        if key == "profile":
            profile = get_profile(str(value))
            if "mass_kg" in values:
                profile = replace(profile, mass_kg=_float("mass_kg", values["mass_kg"]))
        elif key == "mass_kg":
            mass = _float(key, value)
            if not 0.005 <= mass <= 0.2:
                raise ValueError(f"sim config: mass_kg {mass} out of range 0.005..0.2")
            profile = replace(profile, mass_kg=mass)
        elif key in ("thrust_scale", "drag_scale"):
            lo, hi = (0.5, 1.5) if key == "thrust_scale" else (0.0, 10.0)
            scales[key] = _float(key, value)
            if not lo <= scales[key] <= hi:
                raise ValueError(f"sim config: {key} {scales[key]:g} out of range {lo:g}..{hi:g}")
        elif key == "noise_scale":
            noise_scale = _non_negative(key, value)
            if noise_scale > 10.0:
                raise ValueError(f"sim config: noise_scale {noise_scale:g} out of range 0..10")
        elif key == "seed":
            seed = _int(key, value)
        elif key == "speed":
            text = str(value).strip().lower()
            if text in ("lockstep", "max"):
                speed = LOCKSTEP
            else:
                speed = _float(key, value)
                if speed <= 0:
                    raise ValueError("sim config: speed must be > 0, or lockstep")
        elif key == "wall_x":
            text = str(value).strip().lower()
            scene = replace(scene, wall_x_m=None if text in ("none", "") else _float(key, value))
        elif key == "friction":
            scene = replace(scene, friction=friction_from(value))
        elif key in ("wind_x", "wind_y", "wind_z"):
            mean = list(wind.mean_mps)
            mean["xyz".index(key[-1])] = _float(key, value)
            wind = replace(wind, mean_mps=(mean[0], mean[1], mean[2]))
        elif key == "gust":
            wind = replace(wind, gust_std_mps=_non_negative(key, value))
        elif key == "gust_tau_s":
            wind = replace(wind, gust_tau_s=max(1e-3, _float(key, value)))
        elif key == "loss":
            faults.uplink_loss = faults.downlink_loss = _probability(key, value)
        elif key == "loss_up":
            faults.uplink_loss = _probability(key, value)
        elif key == "loss_down":
            faults.downlink_loss = _probability(key, value)
        elif key == "latency_ms":
            faults.latency_ms = _non_negative(key, value)
        elif key == "jitter_ms":
            faults.jitter_ms = _non_negative(key, value)
        elif key == "tof_dropout":
            faults.tof_dropout = _bool(key, value)
        elif key == "flow_dropout":
            faults.flow_dropout = _bool(key, value)
        elif key == "battery_sag_v":
            faults.battery_sag_v = _non_negative(key, value)
        elif key == "motor":
            text = str(value)
            index, _, fraction = text.partition(":")
            faults.motor_index = _int("motor index", index)
            faults.motor_fraction = _float("motor fraction", fraction or "0")
        elif key == "x":
            start = replace(start, x_m=_float(key, value))
        elif key == "y":
            start = replace(start, y_m=_float(key, value))
        elif key == "yaw":
            start = replace(start, yaw_rad=math.radians(_float(key, value)))
    try:
        faults.validate()
    except ValueError as exc:
        raise ValueError(f"sim config: {exc}") from None
    if scales:  # after the loop: a ``profile`` key anywhere in the query must not undo them
        profile = replace(profile, **scales)
    scene = replace(scene, wind=wind)
    return SimConfig(
        profile=profile, scene=scene, faults=faults, start=start, seed=seed, speed=speed,
        sensor_noise_scale=noise_scale,
    )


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
