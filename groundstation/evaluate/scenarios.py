"""The randomised scenarios: a seeded sampler over the issue's ranges, one sim:// URI each.

Scenario ``i`` of seed ``S`` depends on ``(S, i)`` only (not on how many are drawn), so the
first 20 of a 200-run evaluation are the 20 of a 20-run one, and every controller flies the
very same list. The simulator's own seed (sensor noise, gusts, link loss) is part of the
scenario too.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any
from urllib.parse import urlencode

import numpy as np

RANGES: dict[str, tuple[float, float]] = {
    "mass_scale": (0.75, 1.25),  # true mass over the controller's model mass
    "thrust_scale": (0.85, 1.15),
    "drag_scale": (0.5, 2.0),
    "gust_mps": (0.0, 0.5),
    "mu_s": (0.45, 1.0),
    "noise_scale": (0.5, 2.0),
    "loss": (0.0, 0.10),
    "latency_ms": (0.0, 20.0),
}
"""Uniform ranges (the issue's). ``drag_scale`` is log-uniform: ×0.5 is as likely as ×2."""

LOG_UNIFORM = frozenset({"drag_scale"})


@dataclass(frozen=True)
class Scenario:
    """One sampled world; ``nominal()`` is the unperturbed one (μ as the mission's wall)."""

    index: int = 0
    sim_seed: int = 0
    mass_scale: float = 1.0
    thrust_scale: float = 1.0
    drag_scale: float = 1.0
    gust_mps: float = 0.0
    mu_s: float | None = None
    """None: the mission's ``world.friction``."""
    noise_scale: float = 1.0
    loss: float = 0.0
    latency_ms: float = 0.0
    name: str = ""

    @classmethod
    def nominal(cls, sim_seed: int = 0, name: str = "nominal", **changes: Any) -> Scenario:
        return replace(cls(sim_seed=sim_seed, name=name), **changes)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Scenario:
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in known})

    def sim_settings(self, model_mass_kg: float) -> dict[str, str]:
        """The sim:// keys of this scenario. The mass scale is a model error: the true mass is
        the controller's nominal mass (the mission's ``vehicle.mass_kg``) times it. (The
        missions' own worlds fly the 40 g ``paper`` profile with a 32 g model: ×1.25.)"""
        s: dict[str, str] = {
            "seed": str(self.sim_seed),
            "mass_kg": f"{model_mass_kg * self.mass_scale:.6g}",
            "thrust_scale": f"{self.thrust_scale:.6g}",
            "drag_scale": f"{self.drag_scale:.6g}",
            "noise_scale": f"{self.noise_scale:.6g}",
        }
        if self.gust_mps:
            s["gust"] = f"{self.gust_mps:.6g}"
        if self.mu_s is not None:
            s["friction"] = f"{self.mu_s:.6g}"
        if self.loss:
            s["loss"] = f"{self.loss:.6g}"
        if self.latency_ms:
            s["latency_ms"] = f"{self.latency_ms:.6g}"
        return s

    def uri(self, model_mass_kg: float) -> str:
        """``sim://?...``: the flight session fills in the mission's world (wall, profile)
        underneath and a fresh vehicle id; these keys win."""
        return "sim://?" + urlencode(self.sim_settings(model_mass_kg))

    def label(self) -> str:
        mu = "world" if self.mu_s is None else f"{self.mu_s:.2f}"
        return (f"m×{self.mass_scale:.2f} T×{self.thrust_scale:.2f} D×{self.drag_scale:.2f} "
                f"gust {self.gust_mps:.2f} μ {mu} noise×{self.noise_scale:.2f} "
                f"loss {100 * self.loss:.1f}% lat {self.latency_ms:.0f} ms")


def draw(seed: int, index: int, ranges: dict[str, tuple[float, float]] | None = None) -> Scenario:
    """Scenario ``index`` of the evaluation seeded ``seed``."""
    rng = np.random.default_rng([int(seed), int(index)])
    values: dict[str, Any] = {}
    for key, (lo, hi) in (ranges or RANGES).items():
        u = float(rng.random())
        if key in LOG_UNIFORM and lo > 0:
            values[key] = float(np.exp(np.log(lo) + u * (np.log(hi) - np.log(lo))))
        else:
            values[key] = lo + u * (hi - lo)
    sim_seed = int(rng.integers(0, 2**31 - 1))
    return Scenario(index=index, sim_seed=sim_seed, name=f"s{index}", **values)


def sample(n: int, seed: int = 0,
           ranges: dict[str, tuple[float, float]] | None = None) -> list[Scenario]:
    """``n`` scenarios, the same for every controller."""
    if n < 0:
        raise ValueError(f"the number of runs must be >= 0, got {n}")
    return [draw(seed, i, ranges) for i in range(n)]
