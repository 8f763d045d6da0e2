"""A cross-process event whose :meth:`set` can never block: the e-stop's wire between the
process that holds the UI and the flight process.

``multiprocessing.Event.set()`` takes a shared lock and then waits for every sleeping waiter
to acknowledge its wake-up (``Condition.notify`` blocks on the waiters' "woken" semaphore). A
flight process that is frozen (stopped by a debugger or ``SIGSTOP``, swapped out, starved) or
was killed while waiting therefore hangs the parent inside ``set()``: the one call that must
return at once, because the operator's next key press, the UI-loss failsafe and the exit all
come after it.

:class:`ProcessEvent` is a shared flag (one byte, no lock: a single writer value that only
goes 0 → 1) plus a one-way pipe whose reader is the waiting thread. :meth:`set` writes the
flag, then one byte into the pipe; the pipe's buffer (64 KiB on Linux) holds that byte
whether or not anybody reads it, and a pipe whose reader died raises ``OSError``, which is
ignored: there is nobody left to wake. Nothing in :meth:`set` waits for the other side.
:meth:`wait` polls the pipe (a ``select`` on its descriptor) and returns the flag.

It has the interface of :class:`threading.Event` that
:class:`~groundstation.flight.estop.EmergencyStop` uses (``is_set``, ``set``, ``wait``); one
process waits (the flight's e-stop thread), any number set it. Pass it to the child in the
``Process`` arguments (its parts are multiprocessing objects, inherited by ``spawn`` and
``forkserver`` alike).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
from multiprocessing.context import BaseContext
from typing import Any


class ProcessEvent:
    """A one-shot event shared by processes; :meth:`set` never blocks (see the module)."""

    def __init__(self, ctx: BaseContext | None = None) -> None:
        ctx = ctx or mp.get_context()
        self._flag: Any = ctx.RawValue("b", 0)
        self._reader, self._writer = ctx.Pipe(duplex=False)

    def is_set(self) -> bool:
        return bool(self._flag.value)

    def set(self) -> None:
        """Raise the flag and wake the waiter; returns at once whatever the waiter's state
        (frozen, dead, or not yet waiting). Safe in a signal handler."""
        first = not self._flag.value
        self._flag.value = 1
        if first:
            with contextlib.suppress(OSError, ValueError):  # the reader is gone: no one to wake
                self._writer.send_bytes(b"!")

    def wait(self, timeout: float | None = None) -> bool:
        """Sleep until the event is set or ``timeout`` seconds pass; returns :meth:`is_set`."""
        if not self._flag.value:
            with contextlib.suppress(OSError, EOFError):
                self._reader.poll(timeout)
        return bool(self._flag.value)
