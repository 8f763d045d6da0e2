"""Keep the console below the flight in CPU priority: the flight never waits on the UI
(docs/tui.md, the console below the flight).

The console's rendering competes with the flight process for the CPU and makes its loop late.
A higher nice value does not help (the scheduler's wake-up granularity is a few milliseconds
whatever the weight); ``SCHED_IDLE`` does. So the console runs as ``SCHED_IDLE``: it gets any
CPU time no normal task wants, which on two cores with one flight is most of a core (the
figures: bench/RESULTS.md, the operator console).

A spawned child would inherit that policy, and an unprivileged process cannot leave it again.
So the console first starts multiprocessing's fork server at the normal policy, then lowers
itself; flight processes are forked from that server and keep the normal policy.

The fork server imports the flight stack once (:data:`FLIGHT_PRELOAD`: cflib, the
controllers, the simulator and its compiled kernels; about 2 s of a flight's start-up on a
fresh interpreter), so every Connect forks a process that has them already, and a flight is
connecting within a few hundred milliseconds of the key. The server is single-threaded and
has opened no link when it forks, so a flight inherits no cflib or numba thread.

The e-stop: a key press is read and acted on in the console (an inter-process event set),
then sent by the flight's own thread at the normal policy. Only a machine whose every core is
saturated by normal tasks could delay the console's part; the bench measures it
(bench/tui_estop.py).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os

FALLBACK_NICE = 19
"""Where ``SCHED_IDLE`` does not exist (not Linux), the console lowers its nice value instead."""

FLIGHT_PRELOAD = ("groundstation.flight.process", "groundstation.flight.session",
                  "groundstation.flight.vehicle_info", "groundstation.flight.recovery",
                  "groundstation.sim", "groundstation.mission.loader")
"""What the fork server imports for every flight it forks (no Textual: the flight's side)."""

_start_method = "spawn"


def start_fork_server() -> str:
    """Start multiprocessing's fork server with :data:`FLIGHT_PRELOAD` imported, at this
    process's current policy; return the start method flights use from now on:
    ``forkserver``, or ``spawn`` where there is none. Tests call this alone (their process
    keeps its policy); the console calls it through :func:`lower_console_priority`."""
    global _start_method
    if _start_method == "forkserver":
        return _start_method
    try:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(list(FLIGHT_PRELOAD))
        from multiprocessing import forkserver

        forkserver.ensure_running()
    except (ValueError, OSError):  # no fork server on this platform
        return _start_method
    _start_method = "forkserver"
    return _start_method


def lower_console_priority() -> str:
    """Start the fork server (:func:`start_fork_server`), then drop this process to
    ``SCHED_IDLE`` (or nice 19); return the multiprocessing start method flights should use
    from now on: ``forkserver``, or ``spawn`` where there is no fork server (and then the
    priority is left alone)."""
    if start_fork_server() != "forkserver":
        return _start_method
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):
        with contextlib.suppress(AttributeError, OSError):
            os.nice(FALLBACK_NICE)
    return _start_method


def console_policy() -> str:
    """What this process runs at now, for the console's own display and the bench."""
    try:
        if os.sched_getscheduler(0) == os.SCHED_IDLE:
            return "SCHED_IDLE"
    except (AttributeError, OSError):
        pass
    return f"nice {os.nice(0)}"


def flight_start_method() -> str:
    """``forkserver`` once :func:`lower_console_priority` ran, else ``spawn``."""
    return _start_method
