"""Nothing flies a real Crazyflie by surprise: the checks ``groundstation fly`` makes before it
starts a flight (before anything connects, let alone arms).

cflib's examples teach users to export ``CFLIB_URI=radio://…``, and ``fly`` honours it; a user
who then runs the quick start's command would arm a real drone. So a URI that is not the fake
(``sim://``) is flown only after a yes at the terminal, or with ``--yes``; with no terminal and
no ``--yes`` the flight is refused (exit 2: the input lacks the consent it needs). Before the
question: a URI no driver takes is refused at once (exit 2), lockstep on hardware likewise, and
a missing or forbidden Crazyradio is named at once (exit 1) rather than after cflib's retries.
"""

from __future__ import annotations

import sys
from typing import TextIO

from groundstation.errors import EXIT_BAD_INPUT, EXIT_FAILED
from groundstation.flight import uri as uri_rules
from groundstation.link.errors import check_uri, probe_hardware


def where_from(cli_uri: str | None) -> str:
    return "--uri" if cli_uri else "$CFLIB_URI"


def gate(cli_uri: str | None, mission_name: str, *, speed: str, yes: bool,
         stdin: TextIO | None = None, err: TextIO | None = None) -> int | None:
    """None when the flight may start; else the exit code, the reason printed on ``err``
    (one line). ``stdin``: where the answer comes from (a terminal, or the refusal)."""
    stdin = stdin or sys.stdin
    err = err or sys.stderr
    uri = uri_rules.resolve_uri(cli_uri)

    def refuse(text: str, code: int) -> int:
        print(f"groundstation fly: {text}", file=err, flush=True)
        return code

    problem = check_uri(uri)
    if problem is not None:
        return refuse(problem.line(), problem.exit_code)
    if uri_rules.is_sim(uri):
        return None
    try:
        lockstep = uri_rules.parse_speed(speed) is None
    except ValueError as exc:
        return refuse(str(exc), EXIT_BAD_INPUT)
    if lockstep:
        return refuse(f"--speed max (lockstep) needs the simulator (sim://); {uri} flies in "
                      "real time: drop --speed", EXIT_BAD_INPUT)
    problem = probe_hardware(uri)
    if problem is not None:
        return refuse(problem.line(), problem.exit_code)
    if yes:
        return None
    source = where_from(cli_uri)
    if not stdin.isatty():
        return refuse(f"{uri} (from {source}) is a real Crazyflie and there is no terminal to "
                      f"confirm the flight: not armed. Add --yes to fly it from a script, or "
                      f"--uri sim:// for the fake", EXIT_BAD_INPUT)
    print(f"Fly mission {mission_name!r} on the real Crazyflie at {uri} (from {source})? "
          "It arms and takes off. [y/N] ", end="", file=err, flush=True)
    answer = stdin.readline().strip().lower()
    if answer in ("y", "yes"):
        return None
    return refuse("not confirmed: not flown", EXIT_FAILED)
