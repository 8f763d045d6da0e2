"""Attitude laws (27)–(29) as body torques, with an optional ChNN per axis.

**This part cannot run on a real Crazyflie from the host.** The RPYT link carries angles and
a collective thrust; the torques are made by the onboard attitude/rate PID at 500 Hz, and the
host-to-vehicle link (10–30 ms, 100 Hz) is far too slow to close a ~16 rad/s attitude loop.
Flying these laws on hardware needs a firmware app (an out-of-tree controller) that runs them
onboard. On a real flight the host-side laws (:mod:`controllers.translational`,
:mod:`controllers.perch`) are what is used; this module is a pure function object that the
simulator can run in place of its firmware PID, to compare the paper's full scheme.

Per axis i ∈ {roll φ, pitch θ, yaw ψ}, with e = desired − actual and Euler rates from the body
rates:

    v_i = −f_nom,i − f̂_i + P_i·E_i + ρ_i·ė_i + ï_d       τ_i = J_i·v_i  (N·m)

f_nom is the gyroscopic coupling of eq. (1), e.g. θ̇ψ̇(J_y − J_z)/J_x for roll. The paper
writes u2 = (J_x/d)[…]: that is the rotor-force difference whose torque is d·u2, so the
torque is J_x·[…] whatever the arm; we return torques (u2_nm, u3_nm, u4_nm) and leave the
mixing to the simulator, because the yaw torque comes from rotor drag (κ ≈ 0.007 m per newton),
not from the arm, which eq. (29) with its 1/J_z plant and J_z/d law does not reflect. Torques
are clipped to what the rotors can give (2·F_max·arm/√2 for roll and pitch, 2·F_max·κ for
yaw), and the axis's adaptation freezes while clipped.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import astuple, dataclass
from typing import Any

from controllers.base import clean, wrap_pi
from controllers.config import ControllerConfig, as_config
from controllers.feedback_linearization import ChannelLaw
from controllers.types import VehicleModel, VehicleState

_EMPTY: frozenset[str] = frozenset()


@dataclass(frozen=True, slots=True)
class AttitudeReference:
    """Desired Euler angles (RH, rad) with their rates and accelerations (feed-forward)."""

    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    roll_rate_radps: float = 0.0
    pitch_rate_radps: float = 0.0
    yaw_rate_radps: float = 0.0
    roll_acc_radps2: float = 0.0
    pitch_acc_radps2: float = 0.0
    yaw_acc_radps2: float = 0.0


@dataclass(frozen=True, slots=True)
class AttitudeOutput:
    """Body torques about x (roll), y (pitch), z (yaw), N·m; flags name any clipping."""

    u2_nm: float
    u3_nm: float
    u4_nm: float
    flags: frozenset[str] = _EMPTY


def euler_rates(rpy_rad: tuple[float, float, float], pqr_radps: tuple[float, float, float]
                ) -> tuple[float, float, float]:
    """(φ̇, θ̇, ψ̇) from body rates (p, q, r) for ZYX Euler angles; θ is kept off ±90°."""
    phi, theta, _ = rpy_rad
    p, q, r = pqr_radps
    sphi, cphi = math.sin(phi), math.cos(phi)
    ctheta = math.cos(theta)
    if abs(ctheta) < 1e-3:
        ctheta = math.copysign(1e-3, ctheta)
    ttheta = math.sin(theta) / ctheta
    return (
        p + (q * sphi + r * cphi) * ttheta,
        q * cphi - r * sphi,
        (q * sphi + r * cphi) / ctheta,
    )


class AttitudeController:
    """Torque-level attitude controller (eqs 27–29) for an onboard-style loop."""

    name = "attitude"

    def __init__(
        self,
        config: ControllerConfig | Mapping[str, Any] | None = None,
        model: VehicleModel | None = None,
        adaptive: bool = True,
    ) -> None:
        cfg = as_config(config)
        ac = cfg.attitude
        self.model = model or VehicleModel()
        self.adaptive = adaptive
        self.roll = ChannelLaw("roll", ac.channels["roll"], adaptive)
        self.pitch = ChannelLaw("pitch", ac.channels["pitch"], adaptive)
        self.yaw = ChannelLaw("yaw", ac.channels["yaw"], adaptive)
        f_max = self.model.thrust_max_per_motor_n
        self.max_torque_rp_nm = ac.max_torque_rp_nm or 2.0 * f_max * self.model.lever_arm_m
        self.max_torque_yaw_nm = ac.max_torque_yaw_nm or 2.0 * f_max * ac.yaw_torque_per_thrust_m
        self.last = AttitudeOutput(0.0, 0.0, 0.0)

    def reset(self) -> None:
        for ch in (self.roll, self.pitch, self.yaw):
            ch.reset()
        self.last = AttitudeOutput(0.0, 0.0, 0.0)

    def update(
        self, state: VehicleState, reference: AttitudeReference, dt_s: float
    ) -> AttitudeOutput:
        """Torques for this tick; zero torques with a flag for non-finite inputs."""
        rpy = tuple(state.rpy_rad.tolist())
        pqr = tuple(state.rates_radps.tolist())
        ref = reference
        values = (*rpy, *pqr, dt_s, *astuple(ref))
        if not all(math.isfinite(x) for x in values) or dt_s < 0.0:
            for ch in (self.roll, self.pitch, self.yaw):
                ch.valid = False
                ch.adapt(dt_s, freeze=True)
            self.last = AttitudeOutput(0.0, 0.0, 0.0, frozenset(("nonfinite_input",)))
            return self.last
        jx, jy, jz = self.model.inertia_kgm2
        dphi, dtheta, dpsi = euler_rates(rpy, pqr)  # type: ignore[arg-type]
        f_roll = dtheta * dpsi * (jy - jz) / jx
        f_pitch = dphi * dpsi * (jz - jx) / jy
        f_yaw = dphi * dtheta * (jx - jy) / jz
        v_r = self.roll.control(ref.roll_rad - rpy[0], ref.roll_rate_radps - dphi,
                                ref.roll_acc_radps2, f_roll)
        v_p = self.pitch.control(ref.pitch_rad - rpy[1], ref.pitch_rate_radps - dtheta,
                                 ref.pitch_acc_radps2, f_pitch)
        v_y = self.yaw.control(wrap_pi(ref.yaw_rad - rpy[2]), ref.yaw_rate_radps - dpsi,
                               ref.yaw_acc_radps2, f_yaw)
        flags: list[str] = []
        out = []
        for ch, v, j, lim in (
            (self.roll, v_r, jx, self.max_torque_rp_nm),
            (self.pitch, v_p, jy, self.max_torque_rp_nm),
            (self.yaw, v_y, jz, self.max_torque_yaw_nm),
        ):
            tau = j * v
            sat = abs(tau) > lim
            if sat:
                tau = math.copysign(lim, tau)
                flags.append(f"{ch.name}_torque_limited")
            ch.adapt(dt_s, saturated=sat)
            out.append(tau)
        self.last = AttitudeOutput(out[0], out[1], out[2], frozenset(flags) if flags else _EMPTY)
        return self.last

    def internals(self) -> dict[str, Any]:
        """Channel records as in :mod:`controllers.base`, plus the torques in N·m."""
        return {
            "controller": self.name,
            "channels": {
                "roll": self.roll.internals(),
                "pitch": self.pitch.internals(),
                "yaw": self.yaw.internals(),
            },
            "u2_nm": clean(self.last.u2_nm),
            "u3_nm": clean(self.last.u3_nm),
            "u4_nm": clean(self.last.u4_nm),
        }
