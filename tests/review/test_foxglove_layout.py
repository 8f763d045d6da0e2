"""docs/foxglove-layout.json: every panel names a recorded topic and every plotted field is in
that topic's schema, so a renamed field breaks this test, not the team's field-day layout."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from groundstation.link.log_plan import FLIGHT_NEEDS
from groundstation.recording import topics as content
from groundstation.recording.schemas import SCHEMAS, TOPICS

LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json"


def _layout() -> dict[str, Any]:
    return json.loads(LAYOUT.read_text())


def _leaves(node: Any) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _leaves(node["first"]) + _leaves(node["second"])


def _field_exists(schema: dict[str, Any], fields: list[str]) -> bool:
    for name in fields:
        props = schema.get("properties", {})
        if name in props:
            schema = props[name]
        elif isinstance(schema.get("additionalProperties"), dict):
            schema = schema["additionalProperties"]  # /controller/state.channels.<axis>
        else:
            return False
    return schema.get("type") in ("number", "integer", "boolean", "string")


def _paths() -> list[str]:
    out = []
    for config in _layout()["configById"].values():
        out += [p["value"] for p in config.get("paths", [])]
        out += [config[k] for k in ("topicToRender", "topicPath") if k in config]
        out += list(config.get("topics", {}))
    return out


def test_the_layout_tree_shows_every_panel_once() -> None:
    layout = _layout()
    leaves = _leaves(layout["layout"])
    assert sorted(leaves) == sorted(layout["configById"])
    kinds = {key.split("!")[0] for key in leaves}
    assert {"3D", "Plot", "Log", "StateTransitions"} <= kinds


@pytest.mark.parametrize("path", _paths())
def test_every_path_is_a_recorded_topic_and_field(path: str) -> None:
    topic, _, rest = path.partition(".")
    if topic in content.CONTENT_TOPICS:  # telemetry: a flight variable of that content
        assert rest in {n.name for n in FLIGHT_NEEDS} and content.topic_of(rest) == topic, path
        return
    assert topic in TOPICS, f"{topic} is not a recorded topic (schemas.TOPICS)"
    if rest:
        assert _field_exists(SCHEMAS[TOPICS[topic]], rest.split(".")), f"{path}: no such field"
