"""A mission as one screen of text: each step with its plan, time and distance, and the
expected flight time (``groundstation check`` prints it for a clean file)."""

from __future__ import annotations

import math
from typing import Any

from groundstation.mission.model import (
    GUARD_KEYS,
    THRUST_CAP_N,
    Guard,
    Mission,
    friction_mu,
    perch_thrust_min_n,
)


def _fmt_guard(guard: Guard) -> str:
    parts = [f"{k} {str(v).lower() if isinstance(v, bool) else f'{v:g}'}"
             for k in GUARD_KEYS if (v := getattr(guard, k)) is not None]
    return ", ".join(parts)


def step_time_s(step: Any) -> float | None:
    """Planned duration of one step (None if it depends on telemetry)."""
    if step.kind == "perch":
        return (step.ramp_s or 0.0) + (step.hold_s or 0.0)
    if step.kind == "pose_change":
        return sum(t.duration_s for t in step.targets)
    return step.duration_s


DEFAULT_CONTROLLER = "chnn"
"""The controller a mission without ``controller.type`` flies (the flight session's
default; ``fly --controller`` overrides either)."""


def summary(mission: Mission) -> str:
    """A one-screen plan: each step with its time and distance, the expected flight time."""
    w, t = mission.world, mission.transmission
    ctype = (mission.controller or {}).get("type") or f"{DEFAULT_CONTROLLER} (the default)"
    lines = [f"mission {mission.name} ({mission.source})"]
    if mission.description:
        lines.append("  " + mission.description.strip().splitlines()[0])
    mode = (f"event (threshold {t.threshold:g}, at least every {t.max_interval_s:g} s)"
            if t.mode == "event" else "periodic")
    lines.append(f"controller {ctype}, loop {mission.loop_rate_hz:g} Hz, transmission {mode}")
    mu = friction_mu(w.friction)
    wall = f"wall at x = {w.wall_x_m:g} m" if w.wall_x_m is not None else "no wall"
    v = mission.vehicle
    lines.append(f"vehicle (the controller's model): {v.mass_kg * 1000:g} g, arm "
                 f"{v.arm_m * 1000:g} mm")
    lines.append(f"world (sim only): {w.profile}, {wall}, friction {w.friction} (μ {mu:g}), "
                 f"seed {w.seed}")
    lines.append(f"{'#':>2}  {'step':<14}{'plan':<46}{'time':>8}{'dist':>8}")
    total, dist, unknown = 0.0, 0.0, False
    here = (0.0, 0.0, 0.0)
    for i, s in enumerate(mission.steps, 1):
        d = 0.0
        if s.kind == "takeoff":
            plan = f"climb to z {s.height_m:g} m"
            d = abs((s.height_m or 0.0) - here[2])
            here = (here[0], here[1], s.height_m or 0.0)
        elif s.kind == "approach":
            if s.target_m is not None:
                plan = f"to ({', '.join(f'{v:g}' for v in s.target_m)}) m at {s.speed_mps:g} m/s"
                d = math.dist(here, s.target_m)
                here = s.target_m
            else:
                plan = f"to {s.standoff_m:g} m off the wall at {s.speed_mps:g} m/s"
                if s.duration_s is not None and s.speed_mps:
                    d = s.duration_s * s.speed_mps
                    here = (here[0] + d, here[1], here[2])
        elif s.kind == "perch":
            plan = f"pitch to {s.theta_d_rad:g} rad in {s.ramp_s:g} s, hold {s.hold_s:g} s"
            t_min = perch_thrust_min_n(mission.vehicle.mass_kg, s.theta_d_rad or 0.0, mu)
            perch_note = f"T_min {t_min:.2f} N of {THRUST_CAP_N:g} N"
        elif s.kind == "pose_change":
            plan = " → ".join(
                "/".join(x for x in (
                    f"θ {p.theta_d_rad:g}" if p.theta_d_rad is not None else "",
                    f"z {p.z_m:g}" if p.z_m is not None else "") if x)
                for p in s.targets)
        elif s.kind == "land":
            plan = f"descend from z {here[2]:g} m"
            d = here[2]
            here = (here[0], here[1], 0.0)
        else:
            plan = {"hover": "hold position", "release": "leave the wall, back to hover",
                    "wait": "keep the reference"}[s.kind]
        extra = [perch_note] if s.kind == "perch" else []
        if not s.until.is_empty():
            extra.append(f"until {_fmt_guard(s.until)}")
        if s.timeout_s is not None:
            extra.append(f"timeout {s.timeout_s:g} s → {s.on_failure}")
        secs = step_time_s(s)
        if secs is None:
            unknown = True
        else:
            total += secs
        dist += d
        shown = f"{secs:.1f} s" if secs is not None else "?"
        name = s.name if s.name != f"{i}:{s.kind}" else s.kind
        lines.append(f"{i:>2}  {name:<14}{plan:<46}{shown:>8}{d:>6.2f} m")
        if extra:
            lines.append(f"{'':18}{'; '.join(extra)}")
    approx = " (plus telemetry-dependent steps)" if unknown else ""
    lines.append(f"expected flight time {total:.1f} s{approx}, distance {dist:.2f} m")
    return "\n".join(lines)
