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

_start_method = "spawn"


def lower_console_priority() -> str:
    """Start the fork server, then drop this process to ``SCHED_IDLE`` (or nice 19); return
    the multiprocessing start method flights should use from now on: ``forkserver``, or
    ``spawn`` where there is no fork server (and then the priority is left alone)."""
    global _start_method
    if _start_method == "forkserver":
        return _start_method
    try:
        mp.get_context("forkserver")
        from multiprocessing import forkserver

        forkserver.ensure_running()
    except (ValueError, OSError):  # no fork server on this platform
        return _start_method
    _start_method = "forkserver"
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
