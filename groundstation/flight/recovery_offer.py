"""After a flight: is the Crazyflie left locked or crashed, and the offer to recover it.

A real Crazyflie (and ``groundstation sim`` over ``udp://``) is unflyable after most flights:
the firmware's e-stop watchdog latches about a second after the flight stops feeding it, an
emergency stop locks the supervisor at once, a tumble leaves it crashed; and a connection may
find it so (the preflight's supervisor check fails). :func:`needs_recovery` reads that off the
flight's result; the console offers its recovery button on it, and ``groundstation fly`` calls
:func:`offer_recovery` after its summary: on a terminal it asks before it reboots (never
without the operator's yes: a power cycle of a real drone), elsewhere it prints a one-line hint
naming ``groundstation reboot --uri …``.

No cflib here: the console imports this module, and the recovery itself
(:mod:`groundstation.flight.recovery`) is imported only when the operator said yes.
"""

from __future__ import annotations

import sys
from typing import IO, Any

from groundstation.flight.status import FlightResult

SUPERVISOR_PROBLEMS = ("locked", "crashed", "tumbled")
"""The supervisor states the preflight refuses and the recovery clears (SUPERVISOR_BAD_BITS)."""
PROMPT = "Reboot the Crazyflie now? [y/N] "


def needs_recovery(result: FlightResult | None) -> str | None:
    """Why the Crazyflie must be recovered before it flies again, or None: the preflight found
    it locked, crashed or tumbled; an emergency stop locked it; or the flight ran its loop (fed
    the e-stop watchdog, which latches once the feeding stops, whether the flight completed,
    failed or was aborted)."""
    if result is None:
        return None
    for line in result.preflight:
        if line.startswith("FAIL supervisor"):
            found = [w for w in SUPERVISOR_PROBLEMS if w in line]
            if found:
                return f"the preflight found the Crazyflie {' and '.join(found)}"
    if result.estop is not None:
        return "the emergency stop locked the Crazyflie"
    if int(result.loop.get("ticks", 0) or 0) > 0:
        return "the e-stop watchdog latched when the flight stopped feeding it"
    return None


def reboot_hint(uri: str) -> str:
    return f"groundstation reboot --uri {uri}"


def offer_recovery(result: FlightResult, uri: str, *, stdin: IO[str] | None = None,
                   out: IO[str] | None = None, verbose: bool = False) -> int | None:
    """``groundstation fly``'s offer after a flight on a real link (anything but ``sim://``,
    whose vehicle ends with the flight's process): if :func:`needs_recovery`, ask on a
    terminal (``stdin`` and ``out`` both ttys) and on a yes run ``groundstation reboot``'s
    recovery and check; otherwise print the hint. Returns the reboot's exit code, or None when
    nothing was run. The flight's own exit code is the caller's, whatever this does."""
    from groundstation.flight.uri import is_sim

    stdin = sys.stdin if stdin is None else stdin
    out = sys.stdout if out is None else out
    why = needs_recovery(result)
    if why is None or is_sim(uri):
        return None
    hint = reboot_hint(uri)
    if not (_isatty(stdin) and _isatty(out)):
        print(f"recovery: {why}; before the next flight run `{hint}` (or `fly --reboot`)",
              file=out, flush=True)
        return None
    print(f"recovery: {why}; the next flight needs a reboot (crash recovery where that is "
          "enough).", file=out)
    print("The drone must be on the ground and still for the reboot's calibration.", file=out)
    try:
        print(PROMPT, end="", file=out, flush=True)
        answer = stdin.readline()
    except (EOFError, KeyboardInterrupt, OSError):
        answer = ""
    if answer.strip().lower() not in ("y", "yes"):
        print(f"not rebooted; later: `{hint}` (or `fly --reboot`)", file=out, flush=True)
        return None
    from groundstation.flight.recovery import reboot_command

    return reboot_command(uri, verbose=verbose, out=out)


def _isatty(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False
