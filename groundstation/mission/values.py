"""The value types of a mission file, and how a wrong value is named.

Numbers are strict (no ``"1.5"`` strings, no booleans) and finite; a vector has its length
checked first, so one message says what is wrong; a key that a file may leave out may not be
written as null (:func:`not_null`). The custom errors raised here carry the words of
``groundstation check`` (``must be a list of 3 numbers, got 2 items``), which
:mod:`groundstation.mission.messages` prefixes with the key path.
"""

from __future__ import annotations

import difflib
import math
from typing import Annotated, Any

from pydantic import AfterValidator, BeforeValidator, Field, ValidationInfo
from pydantic_core import PydanticCustomError

FRICTION_PROFILES = {"rubber": 0.8, "plastic": 0.35, "wet": 0.3}
"""Static friction μ_s of the named world profiles (docs/perch-physics.md, the friction
window)."""




def describe(value: Any) -> str:
    """How a wrong value is named in a message: ``null``, ``true``, ``'text'``, ``2.5``,
    ``a list``..."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f"'{value}'" if len(value) <= 40 else f"'{value[:37]}...'"
    if isinstance(value, int | float):
        return f"{value:g}" if not isinstance(value, int) or abs(value) < 10**15 else "a huge int"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list | tuple):
        return "a list"
    return f"a {type(value).__name__}"


def _from_file(info: ValidationInfo) -> bool:
    return bool(info.context and info.context.get("file"))


def not_null(expected: str) -> BeforeValidator:
    """Null is not a value of this key in a file (leave the key out instead); code may pass
    None for "absent"."""

    def check(value: Any, info: ValidationInfo) -> Any:
        if value is None and _from_file(info):
            raise PydanticCustomError("null_value", "must be {expected}, got null",
                                      {"expected": expected})
        return value

    return BeforeValidator(check)


def shape(n: int) -> BeforeValidator:
    """A fixed-length list of numbers: the length first, so one message says what is wrong."""

    def check(value: Any) -> Any:
        if isinstance(value, list | tuple) and len(value) == n:
            return value
        got = f"{len(value)} items" if isinstance(value, list | tuple) else describe(value)
        raise PydanticCustomError("vector_shape", "must be a list of {n} numbers, got {got}",
                                  {"n": n, "got": got})

    return BeforeValidator(check)


def _ordered(value: Any) -> Any:
    if isinstance(value, tuple) and not value[0] < value[1]:
        raise PydanticCustomError("interval_order",
                                  "must be [min, max] with min < max, got [{lo}, {hi}]",
                                  {"lo": f"{value[0]:g}", "hi": f"{value[1]:g}"})
    return value


def friction_value(value: Any) -> Any:
    """A profile name or a number μ_s ≥ 0, with the messages of both."""
    names = tuple(FRICTION_PROFILES)
    if isinstance(value, list | tuple | dict):
        raise PydanticCustomError("friction_type", "must be {expected} or a number, got {got}",
                                  {"expected": ", ".join(names), "got": describe(value)})
    if isinstance(value, str):
        if value in names:
            return value
        raise PydanticCustomError(
            "friction_name", ": unknown friction '{value}' (expected {expected} or a number "
            "μ_s){hint}", {"value": value, "expected": ", ".join(names),
                           "hint": did_you_mean(value, names)})
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise PydanticCustomError("number_type", "must be a number, got {got}",
                                  {"got": describe(value)})
    try:
        mu = float(value)
    except OverflowError:
        mu = math.inf
    if not math.isfinite(mu):
        raise PydanticCustomError("finite_value", "must be a finite number, got {got}",
                                  {"got": describe(mu)})
    if mu < 0.0:
        raise PydanticCustomError("friction_bound", "must be >= 0, got {got}",
                                  {"got": f"{mu:.4g}"})
    return mu


def did_you_mean(word: str, options: tuple[str, ...] | list[str]) -> str:
    """`` (did you mean 'x'?)`` when one option is close, else nothing."""
    close = difflib.get_close_matches(word, options, n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


Real = Annotated[float, Field(strict=True, allow_inf_nan=False)]
"""A finite number (an integer is one too), metres, seconds... by the key's suffix."""
Positive = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0)]
NonNegative = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0)]
Pitch = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0, lt=math.pi / 2)]
"""A pitch, rad: > 0 is nose toward the wall; the tumble limit is a check (60°)."""
Vec3 = Annotated[tuple[Real, Real, Real], shape(3)]
Side = Annotated[tuple[Real, Real], shape(2), AfterValidator(_ordered)]
"""One side of the geofence: [min, max] with min < max."""
NUMBER = not_null("a number")
"""Null is not a number here."""
