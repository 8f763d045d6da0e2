"""The rules of a mission that need more than one key: what the models cannot say alone.

- an ``until:`` guard that can hold (``front_range_above_m`` < ``front_range_below_m``);
- a take-off height, an approach target and a pose height inside the geofence, a target in
  front of the wall, an approach speed within ``safety.max_speed_mps``;
- exactly one of ``target_m`` / ``standoff_m``, a pose with a pitch and/or a height;
- a perched pitch below the firmware's tumble limit that the vehicle can perch at on the
  wall's friction (the pivot model's feasibility, :mod:`groundstation.mission.feasibility`);
- a ``timeout_s`` no shorter than the step's own plan (unless a guard may end it first);
- the order of phases: take off from the ground, perch from free flight, change pose and
  release while perched, end on the ground.

They run on what validated of each step, so that one ``groundstation check`` shows them next
to the key errors: a step's parameters arrive as ``{key: value}`` for the keys the file
wrote, with :data:`~groundstation.mission.yaml_source.BAD` for a value already reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from groundstation.mission.feasibility import judge, vehicle_model
from groundstation.mission.messages import At, Issue
from groundstation.mission.model import (
    STEP_TYPES,
    TUMBLE_LIMIT_RAD,
    StepKind,
    VehicleSection,
    World,
)
from groundstation.mission.model import Safety as SafetySection
from groundstation.mission.yaml_source import BAD, Loc
from groundstation.mission.yaml_source import path_text as _path

Point = tuple[float, float, float]

_NEEDS = {"takeoff": ("ground",), "hover": ("free",), "approach": ("free",),
          "perch": ("free",), "pose_change": ("perch",), "release": ("perch",),
          "land": ("free",)}
"""The phases a step kind may start in (``wait``: any)."""
_NEXT = {"takeoff": "free", "perch": "perch", "release": "free", "land": "ground"}


@dataclass(frozen=True)
class Context:
    """The sections a step is checked against (their defaults where a key was bad); ``mu``
    is None when the friction itself was bad."""

    vehicle: VehicleSection
    safety: SafetySection
    world: World
    mu: float | None


@dataclass(frozen=True)
class StepOutcome:
    """A checked step: ``ok`` when nothing is wrong with it, the approach's derived
    duration, and where the vehicle is planned to be after it."""

    ok: bool
    duration_s: float | None
    here: Point


class Phases:
    """The phase order across the steps (ground → free → perch ...)."""

    def __init__(self) -> None:
        self.phase: str | None = "ground"

    def lost(self) -> None:
        """A step that could not be read: its phase is unknown, so is everything after it
        (no messages that only cascade)."""
        self.phase = None

    def step(self, kind: str, loc: Loc) -> Issue | None:
        need, issue = _NEEDS.get(kind), None
        if need and self.phase is not None and self.phase not in need:
            hint = {"ground": "take off first", "perch": "release first",
                    "free": "perch first" if kind in ("pose_change", "release")
                    else "land first"}
            issue = Issue(loc, "key", f"{_path(loc[:2])}: {kind} cannot follow the "
                                      f"{self.phase} phase ({hint[self.phase]})")
        if self.phase is not None:
            self.phase = _NEXT.get(kind, self.phase)
        return issue

    def end(self) -> Issue | None:
        if self.phase not in (None, "ground"):
            return Issue(("steps",), "value", f"the mission ends in the {self.phase} phase: "
                                              "end it with a land step")
        return None


def _default(kind: str, key: str) -> Any:
    info = STEP_TYPES[StepKind(kind)].model_fields.get(key)
    return None if info is None or info.is_required() else info.default


def check_step(kind: str, loc: Loc, p: dict[str, Any], ctx: Context, here: Point,
               issues: list[Issue]) -> StepOutcome:
    """The rules of one step whose parameters validated as far as ``p`` shows (``loc``:
    ``("steps", i, kind)``); appends what is wrong to ``issues``."""
    path = _path(loc)

    def val(key: str) -> Any:
        return p[key] if key in p else _default(kind, key)

    def report(where: Loc, message: str, at: At = "value") -> None:
        issues.append(Issue(where, at, message))

    fence, safety, world = ctx.safety.geofence, ctx.safety, ctx.world
    bad = any(v is BAD for v in p.values())
    goal_here = here
    duration: float | None = None
    guard = p.get("until")
    if isinstance(guard, dict):
        lo, hi = guard.get("front_range_above_m"), guard.get("front_range_below_m")
        if lo not in (None, BAD) and hi not in (None, BAD) and lo >= hi:
            report((*loc, "until", "front_range_above_m"),
                   f"{path}.until can never hold: front_range_above_m {lo:g} >= "
                   f"front_range_below_m {hi:g}")
            bad = True
    if kind == "takeoff":
        h = val("height_m")
        if h is not BAD and not fence.z_m[0] <= h <= fence.z_m[1]:
            report((*loc, "height_m"), f"{path}.height_m {h:g} m is outside the geofence z "
                                       f"{list(fence.z_m)}")
            bad = True
        if h is not BAD:
            goal_here = (here[0], here[1], h)
    elif kind == "land":
        goal_here = (here[0], here[1], 0.0)
    elif kind == "approach":
        target, standoff, speed = p.get("target_m"), p.get("standoff_m"), val("speed_mps")
        if (target is None) == (standoff is None):
            which = "both" if target is not None else "neither"
            report(loc, f"{path} needs exactly one of target_m or standoff_m (got {which})",
                   "params")
            bad = True
        if target not in (None, BAD):
            if not fence.contains(target):
                report((*loc, "target_m"), f"{path}.target_m "
                       f"[{', '.join(f'{v:g}' for v in target)}] is outside the geofence "
                       f"x {list(fence.x_m)} y {list(fence.y_m)} z {list(fence.z_m)}")
                bad = True
            elif world.wall_x_m is not None and target[0] >= world.wall_x_m:
                report((*loc, "target_m"), f"{path}.target_m x {target[0]:g} m is at or "
                       f"behind the wall (world.wall_x_m {world.wall_x_m:g})")
                bad = True
        if speed is not BAD and speed > safety.max_speed_mps:
            report((*loc, "speed_mps"), f"{path}.speed_mps {speed:g} exceeds "
                                        f"safety.max_speed_mps {safety.max_speed_mps:g}")
            bad = True
        if not bad and speed is not BAD:
            goal = target
            if goal is None and world.wall_x_m is not None and standoff is not None:
                goal = (world.wall_x_m - standoff, here[1], here[2])
            if goal is not None:
                duration = math.dist(here, goal) / speed
                goal_here = (float(goal[0]), float(goal[1]), float(goal[2]))
    elif kind == "perch":
        theta = val("theta_d_rad")
        if theta is not BAD:
            bad |= not _pitch_ok((*loc, "theta_d_rad"), f"{path}.theta_d_rad", theta, ctx,
                                 issues)
    elif kind == "pose_change":
        targets = p.get("targets")
        for j, t in enumerate(targets if isinstance(targets, list) else []):
            tloc = (*loc, "targets", j)
            tpath = _path(tloc)
            th, z = t.get("theta_d_rad"), t.get("z_m")
            if th is None and z is None:
                report(tloc, f"{tpath} needs theta_d_rad and/or z_m")
                bad = True
            if th not in (None, BAD):
                bad |= not _pitch_ok((*tloc, "theta_d_rad"), f"{tpath}.theta_d_rad", th, ctx,
                                     issues)
            if z not in (None, BAD) and not fence.z_m[0] <= z <= fence.z_m[1]:
                report((*tloc, "z_m"), f"{tpath}.z_m {z:g} m is outside the geofence "
                                       f"z {list(fence.z_m)}")
                bad = True
    timeout = p.get("timeout_s")
    planned = None if bad else _planned_s(kind, val, duration)
    unguarded = not isinstance(guard, dict) or not guard
    if (not bad and unguarded and timeout is not None and planned is not None
            and timeout < planned):  # with an until: guard the guard may end it in time
        report((*loc, "timeout_s"), f"{path}.timeout_s {timeout:g} s is shorter than the "
                                    f"step's planned {planned:g} s: it would always fail")
        bad = True
    return StepOutcome(not bad, duration, goal_here if not bad else here)


def _planned_s(kind: str, val: Any, duration: float | None) -> float | None:
    """The time a step takes by its own parameters (before telemetry can shorten it)."""
    if kind == "perch":
        return val("ramp_s") + val("hold_s")
    if kind == "pose_change":
        targets = val("targets")
        return sum(t["duration_s"] for t in targets if isinstance(targets, list)
                   and not any(t.get(k) is BAD for k in ("theta_d_rad", "z_m", "duration_s")))
    if kind == "approach":
        return None  # guards or the wall end it; its derived duration is only a plan
    return val("duration_s")


def _pitch_ok(loc: Loc, path: str, theta: float, ctx: Context, issues: list[Issue]) -> bool:
    """A perched pitch: below the firmware's tumble limit, and one the vehicle can perch at
    on the world's wall (:func:`groundstation.mission.feasibility.judge`: the pivot model's
    hover, hold, pitch-up and tilt rules on the controller's model)."""
    if theta >= TUMBLE_LIMIT_RAD:
        issues.append(Issue(loc, "value", f"{path} {theta:g} rad reaches the firmware tumble "
                            f"limit (must stay < 60° = {TUMBLE_LIMIT_RAD:.3f} rad)"))
        return False
    if ctx.mu is None:
        return True
    try:
        verdict = judge(vehicle_model(ctx.vehicle), theta, ctx.mu)
    except ValueError:  # a vehicle the controller cannot model: the preflight's hover check
        return True
    if not verdict.ok:
        surface = ctx.world.friction if isinstance(ctx.world.friction, str) else "the wall"
        issues.append(Issue(loc, "value", f"{path} {theta:g} rad: a {ctx.vehicle.mass_kg:g} kg "
                            f"vehicle cannot perch on {surface}: {verdict.describe()}"))
        return False
    return True
