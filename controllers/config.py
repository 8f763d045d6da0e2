"""Controller configuration: the mission YAML's ``controller:`` section as pydantic models.

Every number has a documented default (the gains and their reasons are in
docs/perch-physics.md, the control laws and ChNN), so an empty section flies.
:func:`load_config` merges a plain dict over those defaults and rejects unknown keys and bad
values with a :class:`ConfigError` (a ``ValueError``) whose message starts with the key path,
e.g. ``controller.channels.z.rho must be > 0, got -1.0``, because a typo in a gain must stop a
flight on the ground, not change it silently. The mission loader places the message in the
file by that path.

Layout of the section (all keys optional)::

    type: chnn | fl | pid          # informative; make_controller's kind wins (the CLI overrides)
    network: {order, cross_terms, modification, sigma, kappa, w_max, dead_zone, adapt}
    channels: {x: {...}, y: {...}, z: {...}}      # rho, p, d, e_scale, e_dot_scale, robust_k,
                                                  # robust_eps, and any network key
    limits: {max_tilt_deg, max_tilt_rate_dps, min_thrust_n, max_thrust_n}
    yaw: {kp, max_rate_dps}
    perch: {mu, channels: {theta: {...}, z: {...}, x: {...}}}
    pid: {pos_xy_kp, ..., anti_windup}
    attitude: {max_torque_rp_nm, max_torque_yaw_nm, yaw_torque_per_thrust_m,
               channels: {roll: {...}, pitch: {...}, yaw: {...}}}

The perch laws' own numbers (ramp time, friction-window margins, the pivot law's gains, the
firmware's rate-PID gains they model) are named constants of :mod:`controllers.perch`, each
with its reason: no mission needs to tune them.

Network keys precedence: built-in defaults < ``network:`` < a channel's built-in overrides
(only the angle channels have them: their f̂ is in rad/s², so their ``w_max`` differs) < the
channel's own keys.

The models are strict (a bool is not a number, 2.0 is not an integer, a number is not a
string) and finite. Pydantic checks them; :func:`_message` words the first complaint as
``<key path> must be ...`` / ``<key path> is not a known key (expected one of: ...)``, the
text ``groundstation check`` prints.
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import StrEnum
from typing import Any

from pydantic import Field

from controllers.config_base import ConfigError, Section, describe, keys, unknown, updated


class ControllerKind(StrEnum):
    """The control laws :func:`controllers.make_controller` builds."""

    CHNN = "chnn"
    """Adaptive feedback linearisation: FL + PD with a Chebyshev network per channel."""
    FL = "fl"
    """The same laws without the networks (the baseline the networks must beat)."""
    PID = "pid"
    """The firmware's position PID cascade, run on the host."""


KINDS: tuple[str, ...] = tuple(k.value for k in ControllerKind)


class Modification(StrEnum):
    """The robust term of a ChNN weight law (docs/perch-physics.md, ChNN)."""

    E_MOD = "e-mod"
    SIGMA = "sigma"
    NONE = "none"


class NetworkConfig(Section):
    """Structure and robust modifications of one ChNN (docs/perch-physics.md, ChNN)."""

    order: int = Field(3, ge=1, le=8, description="highest Chebyshev order per input: T0..T_order")
    cross_terms: bool = Field(
        False, description="add T_j(s1)·T_k(s2) (j, k ≥ 1): 7 → 16 terms at order 3"
    )
    modification: Modification = Field(
        Modification.E_MOD, strict=False, description="robust term: e-mod | sigma | none"
    )
    sigma: float = Field(0.02, ge=0.0, description="σ of the σ-modification Ŵ̇ = −D(βE + σŴ)")
    kappa: float = Field(0.1, ge=0.0, description="κ of the e-modification Ŵ̇ = −D(βE + κ|E|Ŵ)")
    w_max: float = Field(
        3.0, ge=0.0,
        description="projection radius ‖Ŵ‖ ≤ w_max (|f̂| ≤ √7·w_max, √3·w_max at e = ė = 0)",
    )
    dead_zone: float = Field(
        0.02, ge=0.0, description="no update while |E| < dead_zone (units of E); 0 disables"
    )
    adapt: bool = Field(True, description="run the weight law at all (False: fixed weights)")


