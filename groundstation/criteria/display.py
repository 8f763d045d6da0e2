"""The criteria and the flight's figures in a pilot's units, the same in every summary (the
flight's, the review's, the comparison's): lengths in cm, angles in degrees, times in s.

The records keep SI units (m, rad, s: :class:`~groundstation.criteria.criterion.Unit`);
only the text converts. A criterion reads ``height error 1.9 cm ≤ 5 cm ✓``: its label
(:attr:`~groundstation.criteria.criterion.Criterion.label`), the value, the rule's direction
(:class:`~groundstation.criteria.criterion.Op`), the limit and the verdict.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from groundstation.criteria.criterion import Criterion, Op, Unit


@dataclass(frozen=True, slots=True)
class Shown:
    """How a quantity recorded in an SI unit is shown: times ``factor``, in ``unit``, with
    ``decimals`` decimals (``space``: a space between number and unit)."""

    factor: float
    unit: str
    decimals: int
    space: bool = True

    def __call__(self, value: float | None, signed: bool = False) -> str:
        """``value`` (in the SI unit) as text, e.g. ``1.9 cm``; ``-`` for None or NaN."""
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return "-"
        sign = "+" if signed else ""
        number = f"{value * self.factor:{sign}.{self.decimals}f}".replace("-", "−")
        return f"{number}{' ' if self.space else ''}{self.unit}"

    def limit(self, value: float) -> str:
        """A limit, without trailing zeros: ``5 cm``, ``5.7°``, ``5 s``."""
        number = f"{round(value * self.factor, self.decimals):g}"
        return f"{number}{' ' if self.space else ''}{self.unit}"


CM = Shown(100.0, "cm", 1)
DEG = Shown(180.0 / math.pi, "°", 1, space=False)
SECONDS = Shown(1.0, "s", 2)

SHOWN: dict[str, Shown] = {Unit.M: CM, Unit.RAD: DEG, Unit.S: SECONDS}
"""The display of each recorded unit."""


def shown(unit: str) -> Shown:
    """The display of ``unit`` (an unknown unit: as recorded, 4 significant digits)."""
    return SHOWN.get(unit, Shown(1.0, unit, 4, space=bool(unit)))


def label(name: str) -> str:
    """A criterion's label (:attr:`Criterion.label`); an unknown name as it is."""
    try:
        return Criterion(name).label
    except ValueError:
        return name


def criterion_text(name: str, rec: Mapping[str, Any]) -> str:
    """One criterion's record (``CriterionResult.as_dict()``) as ``height error 1.9 cm ≤ 5
    cm ✓`` (✗ when it failed; a pass that needed its slack says so)."""
    show = shown(str(rec.get("unit", "")))
    op = Op(rec.get("op", Op.LE))
    value, limit, slack = rec["value"], rec["limit"], float(rec.get("slack", 0.0) or 0.0)
    text = f"{label(name)} {show(value)} {op} {show.limit(limit)} {'✓' if rec['ok'] else '✗'}"
    if rec["ok"] and slack and not op.holds(value, limit):
        text += f" (within its {show.limit(slack)} slack)"
    return text
