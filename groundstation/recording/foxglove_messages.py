"""Builders for the Foxglove well-known messages the recorder writes as JSON (field names and
required fields as Foxglove publishes them; docs/recording.md, the topics). The scene is
protobuf, built by :mod:`~groundstation.recording.scene`."""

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