class ChannelConfig(Section):
    """Gains of one feedback-linearised channel: poles −ρ and −P (K_p = ρP, K_d = ρ + P).

    ``d`` is the learning rate D of eq. (23); ``e_scale`` and ``e_dot_scale`` are the tanh
    squashing scales ē, ē̇ of the network inputs (m and m/s for positions, rad and rad/s for
    angles). ``robust_k``·tanh(E/``robust_eps``) is the optional robustifying term.
    """

    rho: float = Field(2.0, gt=0.0, description="ρ in E = ρe + ė, 1/s")
    p: float = Field(3.5, gt=0.0, description="P (the paper's P_dd), 1/s")
    d: float = Field(3.0, ge=0.0, description="learning rate D of Ŵ̇ = −DβE")
    e_scale: float = Field(0.5, gt=0.0, description="ē: s1 = tanh(e/ē)")
    e_dot_scale: float = Field(1.0, gt=0.0, description="ē̇: s2 = tanh(ė/ē̇)")
    robust_k: float = Field(
        0.0, ge=0.0, description="k_s of the robustifying term k_s·tanh(E/ε_s); 0 = off"
    )
    robust_eps: float = Field(0.05, gt=0.0, description="ε_s of the robustifying term")
    network: NetworkConfig = Field(default_factory=NetworkConfig)


class LimitsConfig(Section):
    """The output envelope shared by every controller, so comparisons are like for like."""

    max_tilt_deg: float = Field(
        25.0, gt=0.0, lt=90.0, description="tilt limit outside the perch, deg"
    )
    max_tilt_rate_dps: float = Field(
        400.0, ge=0.0, description="rate limit on commanded roll and pitch, deg/s; 0 disables"
    )
    min_thrust_n: float = Field(
        0.1, ge=0.0, description="lowest collective thrust commanded in flight, N"
    )
    max_thrust_n: float | None = Field(
        None, gt=0.0, description="highest collective thrust, N; None = the RPYT cap (0.44 N)"
    )


class YawConfig(Section):
    """Host-side yaw: RPYT yaw is a rate, so yaw is held by ψ̇_d = ψ̇_ref + kp·wrap(ψ_ref − ψ)."""

    kp: float = Field(2.0, ge=0.0, description="yaw angle gain, 1/s")
    max_rate_dps: float = Field(120.0, gt=0.0, description="yaw-rate limit, deg/s")


_TRANSLATIONAL_CHANNELS: dict[str, dict[str, Any]] = {
    "x": {"rho": 2.0, "p": 3.5, "d": 3.0, "e_scale": 0.5, "e_dot_scale": 1.0},
    "y": {"rho": 2.0, "p": 3.5, "d": 3.0, "e_scale": 0.5, "e_dot_scale": 1.0},
    "z": {"rho": 2.5, "p": 4.0, "d": 3.0, "e_scale": 0.3, "e_dot_scale": 0.8},
}
"""Free flight: x, y ρ = 2, P = 3.5 (K_p 7, K_d 5.5); z ρ = 2.5, P = 4 (stiffer: altitude has
priority); D = 3; input scales 0.5 m, 1 m/s (x, y) and 0.3 m, 0.8 m/s (z)."""

_ANGLE_NETWORK: dict[str, Any] = {"w_max": 60.0, "dead_zone": 0.05}
"""Angle channels learn rad/s² (contact moments are hundreds of rad/s²), hence a wider ball."""

_ANGLE_GAINS: dict[str, Any] = {"rho": 12.0, "p": 20.0, "d": 40.0, "e_scale": 0.5,
                                "e_dot_scale": 5.0}
"""An angle loop an order faster than the position loops (ρ ≈ 10–15, P ≈ 15–25), input
scales 0.5 rad and 5 rad/s."""

_PERCH_CHANNELS: dict[str, dict[str, Any]] = {
    "theta": {**_ANGLE_GAINS, **_ANGLE_NETWORK},
    "z": dict(_TRANSLATIONAL_CHANNELS["z"]),
    "x": dict(_TRANSLATIONAL_CHANNELS["x"]),
}
"""Perch channels θ_p, z_p, x_p of eqs (30)–(32)."""

