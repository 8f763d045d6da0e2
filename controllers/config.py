"""Controller configuration: the mission YAML's ``controller:`` section as dataclasses.

Every number has a documented default taken from the physics doc (§4.2, §5.2–§5.4, §2.4), so an
empty section flies. :func:`load_config` merges a plain dict over those defaults and rejects
unknown keys and bad values with a ``ValueError`` naming the key path, e.g.
``controller.channels.z.rho must be > 0``, because a typo in a gain must stop a flight on the
ground, not change it silently.

Layout of the section (all keys optional)::

    type: chnn | fl | pid          # informative; make_controller's kind wins (the CLI overrides)
    network: {order, cross_terms, modification, sigma, kappa, w_max, dead_zone, adapt}
    channels: {x: {...}, y: {...}, z: {...}}      # rho, p, d, e_scale, e_dot_scale, robust_k,
                                                  # robust_eps, and any network key
    limits: {max_tilt_deg, max_tilt_rate_dps, min_thrust_n, max_thrust_n}
    yaw: {kp, max_rate_dps}
    perch: {ramp_s, ramp_shape, mu, max_tilt_deg, contact_standoff_m, use_front_range,
            friction_window, window_margin, min_cos_tilt, share_from_rad, share_full_rad,
            adapt_unactuated, pitch_up_full_thrust, pitch_up_lead_rad, rate_k_early,
            rate_theta_early_rad, rate_k, rate_torque_max, rate_torque_margin,
            fw_pitch_rate_kp, fw_pitch_rate_ki, fw_pitch_rate_ilimit, rate_error_max_dps,
            contact_roll_unwind, fw_roll_rate_kp, fw_roll_rate_ki, fw_roll_rate_ilimit,
            hold_law, hold_torque_kp, hold_torque_kd, hold_k, hold_rate_max_dps,
            hold_thrust, leave_thrust_k,
            channels: {theta: {...}, z: {...}, x: {...}}}
    pid: {pos_xy_kp, ..., anti_windup}
    attitude: {max_torque_rp_nm, max_torque_yaw_nm, yaw_torque_per_thrust_m,
               channels: {roll: {...}, pitch: {...}, yaw: {...}}}

Network keys precedence: built-in defaults < ``network:`` < a channel's built-in overrides
(only the angle channels have them: their f̂ is in rad/s², so their ``w_max`` differs) < the
channel's own keys.
"""

from __future__ import annotations

import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

KINDS = ("chnn", "fl", "pid")


def _f(default: Any, doc: str, **rules: Any) -> Any:
    """A dataclass field with its documentation and validation rules in the metadata."""
    return field(default=default, metadata={"doc": doc, **rules})


@dataclass(frozen=True, slots=True)
class NetworkConfig:
    """Structure and robust modifications of one ChNN (physics doc §5.2, §5.4)."""

    order: int = _f(3, "highest Chebyshev order per input: T0..T_order", ge=1, le=8)
    cross_terms: bool = _f(False, "add T_j(s1)·T_k(s2) (j, k ≥ 1): 7 → 16 terms at order 3")
    modification: str = _f(
        "e-mod", "robust term: e-mod | sigma | none", choices=("e-mod", "sigma", "none")
    )
    sigma: float = _f(0.02, "σ of the σ-modification Ŵ̇ = −D(βE + σŴ)", ge=0.0)
    kappa: float = _f(0.1, "κ of the e-modification Ŵ̇ = −D(βE + κ|E|Ŵ)", ge=0.0)
    w_max: float = _f(
        3.0, "projection radius ‖Ŵ‖ ≤ w_max (|f̂| ≤ √7·w_max, √3·w_max at e = ė = 0)", ge=0.0
    )
    dead_zone: float = _f(0.02, "no update while |E| < dead_zone (units of E); 0 disables", ge=0.0)
    adapt: bool = _f(True, "run the weight law at all (False: fixed weights)")


