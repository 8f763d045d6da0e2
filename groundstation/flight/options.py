"""How to fly a mission: the options of one :class:`~groundstation.flight.session.FlightSession`
(the command line's ``fly`` flags map onto them; docs/architecture.md, the CLI)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from controllers import Controller, VehicleModel

if TYPE_CHECKING:
    from groundstation.flight.session import FlightSession


@dataclass
class FlightOptions:
    uri: str | None = None
    """None: ``CFLIB_URI`` or ``sim://`` (docs/architecture.md, the URI contract)."""
    controller: str | None = None
    """Overrides the mission's ``controller.type``."""
    shadow: str | None = None
    """A second controller run on the same state every tick, recorded, never sent."""
    speed: str | float = 1
    """Real-time factor (sim:// only; hardware is always 1), or ``max`` = lockstep."""
    seed: int | None = None
    log_dir: str | Path = "logs"
    record: bool = True
    keep_recording: Callable[[Any], bool] | None = None
    """Decides from the flight's result whether its recording is kept (None: always). With it
    the recorder defers encoding (``Recorder(defer=True)``): a recording that is not kept costs
    little and leaves no file; one that is, is complete."""
    connect_timeout_s: float = 10.0
    connect_attempts: int = 3
    toc_cache_dir: str | None = None
    """Where cflib keeps the TOCs between connections (hardware only; None: the default,
    ``~/.cache/groundstation/toc``; "": none). See :mod:`groundstation.link.toc_cache`."""
    auto_start: bool = True
    """Take off as soon as the preflight passes (headless); a UI sends ``start`` instead."""
    ui_heartbeat: bool = False
    """Apply the UI-loss failsafe when heartbeats stop."""
    require_decks: bool = True
    reboot: bool = False
    """Recover a locked or crashed Crazyflie on connecting, before the preflight (crash
    recovery or a reboot: :mod:`groundstation.flight.recovery`)."""
    verbose: bool = False
    """Show cflib's own log (else quiet: the failures arrive as one-line reasons)."""
    failsafe: dict[str, float] = field(default_factory=dict)
    """Overrides of :class:`FailsafeConfig` fields."""
    max_duration_s: float | None = None
    """Safety net for scripts: abort (land) after this long; None = the mission's own limits."""
    vehicle_id: str | None = None
    """sim:// vehicle name (default: unique per flight)."""
    controller_factory: Callable[[str, dict[str, Any], VehicleModel], Controller] | None = None
    """For tests and research scripts: build controllers yourself."""
    pacing: str = "deadline"
    """``deadline`` (absolute deadlines, phase-locked to the telemetry in real time), or
    ``naive``: ``sleep(period)`` after each tick, the common script pattern; only the
    benchmark's baseline uses it."""
    on_tick: Callable[[FlightSession, float], None] | None = None
    """Called by the loop every tick (tests: fault injection at a given time). Keep it cheap."""
