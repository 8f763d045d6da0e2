"""The emergency stop: its own thread, its own event, straight to the Crazyflie.

The thread sleeps on an event (a ``threading.Event``, or a ``multiprocessing.Event`` set by
the process that started the flight) and sends cflib's emergency stop the moment it is set,
whatever the control loop, the UI or the recorder are doing (docs/architecture.md, the
e-stop path). :meth:`EmergencyStop.trigger` takes only its own lock; the record it makes is a
queue append (the recorder never blocks) and the status line a field write (published by the
loop, not here). It waits on nothing else, so a stuck loop cannot delay the stop. Afterwards
the loop sends only stop setpoints.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any, Protocol

log = logging.getLogger("groundstation.flight")

ESTOP_POLL_S = 0.05
"""The e-stop thread wakes at least this often to notice the end of the flight (an e-stop
itself wakes it at once)."""


class EventLike(Protocol):
    def is_set(self) -> bool: ...
    def set(self) -> None: ...
    def wait(self, timeout: float | None = None) -> bool: ...


class EmergencyStop:
    """One flight's e-stop: :meth:`request` (any thread, any process through the event),
    :meth:`trigger` (send it now), and the thread between the two."""

    def __init__(self, event: EventLike | None, *, cf: Callable[[], Any],
                 mission_t_s: Callable[[], float], recorder: Callable[[], Any],
                 on_message: Callable[[str], None],
                 request_time_ns: Callable[[], int | None] | None = None) -> None:
        self.event: EventLike = event or threading.Event()
        self.reason: tuple[str, str] = ("operator", "event")
        """(reason, source) of the e-stop; set before the event, read by the e-stop thread."""
        self.why_reader: Callable[[], tuple[str, str] | None] | None = None
        """Where a process parent put (reason, source) before setting the event (see
        groundstation.flight.process); None: :attr:`reason` alone."""
        self._cf = cf
        self._mission_t_s = mission_t_s
        self._recorder = recorder
        self._on_message = on_message
        self._request_time_ns = request_time_ns
        self._lock = threading.Lock()
        self.fired = False
        self.info: dict[str, Any] | None = None
        """reason, source, latency_ms (request to sent), t_s (mission time), once fired."""
        self._thread: threading.Thread | None = None
        self._retired = False

    def request(self, reason: str, source: str) -> None:
        """Ask for the e-stop through the same path as every other: the event."""
        self.reason = (reason, source)
        self.event.set()

    def start(self, done: threading.Event) -> None:
        """Start the thread; it ends after the e-stop or once ``done`` is set."""
        self._thread = threading.Thread(target=self._main, args=(done,), name="estop",
                                        daemon=True)
        self._thread.start()

    def retire(self) -> None:
        """The flight has ended: after this returns, this object sends nothing more (a stop
        being sent is sent in full first: it holds the lock), so the link may close. The
        thread notices ``done`` within :data:`ESTOP_POLL_S` and ends by itself; the end of a
        flight does not wait for it (a daemon thread)."""
        with self._lock:
            self._retired = True

    def _main(self, done: threading.Event) -> None:
        ev = self.event
        while not done.is_set():
            if ev.wait(ESTOP_POLL_S):
                reader = self.why_reader
                why = reader() if reader is not None else None
                reason, source = why if why is not None else self.reason
                self.trigger(reason, source)
                return

    def trigger(self, reason: str, source: str) -> None:
        """Send the emergency stop now (any thread); record it; idempotent."""
        with self._lock:
            if self.fired or self._retired:
                return
            self.fired = True
            cf = self._cf()
            t_sent = time.monotonic_ns()
            if cf is not None:
                try:
                    cf.supervisor.send_emergency_stop()
                except Exception as exc:  # a dead link raises anything; the stop goes on
                    log.error("sending the emergency stop: %r", exc)
            t_after = time.monotonic_ns()
            t_req = self._request_time_ns() if self._request_time_ns is not None else None
            latency_ms = (t_after - t_req) / 1e6 if t_req else (t_after - t_sent) / 1e6
            self.info = {"reason": reason, "source": source,
                         "latency_ms": round(latency_ms, 3), "t_s": self._mission_t_s()}
        rec = self._recorder()
        if rec is not None:
            rec.emergency_stop(reason, source, latency_ms)
        self._on_message(f"EMERGENCY STOP ({source}): {reason}")
        log.critical("EMERGENCY STOP (%s): %s", source, reason)