@dataclass(frozen=True, slots=True)
class ChannelConfig:
    """Gains of one feedback-linearised channel: poles −ρ and −P (K_p = ρP, K_d = ρ + P).

    ``d`` is the learning rate D of eq. (23); ``e_scale`` and ``e_dot_scale`` are the tanh
    squashing scales ē, ē̇ of the network inputs (m and m/s for positions, rad and rad/s for
    angles). ``robust_k``·tanh(E/``robust_eps``) is the optional robustifying term of §5.4.
    """

    rho: float = _f(2.0, "ρ in E = ρe + ė, 1/s", gt=0.0)
    p: float = _f(3.5, "P (the paper's P_dd), 1/s", gt=0.0)
    d: float = _f(3.0, "learning rate D of Ŵ̇ = −DβE", ge=0.0)
    e_scale: float = _f(0.5, "ē: s1 = tanh(e/ē)", gt=0.0)
    e_dot_scale: float = _f(1.0, "ē̇: s2 = tanh(ė/ē̇)", gt=0.0)
    robust_k: float = _f(0.0, "k_s of the robustifying term k_s·tanh(E/ε_s); 0 = off", ge=0.0)
    robust_eps: float = _f(0.05, "ε_s of the robustifying term", gt=0.0)
    network: NetworkConfig = field(default_factory=NetworkConfig)


@dataclass(frozen=True, slots=True)
class LimitsConfig:
    """The output envelope shared by every controller, so comparisons are like for like."""

    max_tilt_deg: float = _f(25.0, "tilt limit outside the perch, deg", gt=0.0, lt=90.0)
    max_tilt_rate_dps: float = _f(
        400.0, "rate limit on commanded roll and pitch, deg/s; 0 disables", ge=0.0
    )
    min_thrust_n: float = _f(0.1, "lowest collective thrust commanded in flight, N", ge=0.0)
    max_thrust_n: float | None = _f(
        None, "highest collective thrust, N; None = the RPYT cap (0.44 N)", gt=0.0
    )


@dataclass(frozen=True, slots=True)
class YawConfig:
    """Host-side yaw: RPYT yaw is a rate, so yaw is held by ψ̇_d = ψ̇_ref + kp·wrap(ψ_ref − ψ)."""

    kp: float = _f(2.0, "yaw angle gain, 1/s", ge=0.0)
    max_rate_dps: float = _f(120.0, "yaw-rate limit, deg/s", gt=0.0)


def _translational_defaults() -> dict[str, ChannelConfig]:
    """Physics doc §5.3: x, y ρ = 2, P = 3.5 (K_p 7, K_d 5.5); z ρ = 2.5, P = 4; D = 3; §5.2
    scales 0.5 m, 1 m/s (x, y) and 0.3 m, 0.8 m/s (z)."""
    return {
        "x": ChannelConfig(rho=2.0, p=3.5, d=3.0, e_scale=0.5, e_dot_scale=1.0),
        "y": ChannelConfig(rho=2.0, p=3.5, d=3.0, e_scale=0.5, e_dot_scale=1.0),
        "z": ChannelConfig(rho=2.5, p=4.0, d=3.0, e_scale=0.3, e_dot_scale=0.8),
    }


_ANGLE_NETWORK = {"w_max": 60.0, "dead_zone": 0.05}
"""Angle channels learn rad/s² (contact moments are hundreds of rad/s²), hence a wider ball."""


def _perch_defaults() -> dict[str, dict[str, Any]]:
    return {
        "theta": {"rho": 12.0, "p": 20.0, "d": 40.0, "e_scale": 0.5, "e_dot_scale": 5.0,
                  **_ANGLE_NETWORK},
        "z": {"rho": 2.5, "p": 4.0, "d": 3.0, "e_scale": 0.3, "e_dot_scale": 0.8},
        "x": {"rho": 2.0, "p": 3.5, "d": 3.0, "e_scale": 0.5, "e_dot_scale": 1.0},
    }


