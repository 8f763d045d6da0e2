"""The ``groundstation`` command line."""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from groundstation import __version__
from groundstation.cli_fly import cmd_fly, cmd_reboot
from groundstation.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK

if TYPE_CHECKING:
    from groundstation.recording.reader import FlightLog


def _cmd_sim(args: argparse.Namespace) -> int:
    from groundstation.sim.config import from_mapping
    from groundstation.sim.udp_server import UdpSimServer

    values: dict[str, object] = {"profile": args.profile, "seed": args.seed}
    if args.config:
        values["config"] = args.config
    for item in args.set or []:
        key, sep, value = item.partition("=")
        if not sep:
            print(f"groundstation sim: --set expects KEY=VALUE, got {item!r}", file=sys.stderr)
            return EXIT_BAD_INPUT
        values[key] = value
    try:
        config = from_mapping(values)
    except ValueError as exc:
        print(f"groundstation sim: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if config.lockstep:
        print(
            "groundstation sim: the UDP server runs in real time; speed=lockstep is only "
            "for the in-process sim:// driver",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    try:
        server = UdpSimServer(config, args.host, args.port)
    except OSError as exc:
        print(
            f"groundstation sim: cannot bind {args.host}:{args.port}: {exc.strerror}",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    host, port = server.address
    print(
        f"simulated Crazyflie ({config.profile.name}, seed {config.seed}) on udp://{host}:{port}"
        f" — wall at x = {config.scene.wall_x_m} m, {config.scene.friction.name}; Ctrl-C stops",
        flush=True,
    )

    def _stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    # both explicitly: a SIGINT ignored by the parent stays ignored across exec, and Python
    # then installs no KeyboardInterrupt for it; "Ctrl-C stops" must not depend on that
    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    with contextlib.suppress(KeyboardInterrupt):
        server.serve_forever()
    v = server.vehicle
    print(
        f"stopped after {v.now_s:.1f} s simulated; {server.datagrams_in} datagrams in, "
        f"{server.datagrams_out} out, {v.counters.ignored} ignored",
        flush=True,
    )
    return EXIT_OK


DEFAULT_LOG_DIR = "logs"
SIM_UDP_HOST, SIM_UDP_PORT = "127.0.0.1", 19850
"""Where ``groundstation sim`` serves the fake by default (loopback: it is a test fixture)."""


def _default_log_dir() -> Path:
    return Path(os.environ.get("GROUNDSTATION_LOG_DIR", DEFAULT_LOG_DIR))


def _cmd_recover(args: argparse.Namespace) -> int:
    from groundstation.recording import recover

    status = EXIT_OK
    for name in args.files:
        try:
            result = recover(name, move_source=not args.keep)
        except ValueError as exc:
            print(f"groundstation recover: {exc}", file=sys.stderr)
            status = EXIT_BAD_INPUT
            continue
        print(result.line())
    return status


def _cmd_review(args: argparse.Namespace) -> int:
    """Summary + metrics of one recording, or the compare table of several; exit 2 on a bad
    file or output path (one line on stderr), else 0 for a flight that completed and held,
    1 otherwise."""
    import json

    from groundstation.review import ReviewInputError, open_recording
    from groundstation.review.outputs import OutputPathError

    logs = []
    figure = None
    try:
        if args.png and len(args.logs) == 1:  # first: it draws beside all that follows
            from groundstation.review.figure_job import FigureJob
            from groundstation.review.outputs import check_png

            check_png(args.png, force=args.force)
            figure = FigureJob(args.png)
        from groundstation.review.compare import compare, format_compare
        from groundstation.review.summary import format_summary, review

        for name in args.logs:
            logs.append(open_recording(name))
        if len(logs) == 1:
            log = logs[0]
            if args.csv:  # before the work: a bad path costs nothing
                from groundstation.review.csv_export import csv_names
                from groundstation.review.outputs import check_csv_dir

                check_csv_dir(args.csv, csv_names(log), force=args.force)
            extra = []
            if figure is not None:  # the figure's series gathered in the review's own pass
                from groundstation.review.figure_data import FigureAcc

                extra.append(FigureAcc(log))
            summary, metrics = review(log, *extra)
            _write_csv(args, log)
            if figure is not None:
                png, figure = figure.result(log, extra[0].result()), None
                if not args.json:
                    print(f"figure: {png}")
            if args.json:
                print(json.dumps({"summary": summary, "metrics": metrics}, indent=1))
            else:
                print(format_summary(summary, metrics))
            return EXIT_OK if summary["ok"] else EXIT_FAILED
        if args.png or args.csv:
            print("groundstation review: --png and --csv take one LOG", file=sys.stderr)
            return EXIT_BAD_INPUT
        table = compare(logs)
        print(json.dumps(table, indent=1) if args.json else format_compare(table))
        return EXIT_OK
    except (ReviewInputError, OutputPathError) as exc:
        print(f"groundstation review: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        if figure is not None:
            figure.cancel()
        for log in logs:
            log.close()


def _write_csv(args: argparse.Namespace, log: FlightLog) -> None:
    """The CSVs (their path checked already); a line on stdout unless --json."""
    if not args.csv:
        return
    from groundstation.review.csv_export import export_csv
    from groundstation.review.outputs import write_error

    try:
        written = export_csv(log, args.csv)
    except OSError as exc:
        raise write_error("--csv", args.csv, exc) from None
    if not args.json:
        print(f"csv: {len(written)} files in {args.csv}")


def _cmd_rerun(args: argparse.Namespace) -> int:
    """Fly a recording's mission again on the fake with another controller; print the
    comparison of the original and the new flight."""
    from groundstation.review import ReviewInputError, open_recording
    from groundstation.review.compare import compare, format_compare

    try:
        open_recording(args.log).close()
        from groundstation.review.rerun import rerun

        _result, new_path = rerun(args.log, args.controller, speed=args.speed,
                                  log_dir=args.log_dir)
        logs = [open_recording(args.log), open_recording(new_path)]
    except (ReviewInputError, ValueError) as exc:
        print(f"groundstation rerun: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        print(f"re-flown with {args.controller}: {new_path}")
        print(format_compare(compare(logs)))
    finally:
        for log in logs:
            log.close()
    return EXIT_OK


def _cmd_check(args: argparse.Namespace) -> int:
    from groundstation.mission.loader import check, summary

    status = EXIT_OK
    for name in args.missions:
        mission, problems = check(name)
        if problems:
            status = EXIT_BAD_INPUT
            for problem in problems:
                print(problem)
            print(f"{name}: {len(problems)} problem(s)", file=sys.stderr)
        elif mission is not None:
            print(summary(mission))
    return status


def _cmd_tui(args: argparse.Namespace) -> int:
    from groundstation.tui import run
    from groundstation.tui.keys import KeymapError

    if args.mission and not Path(args.mission).is_file():
        print(f"groundstation tui: {args.mission}: no such file", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        return run(args.mission, args.uri, speed=args.speed, log_dir=args.log_dir,
                   keys=args.keys)
    except KeymapError as exc:
        print(f"groundstation tui: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def offer_recovery(log_dir: Path, interactive: bool | None = None) -> None:
    """At start-up: unfinished recordings left by a crash are salvaged, or pointed out."""
    from groundstation.recording import find_leftovers, recover

    leftovers = find_leftovers(log_dir)
    if not leftovers:
        return
    interactive = sys.stdin.isatty() if interactive is None else interactive
    names = ", ".join(p.name for p in leftovers[:3]) + (" …" if len(leftovers) > 3 else "")
    if not interactive:
        print(
            f"note: {len(leftovers)} unfinished recording(s) in {log_dir}/ ({names}); "
            f"salvage with `groundstation recover {log_dir}/*.mcap.part`",
            file=sys.stderr,
        )
        return
    answer = input(
        f"{len(leftovers)} unfinished recording(s) in {log_dir}/ ({names}). Recover now? [Y/n] "
    )
    if answer.strip().lower() not in ("", "y", "yes"):
        return
    for part in leftovers:
        try:
            result = recover(part)
            print(f"recovered {result.messages} messages into {result.output}")
        except ValueError as exc:
            print(f"could not recover {part}: {exc}", file=sys.stderr)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="groundstation",
        description="Fly a Crazyflie 2.1 to a vertical wall and perch it.",
    )
    parser.add_argument("--version", action="version", version=f"groundstation {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sim = sub.add_parser(
        "sim",
        help=f"serve the simulated Crazyflie over UDP (udp://{SIM_UDP_HOST}:{SIM_UDP_PORT})",
        description="Serve the fake Crazyflie over UDP for cflib, cfclient or any CRTP client.",
    )
    sim.add_argument("--host", default=SIM_UDP_HOST, help="address to bind (default loopback)")
    sim.add_argument("--port", type=int, default=SIM_UDP_PORT,
                     help=f"UDP port (default {SIM_UDP_PORT})")
    sim.add_argument("--profile", default="cf21", help="vehicle profile: cf21 | paper")
    sim.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    sim.add_argument("--config", help="YAML/JSON file of sim settings (same keys as sim:// URIs)")
    sim.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="one sim setting, e.g. --set wall_x=1.2 --set friction=plastic (repeatable)",
    )
    sim.set_defaults(func=_cmd_sim)
    chk = sub.add_parser(
        "check",
        help="validate missions: problems as file:line:col, or a summary of the plan",
        description="Validate mission files. Every problem is printed as file:line:col: message; "
        "a valid mission prints a one-screen summary. Exit 0 when all are valid, 2 when not.",
    )
    chk.add_argument("missions", nargs="+", metavar="MISSION.yaml")
    chk.set_defaults(func=_cmd_check)
    fly = sub.add_parser(
        "fly",
        help="fly a mission headless: live progress, Ctrl-C = emergency stop, a summary",
        description="Fly MISSION on a Crazyflie (default: the built-in simulated one, sim://) "
        "from its own process at the mission's loop rate, record it to --log-dir, print each "
        "step's success criteria (the ground station's, which decide the exit code) and, on "
        "sim://, the simulator's truth beside them. Ctrl-C sends the emergency stop at once; "
        "a second, distinct Ctrl-C exits (one press that arrives twice, as under `uv run`, "
        "counts once). Exit 0 = completed and every criterion met, 1 = failed or aborted, "
        "2 = bad input.",
    )
    fly.add_argument("mission", metavar="MISSION.yaml")
    fly.add_argument("--uri", help="cflib URI: sim://[?key=value...], udp://HOST:PORT, "
                     "radio://0/80/2M/E7E7E7E7E7, usb://0 (default: $CFLIB_URI, else sim://)")
    fly.add_argument("--controller", choices=("chnn", "fl", "pid"),
                     help="override the mission's controller.type")
    fly.add_argument("--shadow", choices=("chnn", "fl", "pid"),
                     help="also run this controller every tick, recorded but never sent")
    fly.add_argument("--speed", default="1", help="1 = real time (default); max = lockstep "
                     "as fast as possible (sim:// only)")
    fly.add_argument("--seed", type=int, help="simulator seed (default: the mission's world.seed)")
    fly.add_argument("--log-dir", default=_default_log_dir(), type=Path,
                     help="where the recording goes (default: $GROUNDSTATION_LOG_DIR or logs/)")
    fly.add_argument("--no-record", action="store_true", help="do not write a recording")
    fly.add_argument("--json", action="store_true", help="print the result as JSON")
    fly.add_argument("--quiet", action="store_true",
                     help="no live progress line: one line per step change")
    # a real Crazyflie: consent, recovery between flights, cflib's log
    fly.add_argument("--yes", action="store_true",
                     help="fly a real Crazyflie (not sim://) without asking (scripts)")
    fly.add_argument("--reboot", action="store_true",
                     help="recover a locked or crashed Crazyflie before the preflight (crash "
                     "recovery or a reboot): fly again without a power cycle")
    fly.add_argument("--verbose", action="store_true", help="show cflib's log")
    fly.set_defaults(func=cmd_fly)
    reb = sub.add_parser(
        "reboot",
        help="recover a locked or crashed Crazyflie: crash recovery or a reboot, then a check",
        description="Connect, then recover: a crash recovery when the supervisor reports a "
        "crash, else a reboot (the fake's sim.reboot, or an STM power cycle over the "
        "Crazyradio with cflib's PowerSwitch); reconnect and check the supervisor, the decks "
        "and the battery.",
    )
    reb.add_argument("--uri", help="cflib URI (default: $CFLIB_URI, else sim://)")
    reb.add_argument("--verbose", action="store_true", help="show cflib's log")
    reb.set_defaults(func=cmd_reboot)
    tui = sub.add_parser(
        "tui",
        help="the operator console (also: groundstation, at a terminal)",
        description="The operator console: connect (URI, scan, mission check), fly with live "
        "health, telemetry, plots and the mission's steps, the Crazyflie's params, log TOC "
        "and console, and review recordings. F12 or Ctrl+E is the emergency stop on every "
        "screen.",
    )
    tui.add_argument("mission", nargs="?", metavar="MISSION.yaml",
                     help="preselect this mission (checked at once)")
    tui.add_argument("--uri", help="cflib URI (default: $CFLIB_URI, else sim://)")
    tui.add_argument("--speed", default="1", choices=("1", "max"),
                     help="sim:// only: 1 = real time (default), max = lockstep")
    tui.add_argument("--log-dir", default=_default_log_dir(), type=Path,
                     help="where recordings go and are reviewed from (default: "
                     "$GROUNDSTATION_LOG_DIR or logs/)")
    tui.add_argument("--keys", type=Path, metavar="FILE",
                     help="YAML of binding id: keys, to remap (also $GROUNDSTATION_KEYS)")
    tui.set_defaults(func=_cmd_tui)
    rec = sub.add_parser(
        "recover",
        help="salvage unfinished recordings (.mcap.part) into normal .mcap files",
        description="Rewrite recordings that a crash left unfinished into indexed .mcap files "
        "(everything up to the last flush is kept; a 'recovery' metadata record says what).",
    )
    rec.add_argument("files", nargs="+", metavar="LOG.mcap.part")
    rec.add_argument("--keep", action="store_true", help="leave the .part where it is")
    rec.set_defaults(func=_cmd_recover)
    rev = sub.add_parser(
        "review",
        help="summary and metrics of a recording, or several side by side",
        description="Review recordings: one LOG prints its summary and metrics (exit 0 if the "
        "mission completed and held, 1 if not); several print a comparison table. Lengths "
        "are in cm, angles in degrees, times in s. Bad or unfinished files, or an output "
        "path that cannot be written (or exists, without --force): one line on stderr, "
        "exit 2.",
    )
    rev.add_argument("logs", nargs="+", metavar="LOG.mcap")
    rev.add_argument("--png", type=Path, metavar="FILE",
                     help="write the six-panel figure (an existing FILE needs --force)")
    rev.add_argument("--csv", type=Path, metavar="DIR",
                     help="write one CSV per topic into DIR (created; CSVs already there need "
                     "--force)")
    rev.add_argument("--force", action="store_true",
                     help="let --png and --csv overwrite existing files")
    rev.add_argument("--json", action="store_true", help="print JSON instead of text")
    rev.set_defaults(func=_cmd_review)
    rr = sub.add_parser(
        "rerun",
        help="fly a recording's mission again on the fake with another controller",
        description="Fly the recorded mission on sim:// with the same profile, scene, seed "
        "and faults, with another controller, and compare the two flights.",
    )
    rr.add_argument("log", metavar="LOG.mcap")
    rr.add_argument("--controller", required=True, choices=("fl", "pid", "chnn"))
    rr.add_argument("--speed", default="max", choices=("max", "1"),
                    help="max = lockstep (default), 1 = real time")
    rr.add_argument("--log-dir", default=None, type=Path,
                    help="where the new recording goes (default: next to the original)")
    rr.set_defaults(func=_cmd_rerun)
    ev = sub.add_parser(
        "evaluate",
        help="Monte Carlo: randomised lockstep flights per controller, success rates and RMSE",
        # a description is printed as written (only help= strings are %-formatted): one %
        description="Fly MISSION --runs times per controller on sim:// in lockstep through "
        "cflib, over randomised scenarios (mass ±25 %, thrust map ±15 %, drag ×0.5–2, gusts "
        "≤ 0.5 m/s, wall μ 0.45–1.0, sensor noise ×0.5–2, loss 0–10 %, latency 0–20 ms), the "
        "same scenarios for every controller; print the table and write it (Markdown, JSON), "
        "a figure and the failed runs' recordings to --out.",
    )
    ev.add_argument("mission", metavar="MISSION.yaml")
    ev.add_argument("--controllers", default="chnn,fl,pid",
                    help="comma-separated, from chnn, fl, pid (default: all three)")
    ev.add_argument("--runs", type=int, default=20, help="scenarios (default 20)")
    ev.add_argument("--jobs", type=int, default=None,
                    help="local worker processes (default: all cores)")
    ev.add_argument("--seed", type=int, default=0, help="scenario sampler seed (default 0)")
    ev.add_argument("--out", type=Path, default=None, metavar="DIR",
                    help="write evaluation.md, evaluation.json, evaluation.png (and runs/)")
    ev.add_argument("--record", choices=("none", "failures", "all"), default="failures",
                    help="with --out: keep the recordings of failed runs (default), all, none")
    ev.add_argument("--skip-infeasible", action="store_true",
                    help="do not fly the scenarios the pivot model judges infeasible on their "
                    "truth (they are listed apart either way, never in the rates)")
    ev.add_argument("--cluster", default=None, metavar="ADDRESS",
                    help="a Dask distributed scheduler (tcp://HOST:8786) instead of the local "
                    "pool; needs the 'evaluate' extra")
    ev.add_argument("--quiet", action="store_true",
                    help="no progress: neither the bar nor a line per run")
    ev.set_defaults(func=_cmd_evaluate)
    return parser


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from groundstation.evaluate.command import main as evaluate_main

    return evaluate_main(args)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        offer_recovery(_default_log_dir())
        if sys.stdin.isatty() and sys.stdout.isatty():  # at a terminal: the console
            return _cmd_tui(parser.parse_args(["tui"]))
        parser.print_help()  # piped or scripted: help, as before
        return EXIT_OK
    try:
        return int(args.func(args))
    except BrokenPipeError:  # e.g. `groundstation review LOG | head`: the reader has gone
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no flush error at exit
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
