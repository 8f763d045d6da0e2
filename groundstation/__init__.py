"""groundstation: fly a Crazyflie 2.1 to a vertical wall and make it perch.

``groundstation.fly(mission, uri=..., speed=..., seed=...)`` flies a mission from a script
and returns a :class:`FlightResult`; the flight machinery lives in
:mod:`groundstation.flight`. Importing this package stays cheap: the flight stack (cflib,
the simulator) loads on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:
    from groundstation.flight import FlightResult

__all__ = ["FlightResult", "__version__", "fly"]


def fly(*args: Any, **kwargs: Any) -> FlightResult:
    """Fly a mission; see :func:`groundstation.flight.api.fly`."""
    from groundstation.flight.api import fly as _fly

    return _fly(*args, **kwargs)


def __getattr__(name: str) -> Any:
    if name == "FlightResult":
        from groundstation.flight import FlightResult

        return FlightResult
    raise AttributeError(name)
