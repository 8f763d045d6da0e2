"""Viewer compatibility. Foxglove: every ``foxglove.*`` schema we register has exactly the
fields of Foxglove's published definition (``foxglove_schemas_protobuf``), all required, of
the matching JSON types, with times as ``{sec, nsec}`` objects. PlotJuggler: every channel has
a schema (a non-zero schema id present in the file) and the file carries Statistics."""

from __future__ import annotations

import copy
import importlib
from pathlib import Path
from typing import Any

import orjson
import pytest
from google.protobuf.descriptor import Descriptor, FieldDescriptor

from groundstation.recording import FlightLog, Recorder
from groundstation.recording.schemas import SCHEMAS, TOPICS
from tests.recording.util import (
    BLOCK_TOPICS,
    RECORDER_TOPIC,
    declare_log_blocks,
    emit,
    read_raw,
)

FOXGLOVE_NAMES = ("PoseInFrame", "FrameTransform", "Log", "Pose", "Vector3", "Quaternion")
"""The well-known types written as JSON; ``foxglove.SceneUpdate`` is protobuf, its schema
Foxglove's SDK's own (checked against the published one below)."""
PLACEHOLDER: dict[str, Any] = {"type": "object"}
"""Primitive kinds we never draw (arrows, cylinders, triangles, texts, models): their arrays
are always empty, so their items are left as any object."""

_FD = FieldDescriptor
JSON_TYPE = {
    _FD.TYPE_DOUBLE: "number", _FD.TYPE_FLOAT: "number", _FD.TYPE_BOOL: "boolean",
    _FD.TYPE_STRING: "string", _FD.TYPE_BYTES: "string",
    **dict.fromkeys((_FD.TYPE_INT32, _FD.TYPE_INT64, _FD.TYPE_UINT32, _FD.TYPE_UINT64,
                     _FD.TYPE_FIXED32, _FD.TYPE_FIXED64, _FD.TYPE_SINT32, _FD.TYPE_SINT64,
                     _FD.TYPE_SFIXED32, _FD.TYPE_SFIXED64), "integer"),
}


def descriptor(name: str) -> Descriptor:
    module = importlib.import_module(f"foxglove_schemas_protobuf.{name}_pb2")
    return getattr(module, name).DESCRIPTOR


def titled(schema: Any, found: dict[str, list[Any]] | None = None) -> dict[str, list[Any]]:
    """Every sub-schema with a title, at any depth, by title."""
    found = {} if found is None else found
    if isinstance(schema, dict):
        if isinstance(schema.get("title"), str):
            found.setdefault(schema["title"], []).append(schema)
        for value in schema.values():
            titled(value, found)
    elif isinstance(schema, list):
        for value in schema:
            titled(value, found)
    return found


JSON_SCHEMAS = {k: v for k, v in SCHEMAS.items() if isinstance(v, dict)}
ALL_TITLED = titled(JSON_SCHEMAS)


def mismatches(schema: dict[str, Any], desc: Descriptor, where: str) -> list[str]:
    """Differences between one JSON schema and Foxglove's definition, recursively."""
    out: list[str] = []
    names = [f.name for f in desc.fields]
    if schema.get("type") != "object":
        out.append(f"{where}: type {schema.get('type')!r}, not object")
    if list(schema.get("properties", {})) != names:
        out.append(f"{where}: fields {list(schema.get('properties', {}))} != {names}")
    if sorted(schema.get("required", [])) != sorted(names):
        out.append(f"{where}: required {schema.get('required')} != all of {names}")
    for f in desc.fields:
        prop = schema.get("properties", {}).get(f.name)
        if prop is None:
            continue
        here = f"{where}.{f.name}"
        if f.is_repeated:
            if prop.get("type") != "array":
                out.append(f"{here}: repeated field is {prop.get('type')!r}, not array")
                continue
            prop = prop["items"]
        out.extend(field_mismatches(prop, f, here))
    return out


def field_mismatches(prop: dict[str, Any], f: FieldDescriptor, here: str) -> list[str]:
    if f.type == _FD.TYPE_MESSAGE:
        full = f.message_type.full_name
        if full in ("google.protobuf.Timestamp", "google.protobuf.Duration"):
            return time_mismatches(prop, here, signed=full.endswith("Duration"))
        if prop == PLACEHOLDER and f.is_repeated:
            return []
        problems = [] if prop.get("title") == full else [f"{here}: title {prop.get('title')!r}"]
        return problems + mismatches(prop, f.message_type, here)
    if f.type == _FD.TYPE_ENUM:
        values = sorted(v.number for v in f.enum_type.values)
        if prop.get("type") != "integer" or sorted(prop.get("enum", [])) != values:
            return [f"{here}: enum {prop} != integer {values}"]
        return []
    if prop.get("type") != JSON_TYPE[f.type]:
        return [f"{here}: {prop.get('type')!r} != {JSON_TYPE[f.type]!r}"]
    return []


def time_mismatches(prop: dict[str, Any], here: str, signed: bool) -> list[str]:
    props = prop.get("properties", {})
    ok = (
        prop.get("type") == "object" and set(props) == {"sec", "nsec"}
        and sorted(prop.get("required", [])) == ["nsec", "sec"]
        and props["sec"].get("type") == "integer" and props["nsec"].get("type") == "integer"
        and props["nsec"].get("minimum") == 0 and props["nsec"].get("maximum") == 999_999_999
        and (signed or props["sec"].get("minimum") == 0)
    )
    return [] if ok else [f"{here}: time is {prop}, not an object {{sec, nsec}}"]