def _attitude_defaults() -> dict[str, dict[str, Any]]:
    """§5.3 host-side attitude loop: ρ ≈ 10–15, P ≈ 15–25; §5.2 scales 0.5 rad, 5 rad/s."""
    return {
        "roll": {"rho": 12.0, "p": 20.0, "d": 40.0, "e_scale": 0.5, "e_dot_scale": 5.0,
                 **_ANGLE_NETWORK},
        "pitch": {"rho": 12.0, "p": 20.0, "d": 40.0, "e_scale": 0.5, "e_dot_scale": 5.0,
                  **_ANGLE_NETWORK},
        "yaw": {"rho": 6.0, "p": 10.0, "d": 20.0, "e_scale": 0.5, "e_dot_scale": 5.0,
                "w_max": 30.0, "dead_zone": 0.05},
    }


@dataclass(frozen=True, slots=True)
class PerchConfig:
    """Perch phase (eqs 30–32, physics doc §4.2, §4.4, §5.4)."""

    ramp_s: float = _f(0.4, "pitch-up ramp duration to θ_d, s (doc §4.4: 0.3–0.5)", gt=0.0)
    ramp_shape: str = _f("minjerk", "minjerk | cosine", choices=("minjerk", "cosine"))
    mu: float = _f(0.5, "assumed wall friction μ_s for the thrust window", ge=0.0)
    max_tilt_deg: float = _f(
        58.0, "pitch limit in the perch, deg (firmware tumble check at 60°)", gt=0.0, lt=90.0
    )
    contact_standoff_m: float = _f(
        0.06,
        "CoM-to-wall distance in contact at θ = 1 rad: the front rotor-disc tips' reach "
        "0.0559·cos θ + 0.035·sin θ, m",
        ge=0.0,
    )
    use_front_range: bool = _f(True, "place the x target from the front ranger when valid")
    friction_window: str = _f(
        "contact",
        "where [T_min, T_max] of §4.2 applies: contact | always | never",
        choices=("contact", "always", "never"),
    )
    window_margin: float = _f(
        0.05, "fraction kept inside the friction window at both ends", ge=0.0, lt=0.5
    )
    min_cos_tilt: float = _f(
        0.3, "floor of cos φ·cos θ in U1 = m(u_z + g)/(cos φ cos θ)", gt=0.0, le=1.0
    )
    share_from_rad: float = _f(
        0.6,
        "in contact, friction starts to share the weight above this pitch, rad (below it "
        "the bumper's moment is nose-up and the thrust carries the weight alone)",
        ge=0.0,
    )
    share_full_rad: float = _f(
        0.9, "in contact, friction shares the weight fully (T_min law) above this pitch, rad",
        gt=0.0,
    )
    adapt_unactuated: bool = _f(
        False,
        "adapt the θ and x channels although RPYT cannot apply their output (winds up)",
    )
    pitch_up_full_thrust: bool = _f(
        True,
        "out of contact, while the pitch lags the target by more than pitch_up_lead_rad "
        "(a free-air pitch-up toward the wall), command the thrust cap instead of the z law",
    )
    pitch_up_lead_rad: float = _f(
        0.15, "lag of the pitch behind the perch target that counts as pitching up, rad",
        gt=0.0,
    )
    # -- the in-contact pitch-up and hold in the firmware's rate mode (Reference.stage
    #    contact-pitch / contact-hold): touch level, pivot about the bumper tip, hold
    rate_k_early: float = _f(
        0.95,
        "contact-pitch: thrust = k·W/cos θ with this k while θ < rate_theta_early_rad (W the "
        "weight the free flight carried): below the weight the tip slips down 1-4 cm, and "
        "the kinetic friction's nose-up moment lets the pivot start (0.97 stalls)",
        gt=0.0, le=1.5,
    )
    rate_theta_early_rad: float = _f(
        0.1, "contact-pitch: pitch below which rate_k_early applies, rad", ge=0.0
    )
    rate_k: float = _f(
        1.2, "contact-pitch: thrust factor k above rate_theta_early_rad (in effect the cap)",
        gt=0.0, le=3.0,
    )
    rate_torque_max: float = _f(
        20000.0,
        "contact-pitch: target output of the firmware's pitch-rate PID (its int16 torque "
        "units), also kept ≤ 2·(65535 − thrust) − rate_torque_margin so that the mixer "
        "never lowers the collective", gt=0.0, le=32767.0,
    )
    rate_torque_margin: float = _f(
        1000.0, "contact-pitch: margin below the mixer's headroom, torque units", ge=0.0
    )
    fw_pitch_rate_kp: float = _f(
        250.0, "the firmware's pitch rate PID kp (pid_attitude.c default PID_PITCH_RATE_KP)",
        gt=0.0,
    )
    fw_pitch_rate_ki: float = _f(
        500.0, "the firmware's pitch rate PID ki (default PID_PITCH_RATE_KI)", ge=0.0
    )
    fw_pitch_rate_ilimit: float = _f(
        33.3, "the firmware's pitch rate integral limit (default PID_PITCH_RATE_INTEGRATION_LIMIT)",
        ge=0.0,
    )
    rate_error_max_dps: float = _f(
        200.0, "contact-pitch: largest commanded rate error (rate − gyro), deg/s", gt=0.0
    )
    contact_roll_unwind: bool = _f(
        True,
        "rate-mode stages: the roll-rate command cancels what free flight left in the "
        "firmware's roll-rate integral (logged at entry; it decays with kp/ki, 0.5 s), a roll "
        "couple on the wall that takes the pitch-up's motor headroom; the loop keeps its own "
        "hold of the roll (False: roll rate 0, the integral kept)",
    )
    contact_roll_hold_per_s: float = _f(
        2.0,
        "rate-mode stages: the roll-rate command also turns the roll back toward its value "
        "at the stages' entry at this rate, beyond contact_roll_band_rad (deg/s per deg; 0: "
        "off). On the wall at 1 rad the body z axis is mostly the wall normal; a tip that "
        "slips lets the airframe turn about the other one, which reads as roll and yaw "
        "together, and nothing else holds it",
        ge=0.0,
    )
    contact_roll_band_rad: float = _f(
        0.05,
        "rate-mode stages: the roll hold acts only this far from the entry's roll (rad): a "
        "roll the wall holds still is left alone, since a rate asked against it would wind "
        "the firmware's roll-rate integral up to its limit, a couple that takes the hold's "
        "motor headroom",
        ge=0.0,
    )
    contact_roll_rate_max_dps: float = _f(
        30.0, "rate-mode stages: bound of the roll hold's rate command, deg/s", gt=0.0
    )
    fw_roll_rate_kp: float = _f(
        250.0, "the firmware's roll rate PID kp (default PID_ROLL_RATE_KP)", gt=0.0
    )
    fw_roll_rate_ki: float = _f(
        500.0, "the firmware's roll rate PID ki (default PID_ROLL_RATE_KI)", ge=0.0
    )
    fw_roll_rate_ilimit: float = _f(
        33.3, "the firmware's roll rate integral limit (default PID_ROLL_RATE_INTEGRATION_LIMIT)",
        ge=0.0,
    )
    hold_law: str = _f(
        "rate",
        "contact-hold law: rate (pitch rate = hold_k·error, the proven one) | torque (PD torque "
        "target; experimental: overshot to 1.27 rad and broke loose on seed 0)",
        choices=("torque", "rate"),
    )
    hold_torque_kp: float = _f(
        2000.0, "contact-hold torque law: firmware torque units per degree of pitch error",
        ge=0.0,
    )
    hold_torque_kd: float = _f(
        250.0, "contact-hold torque law: torque units per deg/s of pitch rate", ge=0.0
    )
    hold_k: float = _f(
        6.0, "contact-hold: pitch rate = hold_k·(θ_d − θ), 1/s", gt=0.0
    )
    hold_rate_max_dps: float = _f(60.0, "contact-hold: pitch-rate limit, deg/s", gt=0.0)
    hold_thrust: int = _f(
        59000,
        "contact-hold: collective command (16-bit); friction carries the rest of the weight "
        "and rate mode has nothing to wind up against the stuck airframe (below the 60000 "
        "cap: physics doc §4.4 wants the perch below it)", ge=1000, le=60000,
    )
    contact_law: str = _f(
        "moment",
        "the in-contact pitch-up and hold: moment (one pivot law for both stages: the thrust "
        "and the rate loop's torque make the moment about the bumper tip that a PD on θ asks "
        "for) | stages (the older torque-target pitch-up, then hold_law)",
        choices=("moment", "stages"),
    )
    tip_x_m: float = _f(
        0.0559, "moment law: the wall-touching bumper tips' body x (ahead of the CoM), m", gt=0.0
    )
    tip_z_m: float = _f(
        0.035, "moment law: the bumper tips' body z (above the CoM), m", ge=0.0
    )
    contact_wn: float = _f(
        6.0, "moment law: natural frequency of the pivot's PD on θ, rad/s", gt=0.0
    )
    contact_zeta: float = _f(0.9, "moment law: damping ratio of the pivot's PD", gt=0.0)
    contact_ki: float = _f(
        100.0, "moment law: integral gain on the hold's pitch error, rad/s² per rad·s "
        "(the PD alone leaves a steady error from the model's W, a, h)", ge=0.0,
    )
    contact_ki_max: float = _f(
        15.0, "moment law: bound of the integral's angular acceleration, rad/s²", ge=0.0
    )
    contact_ki_band_rad: float = _f(
        0.15, "moment law: the integral runs only this close to θ_d (not in the swing up)",
        gt=0.0,
    )
    contact_mu: float = _f(
        0.6,
        "moment law: assumed sliding friction for the thrust floor W/(cos θ + μ sin θ) that "
        "keeps the tip from sliding down while the thrust brakes an overshoot",
        ge=0.0,
    )
    contact_brake_radps2: float = _f(
        8.0,
        "moment law: past contact_brake_from_rad the pitch rate toward θ_d is kept under the "
        "braking curve √(2·a·(θ_d − θ)) of this deceleration (rad/s²; 0: off): a rate above "
        "it adds up to this deceleration, and the PD's damping on the excess, to what the PD "
        "asks. The PD alone brakes too late: the motors' spin-down lag eats part of it, and "
        "past ≈ 1.15 rad the tip's stick floor leaves no thrust to brake with (over the top)",
        ge=0.0,
    )
    contact_brake_dead_radps: float = _f(
        0.1, "moment law: the braking curve acts on rates this far above it (rad/s), and "
        "reaches its full deceleration over as much again", ge=0.0,
    )
    contact_brake_lead_s: float = _f(
        0.06, "moment law: the braking curve is taken this far ahead of the measured pitch "
        "(θ + q·lead), s: the estimate and the motors lag a fast swing", ge=0.0,
    )
    contact_brake_from_rad: float = _f(
        0.6, "moment law: the braking curve applies above this pitch, rad (past the weight's "
        "peak lever at 0.56 rad, where the swing needs all its energy)", ge=0.0,
    )
    contact_tilt_tau_s: float = _f(
        0.3,
        "moment law, hold: time constant (s) of the pitch correction taken from the "
        "accelerometer while still on the wall (cos tilt = acc.z there); 0: the estimate's "
        "pitch alone. On the fake the onboard estimate read 0.03-0.04 rad low after the swing "
        "up, and 1 rad by it was 1.05 rad true: past the firmware's 60° tumble rule, which "
        "cut the motors on the wall",
        ge=0.0,
    )
    contact_tilt_still_radps: float = _f(
        0.15, "moment law, hold: the accelerometer's tilt is taken only below this pitch "
        "rate, rad/s (a pivoting airframe's accelerometer sees more than gravity)", gt=0.0,
    )
    contact_floor_from_rad: float = _f(
        0.5, "moment law: the thrust floor applies above this pitch, rad (below it the "
        "pitch-up wants the cap anyway, and a slip there costs height, not the perch)", ge=0.0
    )
    contact_yaw_follow_per_s: float = _f(
        5.0,
        "rate-mode stages (on the wall): the yaw-rate command moves the firmware's yaw "
        "setpoint onto the measured yaw at this rate (1/s; 0: hold the yaw at entry). The "
        "wall's friction holds the yaw; a yaw loop fighting it winds up its integrator until "
        "the diagonal motors saturate and the pitch hold is lost",
        ge=0.0,
    )
    settle_thrust_k: float = _f(
        1.08,
        "wall-settle (level beside the wall after pitching back): thrust = k·W open loop; "
        "above 1 it arrests the ≈ 0.3 m/s sink that pivoting back about the tip leaves",
        gt=0.0, le=1.5,
    )
    pump_below_rad: float = _f(
        0.75,
        "moment law: below this pitch, while the pitch falls back (rate < -pump_rate_radps), "
        "the thrust drops to pump_thrust_k × the weight (at least the tip's stick floor): "
        "the next swing up at the cap then has a·ΔT·Δθ more energy (a swing pumped) to "
        "carry it over the weight's peak lever at 0.56 rad, which the cap alone only just "
        "balances", ge=0.0,
    )
    pump_rate_radps: float = _f(0.1, "moment law: fall-back rate that starts pumping", ge=0.0)
    pump_thrust_k: float = _f(
        1.0, "moment law: pumping thrust, this fraction of the weight (0.85 lost 2-8 cm of "
        "height per pumped swing and perched low on 1 seed in 6; 1.0 on the fake: missions "
        "ok 32/80 instead of 27/80, the slips fewer)", gt=0.0
    )
    leave_thrust_k: float = _f(
        1.0,
        "wall-leave (angle mode, pitching back on the wall): thrust = k·W/cos θ, open loop "
        "in z (the height estimate is off by decimetres in wall contact)", gt=0.0, le=1.5,
    )
    channels: dict[str, ChannelConfig] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class PidConfig:
    """Firmware position_controller_pid.c gains (physics doc §2.4), run on the host."""

    pos_xy_kp: float = _f(2.0, "position x/y kp, (m/s)/m", ge=0.0)
    pos_xy_ki: float = _f(0.0, "position x/y ki", ge=0.0)
    pos_z_kp: float = _f(2.0, "position z kp, (m/s)/m", ge=0.0)
    pos_z_ki: float = _f(0.5, "position z ki", ge=0.0)
    vel_xy_kp: float = _f(25.0, "velocity x/y kp, deg/(m/s)", ge=0.0)
    vel_xy_ki: float = _f(1.0, "velocity x/y ki", ge=0.0)
    vel_xy_kd: float = _f(0.0, "velocity x/y kd", ge=0.0)
    vel_z_kp: float = _f(25.0, "velocity z kp, (thrust_scale units)/(m/s)", ge=0.0)
    vel_z_ki: float = _f(15.0, "velocity z ki", ge=0.0)
    vel_z_kd: float = _f(0.0, "velocity z kd", ge=0.0)
    thrust_scale: float = _f(1000.0, "thrust command units per velocity-PID unit", gt=0.0)
    thrust_base_cmd: float | None = _f(
        None, "hover base; None = thrust_cmd(m·g) of the nominal model (firmware: 36000)", gt=0.0
    )
    vel_xy_max_mps: float = _f(1.0, "position-loop output limit x/y (before overhead)", gt=0.0)
    vel_z_max_mps: float = _f(1.0, "position-loop output limit z (at least 0.5)", gt=0.0)
    vel_max_overhead: float = _f(1.1, "firmware velMaxOverhead", ge=1.0)
    tilt_overhead: float = _f(1.1, "firmware rpLimitOverhead on the velocity-PID output", ge=1.0)
    integration_limit: float = _f(5000.0, "firmware DEFAULT_PID_INTEGRATION_LIMIT", gt=0.0)
    velocity_feedforward: bool = _f(
        False, "add the reference velocity to the position-loop output (firmware: no)"
    )
    anti_windup: bool = _f(True, "hold the integrators while the output saturates")


