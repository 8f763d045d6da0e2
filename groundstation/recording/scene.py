"""The flight's 3D scene for Foxglove: ``/scene`` as a ``foxglove.SceneUpdate`` (protobuf).

What the mission says about the room, in the ``world`` frame (docs/frames.md: x toward the
wall, y left, z up, metres): the wall (a thin grey slab at ``wall_x_m``, spanning the geofence's
y and z), the floor (z = 0 over the geofence), the geofence (its box's twelve edges), and the
mission's targets (the take-off point above the start, each ``approach`` step's ``target_m``)
joined by the planned path, labelled with their steps; the step being flown is highlighted.

The messages are built with Foxglove's own SDK (``foxglove.messages``), so the schema is the
one Foxglove publishes, not a copy; the scene is small and sent seldom (at the start, when the
step changes, and once a second so that a seek in Foxglove finds it), so protobuf's cost
(a few µs a primitive) does not matter; the per-tick channels stay JSON (docs/recording.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

WORLD = "world"
WALL_THICKNESS_M = 0.02
FLOOR_THICKNESS_M = 0.002
TARGET_SIZE_M = 0.05
ACTIVE_SIZE_M = 0.09


@dataclass(frozen=True)
class SceneTarget:
    """One point of the planned path: where, and the step that flies to it."""

    step_index: int
    step_name: str
    position_m: tuple[float, float, float]


@dataclass(frozen=True)
class SceneSpec:
    """What the scene shows; :func:`scene_spec` reads it from a mission."""

    wall_x_m: float | None
    geofence_m: tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
    targets: tuple[SceneTarget, ...] = field(default=())


def scene_spec(mission: Any, start_m: tuple[float, float, float] | None = None,
               wall_x_m: float | str | None = "mission") -> SceneSpec:
    """The scene of ``mission`` (a ``groundstation.mission.model.Mission``): ``start_m`` is
    where the vehicle stood at take-off (None: not known yet, so no take-off point);
    ``wall_x_m`` the wall's plane ("mission": the mission's ``world.wall_x_m``)."""
    fence = mission.safety.geofence
    wall = mission.world.wall_x_m if wall_x_m == "mission" else wall_x_m
    targets: list[SceneTarget] = []
    xy = None if start_m is None else (float(start_m[0]), float(start_m[1]))
    if start_m is not None:
        targets.append(SceneTarget(-1, "start", tuple(float(v) for v in start_m)))  # type: ignore[arg-type]
    for i, step in enumerate(mission.steps):
        name = step.name or f"{i}:{step.kind}"
        if step.kind == "takeoff" and xy is not None:
            targets.append(SceneTarget(i, name, (xy[0], xy[1], float(step.height_m))))
        elif step.kind == "approach" and step.target_m is not None:
            x, y, z = (float(v) for v in step.target_m)
            targets.append(SceneTarget(i, name, (x, y, z)))
            xy = (x, y)
    return SceneSpec(None if wall is None else float(wall),
                     (tuple(fence.x_m), tuple(fence.y_m), tuple(fence.z_m)),  # type: ignore[arg-type]
                     tuple(targets))


def schema() -> tuple[str, str, bytes]:
    """(name, encoding, data) of the ``/scene`` channel's schema: Foxglove's own."""
    from foxglove.messages import SceneUpdate

    s = SceneUpdate.get_schema()
    return s.name, s.encoding, bytes(s.data)


def encode_scene(spec: SceneSpec, t_ns: int, active_step: int | None = None) -> bytes:
    """The ``foxglove.SceneUpdate`` of ``spec`` at log time ``t_ns``, protobuf-encoded;
    ``active_step``: the index of the step being flown (its target drawn larger, in green)."""
    import foxglove.messages as fm

    stamp = fm.Timestamp(sec=t_ns // 1_000_000_000, nsec=t_ns % 1_000_000_000)
    ident = fm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)

    def pose(x: float, y: float, z: float) -> Any:
        return fm.Pose(position=fm.Vector3(x=x, y=y, z=z), orientation=ident)

    def entity(eid: str, **primitives: Any) -> Any:
        return fm.SceneEntity(timestamp=stamp, frame_id=WORLD, id=eid,
                              lifetime=fm.Duration(sec=0, nsec=0), frame_locked=False,
                              **primitives)

    (x0, x1), (y0, y1), (z0, z1) = spec.geofence_m
    entities = [
        entity("floor", cubes=[fm.CubePrimitive(
            pose=pose((x0 + x1) / 2, (y0 + y1) / 2, -FLOOR_THICKNESS_M / 2),
            size=fm.Vector3(x=x1 - x0, y=y1 - y0, z=FLOOR_THICKNESS_M),
            color=fm.Color(r=0.35, g=0.33, b=0.3, a=0.5))]),
        entity("geofence", lines=[fm.LinePrimitive(
            type=fm.LinePrimitiveLineType.LineList, pose=pose(0.0, 0.0, 0.0),
            thickness=0.01, scale_invariant=False,
            points=[fm.Point3(x=a, y=b, z=c) for a, b, c in _box_edges(spec.geofence_m)],
            color=fm.Color(r=1.0, g=0.25, b=0.2, a=0.8))]),
    ]
    if spec.wall_x_m is not None:
        w = spec.wall_x_m
        entities.append(entity("wall", cubes=[fm.CubePrimitive(
            pose=pose(w + WALL_THICKNESS_M / 2, (y0 + y1) / 2, (z0 + z1) / 2),
            size=fm.Vector3(x=WALL_THICKNESS_M, y=y1 - y0, z=z1 - z0),
            color=fm.Color(r=0.6, g=0.6, b=0.65, a=0.7))]))
    if spec.targets:
        points = [fm.Point3(x=x, y=y, z=z) for x, y, z in (t.position_m for t in spec.targets)]
        spheres, texts = [], []
        for t in spec.targets:
            active = active_step is not None and t.step_index == active_step
            size = ACTIVE_SIZE_M if active else TARGET_SIZE_M
            spheres.append(fm.SpherePrimitive(
                pose=pose(*t.position_m), size=fm.Vector3(x=size, y=size, z=size),
                color=(fm.Color(r=0.1, g=0.9, b=0.2, a=1.0) if active
                       else fm.Color(r=1.0, g=0.5, b=0.0, a=1.0))))
            x, y, z = t.position_m
            texts.append(fm.TextPrimitive(
                pose=pose(x, y, z + 0.08), billboard=True, font_size=14.0,
                scale_invariant=True, color=fm.Color(r=1.0, g=1.0, b=1.0, a=1.0),
                text=t.step_name))
        lines = [fm.LinePrimitive(
            type=fm.LinePrimitiveLineType.LineStrip, pose=pose(0.0, 0.0, 0.0),
            thickness=0.01, scale_invariant=False, points=points,
            color=fm.Color(r=0.1, g=0.6, b=1.0, a=1.0))] if len(points) > 1 else []
        entities.append(entity("path", lines=lines, spheres=spheres, texts=texts))
    return bytes(fm.SceneUpdate(deletions=[], entities=entities).encode())


def _box_edges(box: tuple[tuple[float, float], ...]) -> list[tuple[float, float, float]]:
    """The 12 edges of an axis-aligned box as 24 points (a line list)."""
    (x0, x1), (y0, y1), (z0, z1) = box
    corners = [(x, y, z) for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)]
    out = []
    for i, a in enumerate(corners):
        for b in corners[i + 1:]:
            if sum(p != q for p, q in zip(a, b, strict=True)) == 1:
                out += [a, b]
    return out
