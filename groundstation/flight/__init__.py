"""One flight: the FlightSession (connect, preflight, control loop, e-stop, failsafes,
recording) and the process that runs it (docs/architecture.md).

Nothing here imports Textual; the TUI and the headless runner are faces on
:class:`FlightProcess`.
"""

from groundstation.errors import FlightError
from groundstation.flight.api import fly
from groundstation.flight.process import FlightProcess
from groundstation.flight.session import FlightOptions, FlightSession
from groundstation.flight.status import FlightResult, FlightStatus, StepReport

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
