"""Pydantic's validation errors in the words of ``groundstation check``.

Each error of a :class:`pydantic.ValidationError` has a ``type`` (``greater_than``,
``extra_forbidden``, ``missing``, ``enum``...), a ``loc`` (the key path) and the ``input``. This
module turns one into an :class:`Issue`: the full key path, which node of that path the
message is about (the key, the value, or the mapping that lacks a key) and the text, e.g.
``steps[1].hover.duration_s must be >= 0, got -1.5``. The texts are the project's, not
pydantic's: they name the key path and the value, and suggest the key meant.
"""

from __future__ import annotations

import difflib
import re
import types
import typing
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel

from groundstation.mission.model import file_keys
from groundstation.mission.values import describe, did_you_mean
from groundstation.mission.yaml_source import Loc, path_text

At = Literal["key", "value", "owner", "params", "controller"]
"""Which node a message points at: the key, its value, the mapping a missing key belongs in
(the key that holds it; a list item or a step's parameters themselves), a step's parameters
(their mapping, or the kind's key when they are empty), or the node a ``controller.a.b``
message names."""

_BOUNDS = {"greater_than": (">", "gt"), "greater_than_equal": (">=", "ge"),
           "less_than": ("<", "lt"), "less_than_equal": ("<=", "le")}


@dataclass(frozen=True)
class Issue:
    """One problem before it has a position: the key path, the node it points at, the text."""

    loc: Loc
    at: At
    message: str


def suggest(word: str, options: tuple[str, ...] | list[str]) -> str:
    """`` (did you mean 'x'?)``, else `` (expected one of: a, b, c)``."""
    return did_you_mean(word, options) or f" (expected one of: {', '.join(options)})"


def close_match(word: str, options: tuple[str, ...]) -> str | None:
    close = difflib.get_close_matches(word, options, n=1, cutoff=0.6)
    return close[0] if close else None


def inside(loc: Loc) -> str:
    """``in steps[1].hover`` or ``at the top level``."""
    return f"in {path_text(loc)}" if loc else "at the top level"


def mapping_name(loc: Loc) -> str:
    return path_text(loc) or "the mission"


def _model_of(annotation: Any) -> Any:
    """The record type an annotation holds (through Annotated, X | None, tuple[X, ...])."""
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _model_of(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType, tuple):
        for arg in typing.get_args(annotation):
            found = _model_of(arg)
            if found is not None:
                return found
        return None
    return annotation if isinstance(annotation, type) and issubclass(annotation, BaseModel) \
        else None


def model_at(model: type[BaseModel], loc: Loc) -> type[BaseModel] | None:
    """The record a key path leads to from ``model`` (None past the records)."""
    current: Any = model
    for part in loc:
        if isinstance(part, int):
            continue  # an item of tuple[X, ...]: _model_of already chose X
        if current is None or part not in current.model_fields:
            return None
        current = _model_of(current.model_fields[part].annotation)
    return current


def _number_text(bound: Any, value: Any) -> tuple[str, str]:
    """(limit, shown) as the messages print them: integers as written, else 4 digits."""
    integer = isinstance(bound, int) and not isinstance(bound, bool)
    limit = f"{bound}" if integer else f"{bound:.4g}"
    shown = f"{value}" if integer and len(str(value)) < 16 else f"{float(value):.4g}"
    return limit, shown


def _overflows(value: Any) -> bool:
    if isinstance(value, int) and not isinstance(value, bool):
        try:
            float(value)
        except OverflowError:
            return True
    return False


def tail(error: Any) -> str | None:
    """What follows the key path in the message of one value error (None: not a value
    error this module words)."""
    kind, value, ctx = error["type"], error.get("input"), error.get("ctx") or {}
    if _overflows(value) and kind in ("float_type", "int_type", *_BOUNDS):
        return "must be a finite number, got inf"
    if kind in _BOUNDS:
        op, key = _BOUNDS[kind]
        limit, shown = _number_text(ctx[key], value)
        return f"must be {op} {limit}, got {shown}"
    if kind == "finite_number":
        return f"must be a finite number, got {describe(float(value))}"
    if kind == "float_type":
        return f"must be a number, got {describe(value)}"
    if kind == "int_type":
        return f"must be an integer, got {describe(value)}"
    if kind == "string_type":
        return f"must be a string, got {describe(value)}"
    if kind == "bool_type":
        return f"must be true or false, got {describe(value)}"
    if kind in ("enum", "literal_error"):
        choices = re.findall(r"'([^']*)'", str(ctx.get("expected", "")))
        if isinstance(value, str):
            return (f"must be one of {', '.join(choices)}, got '{value}'"
                    f"{did_you_mean(value, choices)}")
        return f"must be one of {', '.join(choices)}, got {describe(value)}"
    if kind == "tuple_type":
        return f"must be a list, got {describe(value)}"
    if kind == "too_short":
        if isinstance(value, list | tuple) and len(value) >= ctx.get("min_length", 0):
            return None  # items failed: they say why
        return f"must have at least {ctx.get('min_length')} item(s)"
    if kind in ("null_value", "vector_shape", "interval_order", "friction_type",
                "friction_name", "number_type", "finite_value", "friction_bound"):
        return str(error["msg"])
    return f"is not valid: {error['msg']}"


def translate(errors: list[Any], model: type[BaseModel], base: Loc = ()) -> list[Issue]:
    """The issues of one validation of ``model`` whose input sits at ``base`` in the file."""
    out: list[Issue] = []
    suggested: dict[Loc, set[str]] = {}
    for e in errors:
        if e["type"] == "extra_forbidden":
            parent = tuple(e["loc"][:-1])
            record = model_at(model, parent)
            names = file_keys(record) if record is not None else ()
            key = str(e["loc"][-1])
            out.append(Issue((*base, *e["loc"]), "key",
                             f"unknown key '{key}' {inside((*base, *parent))}"
                             f"{suggest(key, names)}"))
            if (close := close_match(key, names)) is not None:
                suggested.setdefault(parent, set()).add(close)
    for e in errors:
        loc = (*base, *e["loc"])
        if e["type"] == "extra_forbidden":
            continue
        if e["type"] == "missing":
            parent = tuple(e["loc"][:-1])
            if e["loc"][-1] not in suggested.get(parent, set()):
                out.append(Issue(loc, "owner", f"missing required key '{e['loc'][-1]}' "
                                               f"{inside((*base, *parent))}"))
        elif e["type"] in ("model_type", "model_attributes_type", "dict_type"):
            out.append(Issue(loc, "value", f"{mapping_name(loc)} must be a mapping, got "
                                           f"{describe(e.get('input'))}"))
        elif e["type"] == "controller":
            out.append(Issue(loc, "controller", str(e["ctx"]["message"])))
        elif (text := tail(e)) is not None:
            sep = "" if text.startswith(":") else " "
            out.append(Issue(loc, "value", f"{path_text(loc)}{sep}{text}"))
    return out
