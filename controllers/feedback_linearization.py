"""Per-channel feedback-linearising law with an optional ChNN, eqs (10), (12), (24)–(29).

For a channel ẍ = f(x) + g·u with e = x_d − x (desired minus actual), E = ρe + ė:

    v = −f_nom − f̂ + P·E + ρ·ė + ẍ_d        u = g⁻¹·v

``f_nom`` is the physics we know (nominal drag; gravity is handled by the caller's mapping), so
that Ŵ = 0 is exactly plain FL + PD, the ``fl`` baseline, and the network has only the residual to
learn (mass and thrust-map error, drag error, wind, contact forces). Substituting gives
ë = −P·E − ρ·ė + (f̂ − f_res), i.e. Ė = −P·E + W̃ᵀβ − ε with W̃ = Ŵ − W*: the error poles are −ρ
and −P (K_p = ρP, K_d = ρ + P), and V = ½E² + ½W̃ᵀD⁻¹W̃ has V̇ = −P·E² − E·ε under Ŵ̇ = −DβE.
"""

from __future__ import annotations

import math
from typing import Any

from controllers.chnn import ChebyshevNetwork
from controllers.config import ChannelConfig

_isfinite = math.isfinite
_tanh = math.tanh


def _clean(x: float) -> float:
    """A JSON-safe float: internals must never carry NaN or inf."""
    return float(x) if _isfinite(x) else 0.0


class ChannelLaw:
    """One channel's law; ``network=None`` (``adaptive=False``) is FL + PD.

    Use: ``control(...)`` builds u from this tick's errors, the caller maps and saturates it,
    then ``adapt(dt_s, freeze=...)`` runs the weight law with the same β and E.
    """

    __slots__ = (
        "E",
        "config",
        "e",
        "e_dot",
        "f_hat",
        "frozen",
        "name",
        "network",
        "p",
        "rho",
        "robust_eps_inv",
        "robust_k",
        "saturated",
        "u",
        "valid",
    )

    def __init__(self, name: str, config: ChannelConfig, adaptive: bool = True) -> None:
        self.name = name
        self.config = config
        self.rho = config.rho
        self.p = config.p
        self.robust_k = config.robust_k
        self.robust_eps_inv = 1.0 / config.robust_eps
        self.network: ChebyshevNetwork | None = (
            ChebyshevNetwork.from_channel(config) if adaptive else None
        )
        self.reset()

    def reset(self) -> None:
        if self.network is not None:
            self.network.reset()
        self.e = 0.0
        self.e_dot = 0.0
        self.E = 0.0
        self.f_hat = 0.0
        self.u = 0.0
        self.saturated = False
        self.frozen = False
        self.valid = False

    def control(
        self,
        e: float,
        e_dot: float,
        acc_ref: float = 0.0,
        f_nom: float = 0.0,
        g: float = 1.0,
    ) -> float:
        """u = g⁻¹[−f_nom − f̂ + P·E + ρ·ė + ẍ_d]; returns 0 if any input is not finite."""
        rho = self.rho
        E = rho * e + e_dot
        net = self.network
        f_hat = net.output(e, e_dot) if net is not None else 0.0
        v = -f_nom - f_hat + self.p * E + rho * e_dot + acc_ref
        if self.robust_k:
            v += self.robust_k * _tanh(E * self.robust_eps_inv)
        u = v / g
        self.e = e
        self.e_dot = e_dot
        self.E = E
        self.f_hat = f_hat
        self.saturated = False
        if not _isfinite(u):
            self.valid = False
            self.u = 0.0
            return 0.0
        self.valid = True
        self.u = u
        return u

    def adapt(self, dt_s: float, freeze: bool = False, saturated: bool = False) -> bool:
        """Run the weight law for this tick unless frozen; True if the weights moved.

        ``saturated`` is recorded for the internals and also freezes (anti-windup): a weight
        law fed by an error the actuator cannot remove winds up like an integrator.
        """
        self.saturated = saturated
        frozen = freeze or saturated or not self.valid
        self.frozen = frozen
        net = self.network
        if net is None:
            return False
        return net.update(self.E, dt_s, frozen)

    def internals(self) -> dict[str, Any]:
        """The channel record of ``Controller.internals()`` (plain, JSON-safe).

        f̂ and u are finite by construction (:meth:`control`, ``ChebyshevNetwork.output``),
        the weights and their norm too (the weight law refuses a non-finite step); e, ė and E
        are cleaned only if their sum is not finite.
        """
        e, e_dot, big_e = self.e, self.e_dot, self.E
        if not _isfinite(e + e_dot + big_e):
            e, e_dot, big_e = _clean(e), _clean(e_dot), _clean(big_e)
        net = self.network
        w_norm, weights = (0.0, []) if net is None else net.norm_and_weights()
        return {
            "e": float(e),
            "e_dot": float(e_dot),
            "E": float(big_e),
            "f_hat": float(self.f_hat),
            "w_norm": w_norm,
            "weights": weights,
            "u": float(self.u),
            "saturated": bool(self.saturated),
            "frozen": bool(self.frozen),
        }


def empty_channel() -> dict[str, Any]:
    """The channel record before the first tick (same shape, zeros)."""
    return {
        "e": 0.0,
        "e_dot": 0.0,
        "E": 0.0,
        "f_hat": 0.0,
        "w_norm": 0.0,
        "weights": [],
        "u": 0.0,
        "saturated": False,
        "frozen": False,
    }
