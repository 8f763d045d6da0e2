"""What an operator (the console, a script) can ask of a running flight.

The console sends these names down the flight process's pipe; the flight queues them and
applies them at the next tick (``flight/commands.py``). They are recorded as the
``command`` of ``/operator/input``. The emergency stop is not among them: it has its own path
that waits on neither the loop nor this queue (``flight/estop.py``).
"""

from __future__ import annotations

from enum import StrEnum


class OperatorCommand(StrEnum):
    START = "start"
    """Arm and take off (a flight that waits for the operator's say-so)."""
    HOLD = "hold"
    """Stop where the reference is and stay; the mission clock stops."""
    RESUME = "resume"
    """Go on with the mission after a hold."""
    ABORT = "abort"
    """Land now (before take-off: end the flight); the mission then counts as failed."""
    HEARTBEAT = "heartbeat"
    """The console is alive (the UI-loss failsafe watches for these)."""
    KEY = "key"
    """A key press or release of the operator's (recorded; the flight may act on it)."""