@dataclass(frozen=True, slots=True)
class AttitudeConfig:
    """Attitude laws (27)–(29) as torques, for an onboard-style alternative controller."""

    max_torque_rp_nm: float | None = _f(
        None, "roll/pitch torque limit, N·m; None = 2·F_max·arm/√2", gt=0.0
    )
    max_torque_yaw_nm: float | None = _f(
        None, "yaw torque limit, N·m; None = 2·F_max·yaw_torque_per_thrust_m", gt=0.0
    )
    yaw_torque_per_thrust_m: float = _f(
        0.0069929, "rotor drag torque per newton of thrust (firmware THRUST2TORQUE)", gt=0.0
    )
    channels: dict[str, ChannelConfig] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class ControllerConfig:
    """The whole ``controller:`` section after validation."""

    type: str | None = _f(None, "chnn | fl | pid (make_controller's kind wins)", choices=KINDS)
    network: NetworkConfig = field(default_factory=NetworkConfig)
    channels: dict[str, ChannelConfig] = field(default_factory=_translational_defaults)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    yaw: YawConfig = field(default_factory=YawConfig)
    perch: PerchConfig = field(default_factory=lambda: _default_perch())
    pid: PidConfig = field(default_factory=PidConfig)
    attitude: AttitudeConfig = field(default_factory=lambda: _default_attitude())


