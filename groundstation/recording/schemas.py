"""JSON Schemas of every channel, and which topic uses which.

Foxglove's well-known types keep their published names and fields (``foxglove.PoseInFrame`` …;
docs/recording.md, the topics) so that the 3D, Log and State panels recognise them; our own
types use the ``gs.`` and ``cf.`` namespaces. No JSON key contains a ``.`` (Foxglove message
paths split on it); times are ``{sec, nsec}`` objects.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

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
DURATION: Schema = {
    "type": "object",
    "title": "duration",
    "properties": {
        "sec": {"type": "integer"},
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
POINT3 = _obj("foxglove.Point3", {"x": NUM, "y": NUM, "z": NUM})
QUATERNION = _obj("foxglove.Quaternion", {"x": NUM, "y": NUM, "z": NUM, "w": NUM})
POSE = _obj("foxglove.Pose", {"position": VECTOR3, "orientation": QUATERNION})
COLOR = _obj("foxglove.Color", {"r": NUM, "g": NUM, "b": NUM, "a": NUM})
KEY_VALUE = _obj("foxglove.KeyValuePair", {"key": STR, "value": STR})
_ANY_PRIMITIVE: Schema = {"type": "object"}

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
    "foxglove.SceneUpdate": _obj(
        "foxglove.SceneUpdate",
        {
            "deletions": _array(
                _obj(
                    "foxglove.SceneEntityDeletion",
                    {"timestamp": TIME, "type": {"type": "integer", "enum": [0, 1]}, "id": STR},
                )
            ),
            "entities": _array(
                _obj(
                    "foxglove.SceneEntity",
                    {
                        "timestamp": TIME,
                        "frame_id": STR,
                        "id": STR,
                        "lifetime": DURATION,
                        "frame_locked": BOOL,
                        "metadata": _array(KEY_VALUE),
                        "arrows": _array(_ANY_PRIMITIVE),
                        "cubes": _array(
                            _obj("foxglove.CubePrimitive",
                                 {"pose": POSE, "size": VECTOR3, "color": COLOR})
                        ),
                        "spheres": _array(
                            _obj("foxglove.SpherePrimitive",
                                 {"pose": POSE, "size": VECTOR3, "color": COLOR})
                        ),
                        "cylinders": _array(_ANY_PRIMITIVE),
                        "lines": _array(
                            _obj(
                                "foxglove.LinePrimitive",
                                {
                                    "type": {"type": "integer", "enum": [0, 1, 2]},
                                    "pose": POSE,
                                    "thickness": NUM,
                                    "scale_invariant": BOOL,
                                    "points": _array(POINT3),
                                    "color": COLOR,
                                    "colors": _array(COLOR),
                                    "indices": _array(INT),
                                },
                            )
                        ),
                        "triangles": _array(_ANY_PRIMITIVE),
                        "texts": _array(_ANY_PRIMITIVE),
                        "models": _array(_ANY_PRIMITIVE),
                    },
                )
            ),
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

SCHEMAS: dict[str, Schema] = {**FOXGLOVE, **GS}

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
"""The standard channels of every recording; ``/cf/log/<block>`` come with the log blocks."""


def log_block_schema(block: str, variables: list[tuple[str, str]]) -> Schema:
    """``cf.log.<block>``: the firmware time plus the variables nested by group
    (``{"t_cf_ms": …, "stateEstimate": {"x": …}}``), so no key holds a dot.

    ``variables`` are (``group.name``, cflib C type) pairs.
    """
    groups: dict[str, dict[str, Schema]] = {}
    for full_name, ctype in variables:
        group, _, name = full_name.partition(".")
        if not group or not name or "." in name:
            raise ValueError(f"log variable {full_name!r} is not group.name")
        kind = NUM if ctype in ("float", "FP16") else INT
        groups.setdefault(group, {})[name] = kind
    props: dict[str, Schema] = {"t_cf_ms": {"type": "integer", "minimum": 0}}
    for group, fields in groups.items():
        props[group] = _obj(None, fields)
    return _obj(f"cf.log.{block}", props)


class LogNesting:
    """:func:`nest_log_values` with each name's split remembered (a flight has a few dozen
    log variables and nests every sample of them)."""

    def __init__(self) -> None:
        self._split: dict[str, tuple[str, str]] = {}

    def nest(self, values: Mapping[str, float]) -> dict[str, dict[str, float]]:
        out: dict[str, dict[str, float]] = {}
        split = self._split
        for full_name, value in values.items():
            parts = split.get(full_name)
            if parts is None:
                group, _, name = full_name.partition(".")
                parts = split[full_name] = (group, name)
            group_values = out.get(parts[0])
            if group_values is None:
                group_values = out[parts[0]] = {}
            group_values[parts[1]] = value
        return out


def nest_log_values(values: Mapping[str, float]) -> dict[str, dict[str, float]]:
    """``{"stateEstimate.x": 1}`` → ``{"stateEstimate": {"x": 1}}``."""
    out: dict[str, dict[str, float]] = {}
    for full_name, value in values.items():
        group, _, name = full_name.partition(".")
        out.setdefault(group, {})[name] = value
    return out
