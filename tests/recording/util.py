"""Shared pieces of the recorder acceptance tests: a realistic 1000 msg/s message mix over every
standard topic plus three log blocks, and the checks every recording must pass (schemas,
keys, times), used both in-process and by the child processes of the crash tests."""

from __future__ import annotations

import math
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import orjson
from mcap.reader import make_reader

from groundstation.recording import foxglove_messages as fm
from groundstation.recording import scene
from groundstation.recording.recorder import Recorder
from groundstation.recording.schemas import TOPICS

ROOT = Path(__file__).resolve().parents[2]

# Three Crazyflie log blocks (≤ 26 bytes each, as the firmware allows), one content topic each
# (the flight's own plan, which splits blocks over topics: test_flight_recording.py)
LOG_BLOCKS: dict[str, list[tuple[str, str]]] = {
    "state": [(f"stateEstimate.{n}", "float") for n in ("x", "y", "z", "vx", "vy", "vz")],
    "rangers": [(f"range.{n}", "uint16_t") for n in ("front", "back", "up", "left", "right")],
    "battery": [("pm.vbat", "float"), ("pm.state", "int8_t"), ("pm.batteryLevel", "uint8_t")],
}
BLOCK_TOPICS = {"/cf/estimate": "state", "/cf/rangers": "rangers", "/cf/battery": "battery"}
BLOCK_SCHEMAS = {"/cf/estimate": "cf.Estimate", "/cf/rangers": "cf.Rangers",
                 "/cf/battery": "cf.Battery"}

RECORDER_TOPIC = "/gs/recorder"
"""Written by the recorder itself (its 1 Hz self-report); producers do not use it."""

# Messages per second of each topic; they add up to exactly 1000.
RATES: dict[str, int] = {
    "/cf/estimate": 100, "/cf/rangers": 100, "/cf/battery": 10,
    "/cf/pose": 100, "/tf": 100, "/cf/setpoint": 100, "/cf/setpoint_pose": 100,
    "/controller/state": 100, "/reference": 100, "/loop/timing": 100,
    "/sim/truth": 50, "/sim/truth_pose": 17, "/link/quality": 10, "/log": 5, "/cf/console": 2,
    "/mission/event": 1, "/operator/input": 1, "/safety/estop": 1, "/scene": 1,
    "/shadow/setpoint": 1, "/shadow/state": 1,
}
assert sum(RATES.values()) == 1000
assert set(RATES) | {RECORDER_TOPIC} == set(TOPICS) | set(BLOCK_TOPICS)

MISSION_NAME = "Perch: fixed wall #1"
MISSION_TEXT = (
    "name: perch fixed wall\nsteps:\n  - takeoff: {z_m: 1.0}\n  - perch: {wall_x_m: 1.5}\n"
)


def _schedule() -> list[str]:
    """The 100 Hz topics take fixed slots (exactly 10 ms apart, as a log block arrives); the
    slower ones share the tenth slot of every 10 ms in order of their ideal times."""
    fast = [t for t, r in RATES.items() if r == 100]
    slow = sorted((k / r, t) for t, r in RATES.items() if r != 100 for k in range(r))
    sched: list[str | None] = [None] * 1000
    for j, topic in enumerate(fast):
        for i in range(100):
            sched[10 * i + j] = topic
    free = [s for s in range(1000) if sched[s] is None]
    assert len(free) == len(slow)
    for s, (_, topic) in zip(free, slow, strict=True):
        sched[s] = topic
    return [t for t in sched if t is not None]


SCHEDULE: list[str] = _schedule()
"""Topic of message k is ``SCHEDULE[k % 1000]``: one second of the mix, interleaved."""


def topic_of(k: int) -> str:
    return SCHEDULE[k % len(SCHEDULE)]


def prefix_counts(n: int) -> Counter[str]:
    """Per-topic counts of the first ``n`` messages of the mix."""
    full, rest = divmod(n, len(SCHEDULE))
    counts: Counter[str] = Counter({t: r * full for t, r in RATES.items()})
    counts.update(SCHEDULE[:rest])
    return +counts


