"""``missions/schema.json``: the JSON Schema editors use for completion, generated from the
models of :mod:`groundstation.mission.model`.

Pydantic's schema of :class:`~groundstation.mission.model.Mission` is reshaped into the file's
form: every ``$ref`` inlined (one self-contained tree, as editors show it), no generated
titles, a step item written ``{kind: {parameters}}`` (``oneOf`` its kinds), and a key that a
file may leave out but not set to null shown without the null. The committed file is tested
to equal :func:`json_schema_text`; regenerate it with
``uv run python -m groundstation.mission.schema``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from pydantic.json_schema import GenerateJsonSchema

from groundstation.mission.model import STEP_TYPES, Mission, file_keys

_NULLABLE = {("world", "wall_x_m")}
"""Keys where null means something (no wall): the only ones that keep ``null``."""


class _FileSchema(GenerateJsonSchema):
    def field_title_should_be_set(self, schema: Any) -> bool:
        return False


def _inline(node: Any, defs: dict[str, Any]) -> Any:
    if isinstance(node, dict):
        if "$ref" in node:
            target = _inline(defs[node["$ref"].rsplit("/", 1)[-1]], defs)
            rest = {k: _inline(v, defs) for k, v in node.items() if k != "$ref"}
            return {**target, **rest}
        return {k: _inline(v, defs) for k, v in node.items() if k != "title"}
    if isinstance(node, list):
        return [_inline(v, defs) for v in node]
    return node


def _drop_null(node: Any, path: tuple[str, ...] = ()) -> Any:
    """``anyOf: [X, {type: null}]`` → X, except where null is a value (:data:`_NULLABLE`)."""
    if isinstance(node, list):
        return [_drop_null(v, path) for v in node]
    if not isinstance(node, dict):
        return node
    any_of = node.get("anyOf")
    if path[-2:] not in _NULLABLE and isinstance(any_of, list) and len(any_of) == 2 \
            and {"type": "null"} in any_of:
        inner = next(v for v in any_of if v != {"type": "null"})
        node = {**inner, **{k: v for k, v in node.items() if k != "anyOf"}}
        if node.get("default", "absent") is None:
            node.pop("default")
    out = {}
    for k, v in node.items():
        if k == "properties":
            out[k] = {name: _drop_null(sub, (*path, name)) for name, sub in v.items()}
        else:
            out[k] = _drop_null(v, path)
    if out.get("default", "absent") is None and path[-2:] not in _NULLABLE:
        out.pop("default")
    return out


def _step_items() -> dict[str, Any]:
    """A step item: exactly one of ``{takeoff: {...}}``, ``{hover: {...}}``..."""
    variants = []
    for kind, model in STEP_TYPES.items():
        params = model.model_json_schema(schema_generator=_FileSchema)
        params = _drop_null(_inline(params, params.pop("$defs", {})))
        params["properties"] = {k: params["properties"][k] for k in file_keys(model)}
        variants.append({"type": "object", "properties": {str(kind): params},
                         "required": [str(kind)], "additionalProperties": False})
    return {"oneOf": variants}


def json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a mission file."""
    body = Mission.model_json_schema(schema_generator=_FileSchema)
    defs = body.pop("$defs", {})
    body = _drop_null(_inline(body, defs))
    body["properties"]["steps"] = {**body["properties"]["steps"], "items": _step_items()}
    body.pop("title", None)
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "groundstation mission",
        **body,
    }


def json_schema_text() -> str:
    """The committed form of ``missions/schema.json`` (stable order, trailing newline)."""
    return json.dumps(json_schema(), indent=2, ensure_ascii=False) + "\n"


def write_schema(path: str | Path = "missions/schema.json") -> None:
    """Regenerate the committed schema: ``uv run python -m groundstation.mission.schema``."""
    Path(path).write_text(json_schema_text(), encoding="utf-8")


if __name__ == "__main__":
    write_schema()
