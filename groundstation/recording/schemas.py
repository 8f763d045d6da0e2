"""JSON Schemas of every channel, and which topic uses which.

Foxglove's well-known types keep their published names and fields (``foxglove.PoseInFrame`` …;
docs/recording.md, the topics) so that the 3D, Log and State panels recognise them; our own
types use the ``gs.`` and ``cf.`` namespaces. ``/scene`` alone is protobuf, with the schema
from Foxglove's SDK (:mod:`~groundstation.recording.scene`). No JSON key contains a ``.``
(Foxglove message paths split on it); times are ``{sec, nsec}`` objects.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from groundstation.recording.scene import schema as scene_schema

Schema = dict[str, Any]

NUM: Schema = {"type": "number"}
INT: Schema = {"type": "integer"}
STR: Schema = {"type": "string"}
BOOL: Schema = {"type": "boolean"}
TIME: Schema = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
    "required": ["sec", "nsec"],
}


def _obj(title: str | None, props: dict[str, Schema], required: list[str] | None = None) -> Schema:
    schema: Schema = {"type": "object", "properties": props}
    if title:
        schema["title"] = title
    schema["required"] = list(props) if required is None else required
    return schema


def _array(items: Schema) -> Schema:
    return {"type": "array", "items": items}


VECTOR3 = _obj("foxglove.Vector3", {"x": NUM, "y": NUM, "z": NUM})
QUATERNION = _obj("foxglove.Quaternion", {"x": NUM, "y": NUM, "z": NUM, "w": NUM})
POSE = _obj("foxglove.Pose", {"position": VECTOR3, "orientation": QUATERNION})

FOXGLOVE: dict[str, Schema] = {
    "foxglove.PoseInFrame": _obj(
        "foxglove.PoseInFrame", {"timestamp": TIME, "frame_id": STR, "pose": POSE}
    ),
    "foxglove.FrameTransform": _obj(
        "foxglove.FrameTransform",
        {
            "timestamp": TIME,
            "parent_frame_id": STR,
            "child_frame_id": STR,
            "translation": VECTOR3,
            "rotation": QUATERNION,
        },
    ),
    "foxglove.Log": _obj(
        "foxglove.Log",
        {
            "timestamp": TIME,
            "level": {"type": "integer", "enum": [0, 1, 2, 3, 4, 5]},
            "message": STR,
            "name": STR,
            "file": STR,
            "line": {"type": "integer", "minimum": 0},
        },
    ),
}

_CHANNEL_INTERNALS = _obj(
    None,
    {
        "e": NUM, "e_dot": NUM, "E": NUM, "f_hat": NUM, "w_norm": NUM,
        "weights": _array(NUM), "u": NUM, "saturated": BOOL, "frozen": BOOL,
    },
    required=[],
)
_VEC3_OPT = _obj(None, {"x": NUM, "y": NUM, "z": NUM, "yaw": NUM}, required=[])

GS: dict[str, Schema] = {
    "gs.Setpoint": _obj(
        "gs.Setpoint",
        {
            "kind": {"type": "string", "enum": [
                "rpyt", "position", "velocity_world", "hover", "stop", "notify_stop",
                "emergency_stop", "hl_takeoff", "hl_land", "hl_go_to", "hl_stop"]},
            "roll_deg": NUM, "pitch_deg": NUM, "yawrate_dps": NUM, "thrust": NUM,
            "x_m": NUM, "y_m": NUM, "z_m": NUM, "yaw_deg": NUM,
            "vx_mps": NUM, "vy_mps": NUM, "vz_mps": NUM, "duration_s": NUM,
            "source": STR, "seq_sent": INT,
        },
        required=["kind"],
    ),
    "gs.ControllerState": _obj(
        "gs.ControllerState",
        {
            "controller": STR,
            "channels": {"type": "object", "additionalProperties": _CHANNEL_INTERNALS},
            "u1_n": NUM, "phi_d_rad": NUM, "theta_d_rad": NUM,
        },
        required=["controller", "channels"],
    ),
    "gs.Reference": _obj(
        "gs.Reference",
        {"phase": STR, "r": _VEC3_OPT, "r_dot": _VEC3_OPT, "r_ddot": _VEC3_OPT,
         "theta_d_rad": NUM},
        required=["r"],
    ),
    "gs.MissionEvent": _obj(
        "gs.MissionEvent",
        {"step_index": INT, "step_name": STR, "event": STR, "phase": STR, "detail": STR},
        required=["event"],
    ),
    "gs.OperatorInput": _obj(
        "gs.OperatorInput",
        {"key": STR, "action": STR, "command": STR, "estop": BOOL},
        required=["command"],
    ),
    "gs.EStop": _obj(
        "gs.EStop", {"reason": STR, "source": STR, "latency_ms": NUM}, required=["reason", "source"]
    ),
    "gs.LinkQuality": _obj(
        "gs.LinkQuality",
        {"link_quality_pct": NUM, "uplink_rssi": NUM, "uplink_rate_pps": NUM,
         "downlink_rate_pps": NUM, "latency_ms": NUM, "connected": BOOL},
        required=[],
    ),
    "gs.LoopTiming": _obj(
        "gs.LoopTiming",
        {"tick": INT, "lateness_ms": NUM, "compute_ms": NUM, "send_ms": NUM,
         "telemetry_age_ms": NUM, "overrun": BOOL, "overruns": INT},
        required=["tick", "lateness_ms", "compute_ms"],
    ),
    "gs.RecorderStats": _obj(
        "gs.RecorderStats",
        {"queue_depth": INT, "written": INT, "dropped": INT, "bytes": INT,
         "last_flush_ms": NUM, "last_fsync_ms": NUM, "error": STR},
        required=["queue_depth", "written", "dropped"],
    ),
    "gs.GroundTruth": _obj(
        "gs.GroundTruth",
        {"t_sim_s": NUM, "x_m": NUM, "y_m": NUM, "z_m": NUM, "vx_mps": NUM, "vy_mps": NUM,
         "vz_mps": NUM, "roll_rad": NUM, "pitch_rad": NUM, "yaw_rad": NUM,
         "wall_normal_n": NUM, "wall_friction_n": NUM, "wall_contact": BOOL,
         "wall_sliding": BOOL, "on_floor": BOOL, "motor_thrust_n": _array(NUM)},
        required=["x_m", "y_m", "z_m"],
    ),
}

@dataclass(frozen=True)
class BinarySchema:
    """A schema in another encoding than JSON: the channel's messages are bytes already
    encoded (``record_encoded``); ``load`` gives the schema's (name, encoding, data), called
    only when the channel is registered (the ``/scene`` schema comes from Foxglove's SDK,
    whose import costs some 45 ms)."""

    load: Callable[[], tuple[str, str, bytes]]


SCHEMAS: dict[str, Schema | BinarySchema] = {
    **FOXGLOVE, **GS, "foxglove.SceneUpdate": BinarySchema(scene_schema)}

TOPICS: dict[str, str] = {
    "/cf/pose": "foxglove.PoseInFrame",
    "/tf": "foxglove.FrameTransform",
    "/cf/setpoint": "gs.Setpoint",
    "/cf/setpoint_pose": "foxglove.PoseInFrame",
    "/controller/state": "gs.ControllerState",
    "/reference": "gs.Reference",
    "/mission/event": "gs.MissionEvent",
    "/scene": "foxglove.SceneUpdate",
    "/operator/input": "gs.OperatorInput",
    "/safety/estop": "gs.EStop",
    "/link/quality": "gs.LinkQuality",
    "/loop/timing": "gs.LoopTiming",
    "/cf/console": "foxglove.Log",
    "/log": "foxglove.Log",
    "/gs/recorder": "gs.RecorderStats",
    "/sim/truth": "gs.GroundTruth",
    "/sim/truth_pose": "foxglove.PoseInFrame",
    "/shadow/setpoint": "gs.Setpoint",
    "/shadow/state": "gs.ControllerState",
}
"""The standard channels of every recording; the telemetry's content topics (``/cf/estimate`` …,
:mod:`~groundstation.recording.topics`) come with the log plan."""