_ATTITUDE_CHANNELS: dict[str, dict[str, Any]] = {
    "roll": {**_ANGLE_GAINS, **_ANGLE_NETWORK},
    "pitch": {**_ANGLE_GAINS, **_ANGLE_NETWORK},
    "yaw": {"rho": 6.0, "p": 10.0, "d": 20.0, "e_scale": 0.5, "e_dot_scale": 5.0,
            "w_max": 30.0, "dead_zone": 0.05},
}
"""Host-side attitude laws (27)–(29)."""


def _default_channels(defaults: Mapping[str, Mapping[str, Any]]) -> dict[str, ChannelConfig]:
    return _channels({}, "channels", defaults, NetworkConfig())


class PerchConfig(Section):
    """Perch phase (eqs 30–32; docs/perch-physics.md, the friction window and the pivot)."""

    mu: float = Field(
        0.5, ge=0.0, description="assumed wall friction μ_s for the thrust window"
    )
    pitch_rate_max_radps: float = Field(
        2.5, gt=0.0, le=8.0, json_schema_extra={"tune": [1.0, 5.0]},
        description="fastest pitch rate of the pitch-up about the bumper, rad/s",
    )
    pitch_accel_radps2: float = Field(
        20.0, gt=0.0, le=200.0, json_schema_extra={"tune": [5.0, 80.0], "log": True},
        description="how fast the pitch-up's rate reference may grow, rad/s²",
    )
    brake_fraction: float = Field(
        0.5, gt=0.0, le=1.0, json_schema_extra={"tune": [0.15, 0.9]},
        description="share of the vehicle's braking authority at θ_d that the pitch-up "
        "plans to use",
    )
    hold_gain_per_s: float = Field(
        4.0, gt=0.0, le=50.0, json_schema_extra={"tune": [1.5, 12.0], "log": True},
        description="pitch error to pitch-rate reference near θ_d, (rad/s)/rad",
    )
    rate_gain_per_s: float = Field(
        3.0, ge=0.0, le=100.0, json_schema_extra={"tune": [0.0, 15.0]},
        description="pitch-rate error to the thrust's angular acceleration, (rad/s²)/(rad/s), "
        "beside the firmware's rate loop",
    )
    rate_loop_share: float = Field(
        1.0, ge=0.0, le=1.0, json_schema_extra={"tune": [0.1, 1.0]},
        description="share of the firmware's pitch-rate PID gains that track the pitch-rate "
        "reference (the rest of the tracking is the thrust's)",
    )
    hold_integral_per_s2: float = Field(
        0.0, ge=0.0, le=500.0, json_schema_extra={"tune": [0.0, 60.0]},
        description="the hold's integral of the pitch error, (rad/s²)/(rad·s)",
    )
    press_share: float = Field(
        0.5, ge=0.0, le=0.9, json_schema_extra={"tune": [0.0, 0.8]},
        description="share of the couple's headroom spent pressing the tip on the wall "
        "(the thrust's extra moment that couple holds back)",
    )
    stick_margin: float = Field(
        0.05, ge=0.0, le=0.5, json_schema_extra={"tune": [0.0, 0.3]},
        description="fraction above the friction window's floor (assumed μ) that the braking "
        "of the pitch-up is planned with",
    )
    touch_offset_m: float = Field(  # read by groundstation/mission/executor/perch.py
        -0.013, ge=-0.05, le=0.05, json_schema_extra={"tune": [-0.03, 0.03]},
        description="the close-in touches the pivot's CoM rise to θ_d (com_rise_m) plus this "
        "below the perch height, m: negative for the tip's slide down the wall as the "
        "pitch-up starts (the impact's kick, a first swing that strikes the wall again), "
        "which the rigid pivot does not have",
    )
    channels: dict[str, ChannelConfig] = Field(
        default_factory=lambda: _default_channels(_PERCH_CHANNELS)
    )