def test_every_listed_foxglove_type_is_defined_once_and_used():
    names = {f"foxglove.{n}" for n in FOXGLOVE_NAMES}
    assert {t for t in ALL_TITLED if t.startswith("foxglove.")} == names
    used = {name for name in TOPICS.values() if name.startswith("foxglove.")}
    assert used == {"foxglove.PoseInFrame", "foxglove.FrameTransform", "foxglove.Log",
                    "foxglove.SceneUpdate"}
    assert all(JSON_SCHEMAS[name]["title"] == name for name in used - {"foxglove.SceneUpdate"})


def test_the_scene_schema_is_the_published_scene_update():
    """The SDK's FileDescriptorSet declares the same SceneUpdate as foxglove_schemas_protobuf."""
    from google.protobuf import descriptor_pb2

    from groundstation.recording.scene import schema

    name, encoding, data = schema()
    assert (name, encoding) == ("foxglove.SceneUpdate", "protobuf")
    files = {f.name: f for f in descriptor_pb2.FileDescriptorSet.FromString(data).file}
    ours = next(m for f in files.values() for m in f.message_type if m.name == "SceneUpdate")
    published = descriptor_pb2.DescriptorProto()
    descriptor("SceneUpdate").CopyToProto(published)
    assert [(f.name, f.number, f.type_name.lstrip(".")) for f in ours.field] == [
        (f.name, f.number, f.type_name.lstrip(".")) for f in published.field]


@pytest.mark.parametrize("name", FOXGLOVE_NAMES)
def test_foxglove_schema_matches_the_published_definition(name: str):
    desc = descriptor(name)
    assert desc.full_name == f"foxglove.{name}"
    variants = ALL_TITLED[f"foxglove.{name}"]
    # the same type may appear at several places in the tree: every copy must match
    problems = [p for schema in variants for p in mismatches(schema, desc, f"foxglove.{name}")]
    assert problems == []


def test_timestamps_in_every_schema_are_sec_nsec_objects():
    """Not only Foxglove's: any property named timestamp or lifetime anywhere."""
    problems: list[str] = []

    def walk(schema: Any, where: str) -> None:
        if isinstance(schema, dict):
            for key, prop in schema.get("properties", {}).items():
                if key in ("timestamp", "lifetime"):
                    problems.extend(time_mismatches(prop, f"{where}.{key}", key == "lifetime"))
                walk(prop, f"{where}.{key}")
            for key in ("items", "additionalProperties"):
                if isinstance(schema.get(key), dict):
                    walk(schema[key], f"{where}[{key}]")

    for name, schema in JSON_SCHEMAS.items():
        walk(schema, name)
    assert problems == []


@pytest.fixture(scope="module")
def small_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    rec = Recorder(tmp_path_factory.mktemp("compat"), "compat")
    rec.start()
    declare_log_blocks(rec)
    t0 = rec.timebase.now_ns()
    for k in range(1000):  # one second of the mix: every topic at least once
        assert emit(rec, k, t0 + k * 1_000_000)
    final = rec.close()
    assert final is not None
    return final


def test_plotjuggler_every_channel_has_a_schema_and_statistics_are_present(small_recording):
    summary, _ = read_raw(small_recording)
    assert summary.statistics is not None
    assert summary.statistics.channel_count == len(summary.channels)
    assert summary.statistics.message_count > 0
    counts = summary.statistics.channel_message_counts
    for cid, ch in summary.channels.items():
        assert ch.schema_id != 0, ch.topic
        assert ch.schema_id in summary.schemas, ch.topic
        assert counts.get(cid, 0) > 0, ch.topic
    with FlightLog(small_recording) as log:
        assert set(log.topics()) == set(TOPICS) | set(BLOCK_TOPICS)
        assert log.message_counts()[RECORDER_TOPIC] >= 1


def test_schema_record_names_are_the_schema_titles(small_recording):
    """Foxglove recognises its types by the schema record's name (= the JSON ``title``)."""
    summary, _ = read_raw(small_recording)
    for schema in summary.schemas.values():
        if schema.encoding == "protobuf":
            assert schema.name == "foxglove.SceneUpdate"
            continue
        assert schema.encoding == "jsonschema"
        assert orjson.loads(schema.data)["title"] == schema.name


def test_the_comparison_catches_wrong_schemas():
    """The checker itself: a missing field, an optional field, a ns-integer time, a wrong enum
    and a wrong nested type are each reported."""
    good = SCHEMAS["foxglove.PoseInFrame"]
    desc = descriptor("PoseInFrame")
    assert mismatches(good, desc, "p") == []
    missing = copy.deepcopy(good)
    del missing["properties"]["frame_id"]
    optional = copy.deepcopy(good)
    optional["required"].remove("pose")
    ns_time = copy.deepcopy(good)
    ns_time["properties"]["timestamp"] = {"type": "integer"}
    nested = copy.deepcopy(good)
    nested["properties"]["pose"]["properties"]["orientation"]["properties"]["w"] = {
        "type": "string"}
    for bad in (missing, optional, ns_time, nested):
        assert mismatches(bad, desc, "p") != []
    log = copy.deepcopy(SCHEMAS["foxglove.Log"])
    log["properties"]["level"]["enum"] = [0, 1, 2, 3, 4]
    assert mismatches(log, descriptor("Log"), "log") != []
