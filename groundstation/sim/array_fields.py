"""Named float fields over one slot of a numpy array that compiled code shares with Python.

The compiled inner loop works on flat arrays; Python reads and writes the same numbers by name
(``physics.px``, ``controller.roll_des``) through these properties.
"""

from __future__ import annotations

from typing import Any


def array_field(array_attr: str, index: int, doc: str) -> property:
    """A float property backed by ``getattr(self, array_attr)[index]``."""

    def get(self: Any) -> float:
        return getattr(self, array_attr).item(index)

    def set_(self: Any, value: float) -> None:
        getattr(self, array_attr)[index] = value

    return property(get, set_, doc=doc)