# --------------------------------------------------------------------------------- loading


def _describe(value: Any) -> str:
    return repr(value) if not isinstance(value, str) else f"'{value}'"


def _coerce(path: str, hint: Any, value: Any) -> Any:
    """Check one scalar against its annotation; return it in its canonical type."""
    args = typing.get_args(hint)
    if type(None) in args:
        if value is None:
            return None
        hint = next(a for a in args if a is not type(None))
    if hint is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{path} must be true or false, got {_describe(value)}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{path} must be an integer, got {_describe(value)}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{path} must be a number, got {_describe(value)}")
        if not math.isfinite(value):
            raise ValueError(f"{path} must be finite, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ValueError(f"{path} must be a string, got {_describe(value)}")
        return value
    raise TypeError(f"{path}: unsupported annotation {hint!r}")  # a bug here, not in the YAML


def _check_rules(path: str, meta: Mapping[str, Any], value: Any) -> None:
    if value is None:
        return
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise ValueError(f"{path} must be one of {', '.join(choices)}, got {_describe(value)}")
    for rule, op, text in (
        ("gt", lambda a, b: a > b, ">"),
        ("ge", lambda a, b: a >= b, ">="),
        ("lt", lambda a, b: a < b, "<"),
        ("le", lambda a, b: a <= b, "<="),
    ):
        bound = meta.get(rule)
        if bound is not None and not op(value, bound):
            raise ValueError(f"{path} must be {text} {bound:g}, got {value!r}")


def _mapping(path: str, data: Any) -> Mapping[str, Any]:
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ValueError(f"{path} must be a mapping, got {_describe(data)}")
    for key in data:
        if not isinstance(key, str):
            raise ValueError(f"{path} has a non-string key {key!r}")
    return data


def _unknown(path: str, key: str, allowed: typing.Iterable[str]) -> ValueError:
    return ValueError(f"{path}.{key} is not a known key (expected one of: {', '.join(allowed)})")


def _scalars(cls: type, base: Any, data: Mapping[str, Any], path: str) -> Any:
    """``base`` with the scalar fields named in ``data`` replaced after validation."""
    hints = typing.get_type_hints(cls)
    by_name = {f.name: f for f in fields(cls)}
    changes: dict[str, Any] = {}
    for key, value in data.items():
        f = by_name.get(key)
        if f is None or "doc" not in f.metadata:
            raise _unknown(path, key, [n for n, g in by_name.items() if "doc" in g.metadata])
        coerced = _coerce(f"{path}.{key}", hints[key], value)
        _check_rules(f"{path}.{key}", f.metadata, coerced)
        changes[key] = coerced
    return replace(base, **changes)


_NETWORK_KEYS = tuple(f.name for f in fields(NetworkConfig))
_GAIN_KEYS = tuple(f.name for f in fields(ChannelConfig) if f.name != "network")


def _network(data: Mapping[str, Any], path: str, base: NetworkConfig) -> NetworkConfig:
    return _scalars(NetworkConfig, base, data, path)


def _channel(
    data: Mapping[str, Any], path: str, base: ChannelConfig, network_path: str | None = None
) -> ChannelConfig:
    """One channel: gain keys go to the channel, network keys to its network."""
    gains = {k: v for k, v in data.items() if k in _GAIN_KEYS}
    net = {k: v for k, v in data.items() if k in _NETWORK_KEYS}
    for key in data:
        if key not in gains and key not in net:
            raise _unknown(path, key, (*_GAIN_KEYS, *_NETWORK_KEYS))
    channel = _scalars(ChannelConfig, base, gains, path)
    return replace(channel, network=_network(net, network_path or path, channel.network))


def _channels(
    data: Any,
    path: str,
    defaults: Mapping[str, Mapping[str, Any] | ChannelConfig],
    network: NetworkConfig,
) -> dict[str, ChannelConfig]:
    user = _mapping(path, data)
    for name in user:
        if name not in defaults:
            raise ValueError(
                f"{path}.{name} is not a known channel (expected one of: {', '.join(defaults)})"
            )
    out: dict[str, ChannelConfig] = {}
    for name, default in defaults.items():
        if isinstance(default, ChannelConfig):
            base = replace(default, network=network)
        else:
            base = _channel(default, f"{path}.{name}", ChannelConfig(network=network))
        out[name] = _channel(_mapping(f"{path}.{name}", user.get(name)), f"{path}.{name}", base)
    return out


def _default_perch() -> PerchConfig:
    return PerchConfig(channels=_channels({}, "perch.channels", _perch_defaults(), NetworkConfig()))


def _default_attitude() -> AttitudeConfig:
    return AttitudeConfig(
        channels=_channels({}, "attitude.channels", _attitude_defaults(), NetworkConfig())
    )


_SECTIONS = ("type", "network", "channels", "limits", "yaw", "perch", "pid", "attitude")


def load_config(
    data: Mapping[str, Any] | None = None, path: str = "controller"
) -> ControllerConfig:
    """Validate a ``controller:`` mapping and merge it over the defaults.

    Raises ``ValueError`` naming the offending key path (``path`` is its root).
    """
    top = _mapping(path, data)
    for key in top:
        if key not in _SECTIONS:
            raise _unknown(path, key, _SECTIONS)
    base = ControllerConfig()
    kind = _scalars(ControllerConfig, base, {"type": top["type"]} if "type" in top else {}, path)
    network = _network(_mapping(f"{path}.network", top.get("network")), f"{path}.network",
                       NetworkConfig())
    channels = _channels(top.get("channels"), f"{path}.channels", _translational_defaults(),
                         network)

    perch_data = dict(_mapping(f"{path}.perch", top.get("perch")))
    perch_channels = _channels(perch_data.pop("channels", None), f"{path}.perch.channels",
                               _perch_defaults(), network)
    perch = _scalars(PerchConfig, PerchConfig(channels=perch_channels), perch_data,
                     f"{path}.perch")

    att_data = dict(_mapping(f"{path}.attitude", top.get("attitude")))
    att_channels = _channels(att_data.pop("channels", None), f"{path}.attitude.channels",
                             _attitude_defaults(), network)
    attitude = _scalars(AttitudeConfig, AttitudeConfig(channels=att_channels), att_data,
                        f"{path}.attitude")

    limits = _scalars(LimitsConfig, LimitsConfig(), _mapping(f"{path}.limits", top.get("limits")),
                      f"{path}.limits")
    yaw = _scalars(YawConfig, YawConfig(), _mapping(f"{path}.yaw", top.get("yaw")), f"{path}.yaw")
    pid = _scalars(PidConfig, PidConfig(), _mapping(f"{path}.pid", top.get("pid")), f"{path}.pid")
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