class PidConfig(Section):
    """Firmware position_controller_pid.c gains (docs/perch-physics.md), run on the host."""

    pos_xy_kp: float = Field(2.0, ge=0.0, description="position x/y kp, (m/s)/m")
    pos_xy_ki: float = Field(0.0, ge=0.0, description="position x/y ki")
    pos_z_kp: float = Field(2.0, ge=0.0, description="position z kp, (m/s)/m")
    pos_z_ki: float = Field(0.5, ge=0.0, description="position z ki")
    vel_xy_kp: float = Field(25.0, ge=0.0, description="velocity x/y kp, deg/(m/s)")
    vel_xy_ki: float = Field(1.0, ge=0.0, description="velocity x/y ki")
    vel_xy_kd: float = Field(0.0, ge=0.0, description="velocity x/y kd")
    vel_z_kp: float = Field(
        25.0, ge=0.0, description="velocity z kp, (thrust_scale units)/(m/s)"
    )
    vel_z_ki: float = Field(15.0, ge=0.0, description="velocity z ki")
    vel_z_kd: float = Field(0.0, ge=0.0, description="velocity z kd")
    thrust_scale: float = Field(
        1000.0, gt=0.0, description="thrust command units per velocity-PID unit"
    )
    thrust_base_cmd: float | None = Field(
        None, gt=0.0,
        description="hover base; None = thrust_cmd(m·g) of the nominal model (firmware: 36000)",
    )
    vel_xy_max_mps: float = Field(
        1.0, gt=0.0, description="position-loop output limit x/y (before overhead)"
    )
    vel_z_max_mps: float = Field(
        1.0, gt=0.0, description="position-loop output limit z (at least 0.5)"
    )
    vel_max_overhead: float = Field(1.1, ge=1.0, description="firmware velMaxOverhead")
    tilt_overhead: float = Field(
        1.1, ge=1.0, description="firmware rpLimitOverhead on the velocity-PID output"
    )
    integration_limit: float = Field(
        5000.0, gt=0.0, description="firmware DEFAULT_PID_INTEGRATION_LIMIT"
    )
    velocity_feedforward: bool = Field(
        False, description="add the reference velocity to the position-loop output (firmware: no)"
    )
    anti_windup: bool = Field(True, description="hold the integrators while the output saturates")


class AttitudeConfig(Section):
    """Attitude laws (27)–(29) as torques, for an onboard-style alternative controller."""

    max_torque_rp_nm: float | None = Field(
        None, gt=0.0, description="roll/pitch torque limit, N·m; None = 2·F_max·arm/√2"
    )
    max_torque_yaw_nm: float | None = Field(
        None, gt=0.0,
        description="yaw torque limit, N·m; None = 2·F_max·yaw_torque_per_thrust_m",
    )
    yaw_torque_per_thrust_m: float = Field(
        0.0069929, gt=0.0,
        description="rotor drag torque per newton of thrust (firmware THRUST2TORQUE)",
    )
    channels: dict[str, ChannelConfig] = Field(
        default_factory=lambda: _default_channels(_ATTITUDE_CHANNELS)
    )


class ControllerConfig(Section):
    """The whole ``controller:`` section after validation."""

    type: ControllerKind | None = Field(
        None, strict=False, description="chnn | fl | pid (make_controller's kind wins)"
    )
    network: NetworkConfig = Field(default_factory=NetworkConfig)
    channels: dict[str, ChannelConfig] = Field(
        default_factory=lambda: _default_channels(_TRANSLATIONAL_CHANNELS)
    )
    limits: LimitsConfig = Field(default_factory=LimitsConfig)
    yaw: YawConfig = Field(default_factory=YawConfig)
    perch: PerchConfig = Field(default_factory=PerchConfig)
    pid: PidConfig = Field(default_factory=PidConfig)
    attitude: AttitudeConfig = Field(default_factory=AttitudeConfig)


# --------------------------------------------------------------------------------- loading


def _mapping(path: str, data: Any) -> Mapping[str, Any]:
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path} must be a mapping, got {describe(data)}")
    for key in data:
        if not isinstance(key, str):
            raise ConfigError(f"{path} has a non-string key {key!r}")
    return data


_NETWORK_KEYS = keys(NetworkConfig)
_GAIN_KEYS = keys(ChannelConfig)


