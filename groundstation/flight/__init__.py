"""One flight: the FlightSession (connect, preflight, control loop, e-stop, failsafes,
recording) and the process that runs it (docs/architecture.md).

Nothing here imports Textual; the TUI and the headless runner are faces on
:class:`FlightProcess`. The names below load on first use: a parent that only starts a flight
process (``groundstation fly``) must not pay for cflib, the controllers and the session it
will never run itself.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from groundstation.errors import FlightError
    from groundstation.flight.api import fly
    from groundstation.flight.process import FlightProcess
    from groundstation.flight.session import FlightOptions, FlightSession
    from groundstation.flight.status import FlightResult, FlightStatus, StepReport

_WHERE = {
    "FlightError": "groundstation.errors",
    "FlightOptions": "groundstation.flight.session",
    "FlightProcess": "groundstation.flight.process",
    "FlightResult": "groundstation.flight.status",
    "FlightSession": "groundstation.flight.session",
    "FlightStatus": "groundstation.flight.status",
    "StepReport": "groundstation.flight.status",
    "fly": "groundstation.flight.api",
}

__all__ = [
    "FlightError",
    "FlightOptions",
    "FlightProcess",
    "FlightResult",
    "FlightSession",
    "FlightStatus",
    "StepReport",
    "fly",
]


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
