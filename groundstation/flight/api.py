"""The scripting API: ``fly(mission, uri=..., speed=..., seed=...) -> FlightResult``.

``fly`` runs the flight in its own process (as ``groundstation fly`` and the TUI do) and waits
for the result; pass ``in_process=True`` to run the :class:`FlightSession` in the calling
process instead (lockstep research scripts, tests: no spawn, and hooks such as ``on_tick``).
Scripts that want to command a flight themselves (start, hold, resume, abort, e-stop, read the
state while it flies) use :class:`~groundstation.flight.process.FlightProcess` or a
:class:`FlightSession` directly; ``examples/`` shows both.
"""

from __future__ import annotations

from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from groundstation.flight.process import FlightProcess
from groundstation.flight.session import FlightOptions, FlightSession
from groundstation.flight.status import FlightResult
from groundstation.mission import loader
from groundstation.mission.model import Mission

_PICKLABLE = {f.name for f in fields(FlightOptions)} - {"controller_factory", "on_tick"}


def fly(mission: str | Path | Mission, *, uri: str | None = None, speed: str | float = 1,
        seed: int | None = None, controller: str | None = None, shadow: str | None = None,
        log_dir: str | Path = "logs", in_process: bool = False,
        **options: Any) -> FlightResult:
    """Fly ``mission`` (a path or a loaded :class:`Mission`) and return its result.

    Raises :class:`~groundstation.mission.loader.MissionError` for a mission that does not
    validate (every problem as ``file:line:col``); a flight that fails is a result, not an
    exception.
    """
    m = mission if isinstance(mission, Mission) else loader.load(mission)
    opts = FlightOptions(uri=uri, speed=speed, seed=seed, controller=controller, shadow=shadow,
                         log_dir=str(log_dir), **options)
    if in_process:
        return FlightSession(m, opts).run()
    bad = set(options) - _PICKLABLE
    if bad:
        raise ValueError(f"{', '.join(sorted(bad))} only work with in_process=True")
    picklable = {k: v for k, v in asdict(opts).items() if k in _PICKLABLE}
    with FlightProcess(m.source, picklable, mission_text=m.text) as proc:
        return proc.wait()
