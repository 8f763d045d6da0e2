"""The base of the controller configuration's sections and the wording of their errors.

Every section of the ``controller:`` mapping (:mod:`controllers.config`) is a strict, frozen
pydantic model; :func:`validated` turns pydantic's first complaint into ``<key path> must ...``
/ ``<key path> is not a known key (expected one of: ...)``, the text ``groundstation check``
prints.
"""

from __future__ import annotations

import typing
from collections.abc import Iterable, Mapping
from enum import Enum
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError


class ConfigError(ValueError):
    """A bad ``controller:`` section; the message starts with the offending key path."""


class Section(BaseModel):
    """One group of keys: frozen, no unknown keys, strict types, finite numbers."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)


_GROUPS = ("network", "channels")
"""Fields that hold models, not values: not keys of the flat section they sit in."""


def keys(cls: type[Section]) -> tuple[str, ...]:
    """The value keys of a section, in their documented order."""
    return tuple(name for name in cls.model_fields if name not in _GROUPS)


def describe(value: Any) -> str:
    return repr(value) if not isinstance(value, str) else f"'{value}'"


def unknown(path: str, key: str, allowed: Iterable[str]) -> ConfigError:
    return ConfigError(f"{path}.{key} is not a known key (expected one of: {', '.join(allowed)})")


def _annotation(cls: type[Section], key: str) -> Any:
    """The field's type without its ``| None``."""
    hint = cls.model_fields[key].annotation
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    return args[0] if args else hint


_TYPE_TEXT = {
    "bool_type": "must be true or false",
    "int_type": "must be an integer",
    "float_type": "must be a number",
    "string_type": "must be a string",
}
_BOUND_TEXT = {
    "greater_than": ("gt", ">"),
    "greater_than_equal": ("ge", ">="),
    "less_than": ("lt", "<"),
    "less_than_equal": ("le", "<="),
}


def _message(cls: type[Section], error: Mapping[str, Any], path: str) -> ConfigError:
    """One pydantic complaint about key ``error["loc"][0]`` of ``cls``, worded as ours."""
    key = str(error["loc"][0])
    where = f"{path}.{key}"
    kind = error["type"]
    value = error["input"]
    if kind == "extra_forbidden":
        return unknown(path, key, keys(cls))
    if kind in _TYPE_TEXT:
        return ConfigError(f"{where} {_TYPE_TEXT[kind]}, got {describe(value)}")
    if kind == "finite_number":
        return ConfigError(f"{where} must be finite, got {value!r}")
    if kind == "enum":
        if not isinstance(value, str):
            return ConfigError(f"{where} must be a string, got {describe(value)}")
        choices: type[Enum] = _annotation(cls, key)
        names = ", ".join(str(c.value) for c in choices)
        return ConfigError(f"{where} must be one of {names}, got {describe(value)}")
    if kind in _BOUND_TEXT:
        rule, text = _BOUND_TEXT[kind]
        if _annotation(cls, key) is float:
            value = float(value)
        return ConfigError(f"{where} must be {text} {error['ctx'][rule]:g}, got {value!r}")
    return ConfigError(f"{where}: {error['msg']}")  # not reached by the models above


_S = TypeVar("_S", bound=Section)


def validated(cls: type[_S], values: Mapping[str, Any], path: str,
               given: Iterable[str] = ()) -> _S:
    """``cls`` from ``values``; a failure names the first bad key in the order ``given`` (the
    user's keys, as written), so that the message is the one a reader meets first."""
    try:
        return cls.model_validate(values)
    except ValidationError as exc:
        order = {k: i for i, k in enumerate(given)}
        errors = sorted(exc.errors(), key=lambda e: order.get(e["loc"][0], len(order)))
        raise _message(cls, errors[0], path) from None


def updated(base: _S, data: Mapping[str, Any], path: str) -> _S:
    """``base`` with the value keys named in ``data`` replaced after validation."""
    if not data:
        return base
    return validated(type(base), {**dict(base), **data}, path, data)
