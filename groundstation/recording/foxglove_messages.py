"""Builders for the Foxglove well-known messages the recorder writes (field names and
required fields as Foxglove publishes them; docs/recording.md, the topics)."""

from __future__ import annotations

from typing import Any

from groundstation.recording.timebase import stamp

WORLD = "world"
BODY = "cf"


def _pose(x: float, y: float, z: float, q: tuple[float, float, float, float]) -> dict[str, Any]:
    qx, qy, qz, qw = q
    return {"position": {"x": x, "y": y, "z": z},
            "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}


def pose_in_frame(
    t_ns: int, x: float, y: float, z: float,
    q: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0), frame_id: str = WORLD,
) -> dict[str, Any]:
    """``foxglove.PoseInFrame``; ``q`` is (x, y, z, w)."""
    return {"timestamp": stamp(t_ns), "frame_id": frame_id, "pose": _pose(x, y, z, q)}


def frame_transform(
    t_ns: int, x: float, y: float, z: float, q: tuple[float, float, float, float],
    parent: str = WORLD, child: str = BODY,
) -> dict[str, Any]:
    """``foxglove.FrameTransform`` world → cf, so the 3D panel follows the drone."""
    qx, qy, qz, qw = q
    return {
        "timestamp": stamp(t_ns), "parent_frame_id": parent, "child_frame_id": child,
        "translation": {"x": x, "y": y, "z": z},
        "rotation": {"x": qx, "y": qy, "z": qz, "w": qw},
    }


def _entity(t_ns: int, entity_id: str, **primitives: list[dict[str, Any]]) -> dict[str, Any]:
    entity: dict[str, Any] = {
        "timestamp": stamp(t_ns), "frame_id": WORLD, "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False, "metadata": [],
    }
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts",
                 "models"):
        entity[kind] = primitives.get(kind, [])
    return entity


def scene(
    t_ns: int,
    wall_x_m: float | None,
    path: list[tuple[float, float, float]] = (),  # type: ignore[assignment]
    wall_size_m: tuple[float, float] = (4.0, 3.0),
) -> dict[str, Any]:
    """``foxglove.SceneUpdate`` with the wall (a thin cube) and the planned path (a line
    strip with a sphere per waypoint). Re-send it about once a second: entities sent once do
    not reappear after a seek in Foxglove."""
    identity = (0.0, 0.0, 0.0, 1.0)
    entities = []
    if wall_x_m is not None:
        width, height = wall_size_m
        entities.append(_entity(t_ns, "wall", cubes=[{
            "pose": _pose(wall_x_m + 0.01, 0.0, height / 2, identity),
            "size": {"x": 0.02, "y": width, "z": height},
            "color": {"r": 0.6, "g": 0.6, "b": 0.65, "a": 0.6},
        }]))
    if path:
        points = [{"x": x, "y": y, "z": z} for x, y, z in path]
        entities.append(_entity(
            t_ns, "path",
            lines=[{"type": 0, "pose": _pose(0.0, 0.0, 0.0, identity), "thickness": 0.01,
                    "scale_invariant": False, "points": points,
                    "color": {"r": 0.1, "g": 0.6, "b": 1.0, "a": 1.0}, "colors": [],
                    "indices": []}],
            spheres=[{"pose": _pose(x, y, z, identity), "size": {"x": 0.04, "y": 0.04, "z": 0.04},
                      "color": {"r": 1.0, "g": 0.5, "b": 0.0, "a": 1.0}} for x, y, z in path],
        ))
    return {"deletions": [], "entities": entities}