def _q_yaw(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def emit(rec: Recorder, k: int, t_ns: int) -> bool:
    """Record message ``k`` of the mix at log time ``t_ns``; the recorder's return value."""
    topic = topic_of(k)
    t = k / 1000.0
    x, y, z = 1.2 * math.sin(0.3 * t), 0.4 * math.cos(0.3 * t), 1.0 + 0.1 * math.sin(t)
    vx, vy, vz = 0.36 * math.cos(0.3 * t), -0.12 * math.sin(0.3 * t), 0.1 * math.cos(t)
    yaw = 0.2 * math.sin(0.1 * t)
    t_cf_ms = 12_000 + k
    if topic == "/cf/estimate":
        return rec.record_log_block("state", t_cf_ms, {
            "stateEstimate.x": x, "stateEstimate.y": y, "stateEstimate.z": z,
            "stateEstimate.vx": vx, "stateEstimate.vy": vy, "stateEstimate.vz": vz,
        }, t_ns)
    if topic == "/cf/rangers":
        return rec.record_log_block("rangers", t_cf_ms, {
            "range.front": int(1500 - 1000 * x), "range.back": 2000, "range.up": 65535,
            "range.left": 800, "range.right": 900,
        }, t_ns)
    if topic == "/cf/battery":
        return rec.record_log_block("battery", t_cf_ms, {
            "pm.vbat": 4.1 - 0.0001 * t, "pm.state": 0, "pm.batteryLevel": 87,
        }, t_ns)
    if topic in ("/cf/pose", "/sim/truth_pose"):
        return rec.record(topic, fm.pose_in_frame(t_ns, x, y, z, _q_yaw(yaw)), t_ns)
    if topic == "/tf":
        return rec.record(topic, fm.frame_transform(t_ns, x, y, z, _q_yaw(yaw)), t_ns)
    if topic in ("/cf/setpoint", "/shadow/setpoint"):
        return rec.record(topic, {
            "kind": "position", "x_m": x + 0.01, "y_m": y, "z_m": 1.0, "yaw_deg": 0.0,
            "source": "mission", "seq_sent": k // 10,
        }, t_ns)
    if topic == "/cf/setpoint_pose":
        return rec.record(topic, fm.pose_in_frame(t_ns, x + 0.01, y, 1.0), t_ns)
    if topic in ("/controller/state", "/shadow/state"):
        ch = {"e": 0.01 * math.sin(t), "e_dot": 0.01 * math.cos(t), "E": 0.002, "f_hat": 0.1,
              "w_norm": 0.8, "weights": [0.1, -0.2, 0.3, 0.05], "u": 0.4, "saturated": False,
              "frozen": False}
        return rec.record(topic, {
            "controller": "adaptive_pd", "channels": {"x": ch, "y": ch, "z": ch},
            "u1_n": 0.32, "phi_d_rad": 0.01, "theta_d_rad": -0.02,
        }, t_ns)
    if topic == "/reference":
        return rec.record(topic, {
            "phase": "approach", "r": {"x": x, "y": y, "z": z, "yaw": 0.0},
            "r_dot": {"x": vx, "y": vy, "z": vz}, "r_ddot": {"x": 0.0, "y": 0.0, "z": 0.0},
            "theta_d_rad": 0.0,
        }, t_ns)
    if topic == "/loop/timing":
        return rec.record(topic, {
            "tick": k // 10, "lateness_ms": 0.12, "compute_ms": 0.35, "send_ms": 0.05,
            "telemetry_age_ms": 4.0, "overrun": False, "overruns": 0,
        }, t_ns)
    if topic == "/sim/truth":
        return rec.record(topic, {
            "t_sim_s": t, "x_m": x, "y_m": y, "z_m": z, "vx_mps": vx, "vy_mps": vy,
            "vz_mps": vz, "roll_rad": 0.01, "pitch_rad": -0.02, "yaw_rad": yaw,
            "wall_normal_n": 0.0, "wall_friction_n": 0.0, "wall_contact": False,
            "wall_sliding": False, "on_floor": False, "motor_thrust_n": [0.08, 0.08, 0.08, 0.08],
        }, t_ns)
    if topic == "/link/quality":
        return rec.record(topic, {
            "link_quality_pct": 98.0, "uplink_rssi": -45.0, "uplink_rate_pps": 200.0,
            "downlink_rate_pps": 410.0, "latency_ms": 3.5, "connected": True,
        }, t_ns)
    if topic == "/log":
        return rec.log("/log", ("debug", "info", "warning", "error", "info")[k % 5],
                       f"tick {k}: mission step running", log_time_ns=t_ns)
    if topic == "/cf/console":
        return rec.log("/cf/console", "info", "SYS: Crazyflie 2.1 is up and running!",
                       name="crazyflie", log_time_ns=t_ns)
    if topic == "/mission/event":
        return rec.record(topic, {
            "step_index": 1, "step_name": "perch", "event": "start", "phase": "approach",
            "detail": "wall at 1.5 m",
        }, t_ns)
    if topic == "/operator/input":
        return rec.record(topic, {"key": "space", "action": "press", "command": "HOLD",
                                  "estop": False}, t_ns)
    if topic == "/safety/estop":
        return rec.record(topic, {"reason": "watchdog test", "source": "watchdog",
                                  "latency_ms": 2.5}, t_ns)
    if topic == "/scene":
        return rec.record_encoded(topic, scene.encode_scene(SCENE, t_ns, k % 3), t_ns)
    raise AssertionError(f"no payload for {topic}")


SCENE = scene.SceneSpec(1.5, ((-1.0, 2.0), (-1.5, 1.5), (0.0, 2.5)), (
    scene.SceneTarget(0, "takeoff", (0.0, 0.0, 1.0)),
    scene.SceneTarget(1, "approach", (1.0, 0.0, 1.0)),
    scene.SceneTarget(2, "perch", (1.45, 0.0, 1.2))))


def declare_log_blocks(rec: Recorder) -> None:
    for block, variables in LOG_BLOCKS.items():
        assert rec.add_log_block(block, variables) == [
            t for t, b in BLOCK_TOPICS.items() if b == block]


# -- reading a file back -----------------------------------------------------------------------
@dataclass(frozen=True)
class RawMessage:
    topic: str
    schema_name: str
    schema_id: int
    log_time: int
    publish_time: int
    sequence: int
    data: Any


def read_raw(path: str | Path) -> tuple[Any, list[RawMessage]]:
    """The summary and every message of a finished file, with mcap's own reader."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        out = [
            RawMessage(ch.topic, schema.name if schema else "", ch.schema_id, m.log_time,
                       m.publish_time, m.sequence,
                       orjson.loads(m.data) if ch.message_encoding == "json" else bytes(m.data))
            for schema, ch, m in reader.iter_messages(log_time_order=False)
        ]
    return summary, out


def validation_errors(summary: Any, messages: list[RawMessage], limit: int = 5) -> list[str]:
    """Messages that do not validate against their channel's schema (as stored in the file):
    JSON against its JSON Schema, protobuf (``/scene``) by decoding it with Foxglove's
    published message class of the schema's name."""
    import importlib

    from jsonschema import Draft202012Validator

    validators: dict[int, Any] = {}
    protobuf: dict[int, Any] = {}
    for sid, schema in summary.schemas.items():
        if schema.encoding == "protobuf":
            name = schema.name.removeprefix("foxglove.")
            module = importlib.import_module(f"foxglove_schemas_protobuf.{name}_pb2")
            protobuf[sid] = getattr(module, name)
            continue
        doc = orjson.loads(schema.data)
        Draft202012Validator.check_schema(doc)
        validators[sid] = Draft202012Validator(doc)
    errors: list[str] = []
    for m in messages:
        if m.schema_id in protobuf:
            try:
                msg = protobuf[m.schema_id].FromString(m.data)
                if msg.SerializeToString() != m.data and not msg.ListFields():
                    errors.append(f"{m.topic} seq {m.sequence}: empty protobuf message")
            except Exception as exc:
                errors.append(f"{m.topic} seq {m.sequence}: protobuf: {exc}")
            continue
        v = validators.get(m.schema_id)
        if v is None:
            errors.append(f"{m.topic}: schema id {m.schema_id} not in the file")
            continue
        for err in v.iter_errors(m.data):
            errors.append(f"{m.topic} seq {m.sequence}: {err.message} at {list(err.path)}")
            break
        if len(errors) >= limit:
            break
    return errors


def dotted_keys(value: Any, path: str = "") -> list[str]:
    """Every JSON key (at any depth) that contains a '.'."""
    found: list[str] = []
    if isinstance(value, dict):
        for key, item in value.items():
            if "." in key:
                found.append(f"{path}/{key}")
            found.extend(dotted_keys(item, f"{path}/{key}"))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            found.extend(dotted_keys(item, f"{path}[{i}]"))
    return found


TIME_KEYS = ("timestamp", "lifetime")


def bad_time_fields(value: Any, path: str = "") -> list[str]:
    """Foxglove time/duration fields that are not ``{sec: int, nsec: int 0..999999999}``."""
    found: list[str] = []
    if isinstance(value, dict):
        for key, item in value.items():
            here = f"{path}/{key}"
            if key in TIME_KEYS:
                ok = (
                    isinstance(item, dict) and set(item) == {"sec", "nsec"}
                    and all(type(item[k]) is int for k in ("sec", "nsec"))
                    and 0 <= item["nsec"] <= 999_999_999
                    and (key != "timestamp" or item["sec"] >= 0)
                )
                if not ok:
                    found.append(f"{here} = {item!r}")
            else:
                found.extend(bad_time_fields(item, here))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            found.extend(bad_time_fields(item, f"{path}[{i}]"))
    return found


def sequence_gaps(messages: list[RawMessage]) -> dict[str, str]:
    """Channels whose sequence numbers (in file order) are not exactly 1..n."""
    per: dict[str, list[int]] = {}
    for m in messages:
        per.setdefault(m.topic, []).append(m.sequence)
    bad = {}
    for topic, seqs in per.items():
        if sorted(seqs) != list(range(1, len(seqs) + 1)):
            missing = sorted(set(range(1, max(seqs) + 1)) - set(seqs))[:5]
            bad[topic] = f"n={len(seqs)} max={max(seqs)} missing {missing}"
    return bad


def child_command(script: str, *args: object) -> list[str]:
    """``python -c`` a script that can import ``tests.recording.util``."""
    prelude = f"import sys\nsys.path.insert(0, {str(ROOT)!r})\n"
    return [sys.executable, "-c", prelude + script, *map(str, args)]
