"""Chebyshev neural network (ChNN): a single-layer functional-link approximator, eq. (11).

The inputs [e, ė] are squashed by tanh into (−1, 1), s_i = tanh(x_i/x̄_i), because the
polynomials grow like 2^(n−1)·sⁿ outside [−1, 1] (T3(5) = 485): unscaled metre-level errors
would blow β up and the weights with it (docs/perch-physics.md, the ChNN). Each s_i is
expanded by the recursion T0 = 1, T1 = s, T_{n+1} = 2s·T_n − T_{n−1}; the expansions share
one T0, giving 1 + n·N terms (7 for two inputs at order 3), or the full tensor basis with the
cross terms T_j(s1)·T_k(s2) (16). The output is f̂ = Ŵᵀβ, in the units of the function it learns.

Weight law, eq. (23), with e = desired − actual (the only sign for which the paper's laws are
Lyapunov-consistent: V = ½E² + ½W̃ᵀD⁻¹W̃ has V̇ = −P·E² − E·ε):

    Ŵ̇ = −D·(β·E + leak),   leak = σ·Ŵ (σ-mod) | κ·|E|·Ŵ (e-mod) | 0

integrated by forward Euler at the loop period, then projected onto ‖Ŵ‖ ≤ W_max (the Euclidean
projection onto a ball is non-expansive, so it never increases ‖W̃‖ when W* lies inside). A dead
zone skips updates while |E| < E0 so that sensor noise cannot random-walk the weights, and the
caller can freeze the update (anti-windup while the output saturates; wall contact on the
constrained channel). The hot path works on plain Python floats: at seven terms that is several
times faster than numpy, which matters at 100 Hz on a shared core.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from operator import mul

import numpy as np

from controllers.config import ChannelConfig, Modification

_tanh = math.tanh
_isfinite = math.isfinite

MODIFICATIONS: tuple[str, ...] = tuple(m.value for m in Modification)


def chebyshev_polynomials(s: float, order: int) -> list[float]:
    """T_0(s)..T_order(s) by the three-term recursion.

    For |s| ≤ 1 every value lies in [−1, 1]; T_0..T_2 do so exactly in floating point, higher
    orders are clamped to absorb the few ulp the recursion can add near its extrema.
    """
    out = [1.0, s]
    t_prev, t = 1.0, s
    two_s = 2.0 * s
    for n in range(2, order + 1):
        t_prev, t = t, two_s * t - t_prev
        if n >= 3:
            t = 1.0 if t > 1.0 else (-1.0 if t < -1.0 else t)
        out.append(t)
    return out[: order + 1]


def n_terms(n_inputs: int, order: int, cross_terms: bool) -> int:
    """Length of β: one shared T0, ``order`` terms per input, and order² per input pair."""
    pairs = n_inputs * (n_inputs - 1) // 2 if cross_terms else 0
    return 1 + n_inputs * order + pairs * order * order


def chebyshev_basis(
    inputs: Sequence[float],
    scales: Sequence[float],
    order: int = 3,
    cross_terms: bool = False,
) -> np.ndarray:
    """β of eq. (11) for raw (unsquashed) inputs: s_i = tanh(x_i/scale_i), any float incl. ±inf.

    Layout: [1, T1(s1)..TN(s1), T1(s2)..TN(s2), ..., then for each input pair (i < k) the
    products T_j(s_i)·T_l(s_k), j-major]. NaN inputs give NaN terms (callers check finiteness).
    """
    if len(inputs) != len(scales):
        raise ValueError("inputs and scales must have the same length")
    polys = [
        chebyshev_polynomials(_tanh(x / sc), order)
        for x, sc in zip(inputs, scales, strict=True)
    ]
    beta = [1.0]
    for t in polys:
        beta.extend(t[1:])
    if cross_terms:
        for i in range(len(polys)):
            for k in range(i + 1, len(polys)):
                for j in range(1, order + 1):
                    tj = polys[i][j]
                    beta.extend(tj * polys[k][m] for m in range(1, order + 1))
    return np.array(beta)


class ChebyshevNetwork:
    """One ChNN with its weight law; evaluate with :meth:`output`, then :meth:`update`.

    The two-step use lets the caller learn whether the command it built from f̂ saturated
    before deciding whether this tick may adapt (freeze = anti-windup), while still using the
    β and E of this very tick, which is what forward Euler of eq. (23) asks for.
    """

    __slots__ = (
        "_beta",
        "_d",
        "_d_dt",
        "_d_dt_for",
        "_fast",
        "_inv_scales",
        "_leak_mode",
        "_n2",
        "_w",
        "adapt",
        "cross_terms",
        "dead_zone",
        "f_hat",
        "kappa",
        "last_nonfinite",
        "last_projected",
        "last_updated",
        "last_valid",
        "n_inputs",
        "order",
        "scales",
        "sigma",
        "w_max",
    )

    def __init__(
        self,
        scales: Sequence[float] = (1.0, 1.0),
        *,
        order: int = 3,
        cross_terms: bool = False,
        learning_rate: float | Sequence[float] = 3.0,
        modification: str = "e-mod",
        sigma: float = 0.02,
        kappa: float = 0.1,
        w_max: float = 3.0,
        dead_zone: float = 0.02,
        adapt: bool = True,
        initial_weights: Sequence[float] | None = None,
    ) -> None:
        if order < 1:
            raise ValueError("order must be >= 1")
        if not scales or any(not (_isfinite(s) and s > 0.0) for s in scales):
            raise ValueError("scales must be finite and > 0")
        if modification not in MODIFICATIONS:
            raise ValueError(f"modification must be one of {MODIFICATIONS}")
        if min(sigma, kappa, w_max, dead_zone) < 0.0:
            raise ValueError("sigma, kappa, w_max and dead_zone must be >= 0")
        self.scales = tuple(float(s) for s in scales)
        self._inv_scales = tuple(1.0 / s for s in self.scales)
        self.n_inputs = len(self.scales)
        self.order = int(order)
        self.cross_terms = bool(cross_terms) and self.n_inputs > 1
        n = n_terms(self.n_inputs, self.order, self.cross_terms)
        self._fast = self.n_inputs == 2 and self.order == 3 and not self.cross_terms
        if isinstance(learning_rate, int | float):
            d = [float(learning_rate)] * n
        else:
            d = [float(x) for x in learning_rate]
            if len(d) != n:
                raise ValueError(f"learning_rate needs {n} values, got {len(d)}")
        if any(not (_isfinite(x) and x >= 0.0) for x in d):
            raise ValueError("learning_rate must be finite and >= 0")
        self._d = d
        self._d_dt: list[float] = d
        self._d_dt_for = -1.0
        self._leak_mode = MODIFICATIONS.index(modification)
        self.sigma = float(sigma)
        self.kappa = float(kappa)
        self.w_max = float(w_max)
        self.dead_zone = float(dead_zone)
        self.adapt = bool(adapt)
        self._beta: list[float] | tuple[float, ...] = [0.0] * n
        """β of the last valid evaluation: a tuple from the unrolled 7-term path, a list
        from the generic one."""
        self._w = [0.0] * n
        """Ŵ: replaced, never changed in place, so a copy handed out stays what it was."""
        self._n2: float | None = 0.0
        """‖Ŵ‖² as the weight law computed it for its projection test; None: not known."""
        if initial_weights is not None:
            self.set_weights(initial_weights)
        self.f_hat = 0.0
        self.last_valid = False
        self.last_nonfinite = False
        self.last_updated = False
        self.last_projected = False

    @classmethod
    def from_channel(cls, config: ChannelConfig) -> ChebyshevNetwork:
        """The network of one channel: inputs [e, ė] with the channel's scales and rate D."""
        net = config.network
        return cls(
            (config.e_scale, config.e_dot_scale),
            order=net.order,
            cross_terms=net.cross_terms,
            learning_rate=config.d,
            modification=net.modification,
            sigma=net.sigma,
            kappa=net.kappa,
            w_max=net.w_max,
            dead_zone=net.dead_zone,
            adapt=net.adapt,
        )

    # ----------------------------------------------------------------------------- state

    @property
    def n_terms(self) -> int:
        return len(self._w)

    @property
    def weights(self) -> np.ndarray:
        """A copy of Ŵ."""
        return np.array(self._w)

    @property
    def weights_list(self) -> list[float]:
        return list(self._w)

    @property
    def w_norm(self) -> float:
        """‖Ŵ‖, from the sum of squares the weight law kept (the same sum, left to right)."""
        n2 = self._n2
        if n2 is None:
            n2 = self._n2 = sum(map(mul, self._w, self._w))
        return math.sqrt(n2)

    def norm_and_weights(self) -> tuple[float, list[float]]:
        """(‖Ŵ‖, a copy of Ŵ as a list): what the channel's internals record, in one call."""
        n2 = self._n2
        if n2 is None:
            n2 = self._n2 = sum(map(mul, self._w, self._w))
        return math.sqrt(n2), self._w[:]

    @property
    def beta(self) -> np.ndarray:
        """A copy of the β of the last valid evaluation."""
        return np.array(self._beta)

    def set_weights(self, weights: Sequence[float]) -> None:
        w = [float(x) for x in weights]
        if len(w) != len(self._w):
            raise ValueError(f"expected {len(self._w)} weights, got {len(w)}")
        if not all(_isfinite(x) for x in w):
            raise ValueError("weights must be finite")
        self._w = w
        self._n2 = None

    def reset(self) -> None:
        """Ŵ = 0: the controller is plain FL again."""
        self._w = [0.0] * len(self._w)
        self._n2 = 0.0
        self.f_hat = 0.0
        self.last_valid = False
        self.last_nonfinite = False
        self.last_updated = False
        self.last_projected = False

    # ----------------------------------------------------------------------------- use

    def _expand(self, inputs: Sequence[float]) -> None:
        beta = self._beta = [1.0] * len(self._w)
        order = self.order
        k = 1
        polys: list[list[float]] | None = [] if self.cross_terms else None
        for x, inv in zip(inputs, self._inv_scales, strict=True):
            s = _tanh(x * inv)
            two_s = s + s
            beta[k] = s
            k += 1
            if polys is not None:
                row = [1.0, s]
            t_prev, t = 1.0, s
            for n in range(2, order + 1):
                t_prev, t = t, two_s * t - t_prev
                if n >= 3:
                    t = 1.0 if t > 1.0 else (-1.0 if t < -1.0 else t)
                beta[k] = t
                k += 1
                if polys is not None:
                    row.append(t)
            if polys is not None:
                polys.append(row)
        if polys is not None:
            for i in range(len(polys)):
                pi = polys[i]
                for m in range(i + 1, len(polys)):
                    pm = polys[m]
                    for j in range(1, order + 1):
                        tj = pi[j]
                        for q in range(1, order + 1):
                            beta[k] = tj * pm[q]
                            k += 1

    def output(self, e: float, e_dot: float) -> float:
        """f̂ = Ŵᵀβ(e, ė) for a two-input network; 0 (and no later update) if not finite."""
        if not (_isfinite(e) and _isfinite(e_dot)):
            self.last_valid = False
            self.last_nonfinite = True
            self.f_hat = 0.0
            return 0.0
        if self._fast:
            # the default 7-term basis, unrolled: this is most of the controller's tick
            s = _tanh(e * self._inv_scales[0])
            t2 = 2.0 * s * s - 1.0
            t3 = 2.0 * s * t2 - s
            a1, a2, a3 = s, t2, (1.0 if t3 > 1.0 else (-1.0 if t3 < -1.0 else t3))
            s = _tanh(e_dot * self._inv_scales[1])
            t2 = 2.0 * s * s - 1.0
            t3 = 2.0 * s * t2 - s
            b1, b2, b3 = s, t2, (1.0 if t3 > 1.0 else (-1.0 if t3 < -1.0 else t3))
            self._beta = (1.0, a1, a2, a3, b1, b2, b3)
            w0, w1, w2, w3, w4, w5, w6 = self._w
            # Ŵᵀβ summed as sum() does: from 0, left to right (β0 = 1)
            f = 0.0 + w0 + w1 * a1 + w2 * a2 + w3 * a3 + w4 * b1 + w5 * b2 + w6 * b3
        else:
            if self.n_inputs != 2:
                raise ValueError("output(e, e_dot) needs a two-input network; use evaluate()")
            self._expand((e, e_dot))
            f = sum(map(mul, self._w, self._beta))
        if not _isfinite(f):  # cannot happen with finite weights; keep the promise anyway
            self._w = [0.0] * len(self._w)
            self._n2 = 0.0
            f = 0.0
        self.last_valid = True
        self.last_nonfinite = False
        self.f_hat = f
        return f

    def evaluate(self, inputs: Sequence[float]) -> float:
        """f̂ for any number of inputs (same rules as :meth:`output`)."""
        if len(inputs) != self.n_inputs:
            raise ValueError(f"expected {self.n_inputs} inputs, got {len(inputs)}")
        if not all(_isfinite(x) for x in inputs):
            self.last_valid = False
            self.last_nonfinite = True
            self.f_hat = 0.0
            return 0.0
        self._expand(inputs)
        f = sum(map(mul, self._w, self._beta))
        self.last_valid = True
        self.last_nonfinite = False
        self.f_hat = f
        return f

    def update(self, E: float, dt_s: float, freeze: bool = False) -> bool:
        """One forward-Euler step of the weight law with this tick's β; True if it ran.

        Skipped (weights unchanged) when frozen, when adaptation is off, when the last
        evaluation was not finite, when E or dt is not usable, or inside the dead zone.
        """
        self.last_updated = False
        self.last_projected = False
        if (
            freeze
            or not self.adapt
            or not self.last_valid
            or not _isfinite(E)
            or not (_isfinite(dt_s) and dt_s > 0.0)
            or abs(E) < self.dead_zone
        ):
            return False
        if dt_s != self._d_dt_for:
            self._d_dt = [d * dt_s for d in self._d]
            self._d_dt_for = dt_s
        E = float(E)  # (a numpy scalar E would make the weights numpy scalars)
        mode = self._leak_mode
        if mode == 0:
            leak = self.kappa * abs(E)
        elif mode == 1:
            leak = self.sigma
        else:
            leak = 0.0
        if self._fast:
            # the 7-term law unrolled: the same expressions as the generic comprehension
            w0, w1, w2, w3, w4, w5, w6 = self._w
            d0, d1, d2, d3, d4, d5, d6 = self._d_dt
            b0, b1, b2, b3, b4, b5, b6 = self._beta
            if leak:
                w0 = w0 - d0 * (b0 * E + leak * w0)
                w1 = w1 - d1 * (b1 * E + leak * w1)
                w2 = w2 - d2 * (b2 * E + leak * w2)
                w3 = w3 - d3 * (b3 * E + leak * w3)
                w4 = w4 - d4 * (b4 * E + leak * w4)
                w5 = w5 - d5 * (b5 * E + leak * w5)
                w6 = w6 - d6 * (b6 * E + leak * w6)
            else:
                w0 = w0 - d0 * b0 * E
                w1 = w1 - d1 * b1 * E
                w2 = w2 - d2 * b2 * E
                w3 = w3 - d3 * b3 * E
                w4 = w4 - d4 * b4 * E
                w5 = w5 - d5 * b5 * E
                w6 = w6 - d6 * b6 * E
            # squares are never −0, so this equals sum() from 0, left to right
            n2 = w0 * w0 + w1 * w1 + w2 * w2 + w3 * w3 + w4 * w4 + w5 * w5 + w6 * w6
            w = [w0, w1, w2, w3, w4, w5, w6]
        else:
            terms = zip(self._w, self._d_dt, self._beta, strict=True)
            if leak:
                w = [wj - dj * (bj * E + leak * wj) for wj, dj, bj in terms]
            else:
                w = [wj - dj * bj * E for wj, dj, bj in terms]
            n2 = sum(map(mul, w, w))
        if not _isfinite(n2):  # only an absurd (overflowing) E gets here: refuse the step
            return False
        w_max = self.w_max
        if w_max > 0.0 and n2 > w_max * w_max:
            k = w_max / math.sqrt(n2)
            w = [wj * k for wj in w]
            self.last_projected = True
            self._n2 = None
        else:
            self._n2 = n2
        self._w = w
        self.last_updated = True
        return True