def _channel(data: Mapping[str, Any], path: str, base: ChannelConfig) -> ChannelConfig:
    """One channel: gain keys go to the channel, network keys to its network."""
    for key in data:
        if key not in _GAIN_KEYS and key not in _NETWORK_KEYS:
            raise unknown(path, key, (*_GAIN_KEYS, *_NETWORK_KEYS))
    gains = {k: v for k, v in data.items() if k in _GAIN_KEYS}
    net = {k: v for k, v in data.items() if k in _NETWORK_KEYS}
    channel = updated(base, gains, path)
    return channel.model_copy(update={"network": updated(channel.network, net, path)})


def _channels(
    data: Any,
    path: str,
    defaults: Mapping[str, Mapping[str, Any]],
    network: NetworkConfig,
) -> dict[str, ChannelConfig]:
    """The named channels: built-in gains over ``network``, then the user's keys."""
    user = _mapping(path, data)
    for name in user:
        if name not in defaults:
            raise ConfigError(
                f"{path}.{name} is not a known channel (expected one of: {', '.join(defaults)})"
            )
    out: dict[str, ChannelConfig] = {}
    for name, default in defaults.items():
        base = _channel(default, f"{path}.{name}", ChannelConfig(network=network))
        out[name] = _channel(_mapping(f"{path}.{name}", user.get(name)), f"{path}.{name}", base)
    return out


_SECTIONS = tuple(ControllerConfig.model_fields)


def load_config(
    data: Mapping[str, Any] | None = None, path: str = "controller"
) -> ControllerConfig:
    """Validate a ``controller:`` mapping and merge it over the defaults.

    Raises :class:`ConfigError` (a ``ValueError``) naming the offending key path (``path`` is
    its root). Sections are checked in the order of the layout above and keys within one in
    the order written, so the first problem found is the one reported.
    """
    top = _mapping(path, data)
    for key in top:
        if key not in _SECTIONS:
            raise unknown(path, key, _SECTIONS)
    kind = updated(ControllerConfig(), {"type": top["type"]} if "type" in top else {}, path)
    network = updated(NetworkConfig(), _mapping(f"{path}.network", top.get("network")),
                       f"{path}.network")
    channels = _channels(top.get("channels"), f"{path}.channels", _TRANSLATIONAL_CHANNELS,
                         network)

    perch_data = dict(_mapping(f"{path}.perch", top.get("perch")))
    perch_channels = _channels(perch_data.pop("channels", None), f"{path}.perch.channels",
                               _PERCH_CHANNELS, network)
    perch = updated(PerchConfig(channels=perch_channels), perch_data, f"{path}.perch")

    att_data = dict(_mapping(f"{path}.attitude", top.get("attitude")))
    att_channels = _channels(att_data.pop("channels", None), f"{path}.attitude.channels",
                             _ATTITUDE_CHANNELS, network)
    attitude = updated(AttitudeConfig(channels=att_channels), att_data, f"{path}.attitude")

    limits = updated(LimitsConfig(), _mapping(f"{path}.limits", top.get("limits")),
                      f"{path}.limits")
    yaw = updated(YawConfig(), _mapping(f"{path}.yaw", top.get("yaw")), f"{path}.yaw")
    pid = updated(PidConfig(), _mapping(f"{path}.pid", top.get("pid")), f"{path}.pid")
    return ControllerConfig(
        type=kind.type,
        network=network,
        channels=channels,
        limits=limits,
        yaw=yaw,
        perch=perch,
        pid=pid,
        attitude=attitude,
    )


def as_config(config: ControllerConfig | Mapping[str, Any] | None) -> ControllerConfig:
    """Accept either an already validated config or a plain mapping."""
    if isinstance(config, ControllerConfig):
        return config
    return load_config(config)


__all__ = [
    "KINDS",
    "AttitudeConfig",
    "ChannelConfig",
    "ConfigError",
    "ControllerConfig",
    "ControllerKind",
    "LimitsConfig",
    "Modification",
    "NetworkConfig",
    "PerchConfig",
    "PidConfig",
    "YawConfig",
    "as_config",
    "load_config",
]
