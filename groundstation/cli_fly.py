"""The ``fly`` and ``reboot`` commands: check the mission, pass the gate for real hardware,
start the flight process and follow it; recover a locked or crashed Crazyflie."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from groundstation.errors import EXIT_BAD_INPUT

if TYPE_CHECKING:
    from groundstation.flight.process import FlightProcess


def cmd_fly(args: argparse.Namespace) -> int:
    """On ``sim://``, start the flight process first and check the mission here while it
    imports the flight stack (the longest part of the start-up: cflib, the controllers, the
    simulator and numba). On any other URI, check the mission and pass the gate
    (:func:`~groundstation.flight.confirm.gate`: the URI, the hardware, the operator's yes)
    before a flight process exists, since that process connects and arms on its own. Then say
    so in one line and follow the flight. The child checks the mission again itself and never
    flies one that fails."""
    from groundstation.flight.process import FlightProcess
    from groundstation.flight.uri import is_sim, resolve_uri

    options = {
        "uri": args.uri, "controller": args.controller, "shadow": args.shadow,
        "speed": args.speed, "seed": args.seed, "log_dir": str(args.log_dir),
        "record": not args.no_record, "reboot": args.reboot, "verbose": args.verbose,
    }
    try:
        text = Path(args.mission).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        text = None  # the check below says what is wrong with it
    early = text is not None and is_sim(resolve_uri(args.uri))
    proc = FlightProcess(args.mission, options, mission_text=text).start() if early else None
    mission_name = None
    try:
        mission_name = _fly_check(args)
        if mission_name is not None and not early:
            from groundstation.flight.confirm import gate

            refused = gate(args.uri, mission_name, speed=args.speed, yes=args.yes)
            if refused is not None:
                return refused
            proc = FlightProcess(args.mission, options, mission_text=text).start()
    finally:
        if mission_name is None and proc is not None:  # not to be flown: stop it unheard
            proc.kill()
            proc.process.join(1.0)
            proc.close()
    if mission_name is None or proc is None:
        return EXIT_BAD_INPUT
    return _fly_follow(args, proc, options, mission_name)


def _fly_check(args: argparse.Namespace) -> str | None:
    """The mission's name, or None (the problems printed) if it must not be flown."""
    from groundstation.flight.uri import parse_speed
    from groundstation.mission.loader import check

    mission, problems = check(args.mission)
    if mission is None:
        for problem in problems:
            print(problem, file=sys.stderr)
        print(f"{args.mission}: {len(problems)} problem(s); not flown", file=sys.stderr)
        return None
    try:
        parse_speed(args.speed)
    except ValueError as exc:
        print(f"groundstation fly: {exc}", file=sys.stderr)
        return None
    return mission.name


def _fly_follow(args: argparse.Namespace, proc: FlightProcess, options: dict[str, object],
                mission_name: str) -> int:
    import json

    from groundstation.flight.uri import resolve_uri

    # with --json, stdout is the JSON alone (for jq and scripts); the progress goes to stderr
    out = sys.stderr if args.json else sys.stdout
    print(f"mission {mission_name} on {resolve_uri(args.uri)}: connecting…", file=out,
          flush=True)
    from groundstation.flight.headless import format_summary, run_headless

    result = run_headless(args.mission, options, out=out,
                          live=None if not args.quiet else False, proc=proc)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2, default=str))
    else:
        print(format_summary(result))
    from groundstation.flight.recovery_offer import offer_recovery

    offer_recovery(result, resolve_uri(args.uri), out=out, verbose=args.verbose)
    return int(result.exit_code)


def cmd_reboot(args: argparse.Namespace) -> int:
    from groundstation.flight.recovery import reboot_command
    from groundstation.flight.uri import resolve_uri

    return reboot_command(resolve_uri(args.uri), verbose=args.verbose)
