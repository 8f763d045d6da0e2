"""The flight in a process of its own, and the handle a UI or runner holds (docs/architecture.md,
processes and threads).

A control loop sharing a process (and its GIL and collector) with a UI is as late as the UI's
longest frame; in its own process it is late by about the scheduler's jitter.
:class:`FlightProcess` starts
:class:`~groundstation.flight.session.FlightSession` in a ``spawn``-ed child and gives the
parent three channels, none of which can block the flight:

- **e-stop**: a :class:`~groundstation.flight.process_event.ProcessEvent` (plus the request
  time, for the latency figure) that the child's e-stop thread sleeps on; setting it is the
  shortest path to the motors, and never blocks the parent, even when the child is frozen
  or dead;
- **commands**: a pipe (start, hold, resume, abort, heartbeat, operator keys); a closed pipe
  means the UI died, and the UI-loss failsafe follows;
- **state**: :class:`~groundstation.flight.shared.SharedStatus`, read at any rate.

SIGINT in the child is an e-stop (Ctrl-C in a terminal reaches the whole process group); the
parent decides what a second Ctrl-C does.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import signal
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from groundstation.flight.operator import OperatorCommand
from groundstation.flight.process_event import ProcessEvent
from groundstation.flight.shared import SharedStatus
from groundstation.flight.status import FlightResult, FlightStatus

INBOX_KEEP = 1000
"""Unread info replies kept (a UI that stopped reading them loses the oldest)."""


@dataclass(frozen=True)
class FlightSpec:
    """Everything the child needs, picklable: the mission travels as its file and text."""

    mission_path: str
    mission_text: str
    options: dict[str, Any]
    stderr_path: str | None = None
    """Where the child's stderr goes (a console UI owns the terminal); None: inherited."""


ESTOP_WHY_BYTES = 160
"""Room for the e-stop's "source<US>reason" in shared memory (longer text is cut)."""
_US = "\x1f"


def _write_why(buf: Any, reason: str, source: str) -> None:
    data = f"{source}{_US}{reason}".encode("utf-8", "replace")[: ESTOP_WHY_BYTES - 1]
    buf.raw = data + b"\0" * (ESTOP_WHY_BYTES - len(data))


def _read_why(buf: Any) -> tuple[str, str] | None:
    """(reason, source) written by the parent before it set the e-stop event, or None."""
    text = bytes(buf.raw).split(b"\0", 1)[0].decode("utf-8", "replace")
    if _US not in text:
        return None
    source, reason = text.split(_US, 1)
    return reason, source


def _child(spec: FlightSpec, shm_name: str, conn: Any, estop: Any, estop_t: Any,
           estop_why: Any = None) -> None:
    """The flight process's main: build the session, serve commands, report the result."""
    import logging
    import os

    if spec.stderr_path:  # before anything logs: a full-screen UI owns the terminal
        fd = os.open(spec.stderr_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        os.dup2(fd, 2)
        os.close(fd)

    from groundstation.errors import FlightError
    from groundstation.flight.session import FlightOptions, FlightSession
    from groundstation.flight.vehicle_info import VehicleInfo
    from groundstation.mission import loader

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("cflib.crazyflie.toccache").setLevel(logging.ERROR)  # no cache dir: fine
    shared = SharedStatus(shm_name)

    def estop_time() -> int | None:
        v = estop_t.value
        return int(v) if v > 0 else None

    session: FlightSession | None = None

    def on_sigint(_sig: int, _frame: Any) -> None:
        if estop_t.value <= 0:
            estop_t.value = time.monotonic_ns()
        if session is not None:
            session.emergency.reason = ("Ctrl-C", "SIGINT")
        estop.set()

    signal.signal(signal.SIGINT, on_sigint)
    try:
        mission, problems = loader.check_text(spec.mission_text, spec.mission_path)
        if mission is None:
            raise loader.MissionError(problems)
        session = FlightSession(mission, FlightOptions(**spec.options), estop_event=estop,
                                estop_time_ns=estop_time, status_sink=shared.write)
        if estop_why is not None:
            session.emergency.why_reader = lambda: _read_why(estop_why)
    except (FlightError, loader.MissionError, ValueError) as exc:
        code = getattr(exc, "exit_code", 2)
        conn.send(("result", FlightResult(False, code, str(exc)).to_dict()))
        shared.close()
        return

    send_lock = threading.Lock()

    def reply(msg: tuple[Any, ...]) -> None:  # two threads answer over one pipe
        with send_lock:
            conn.send(msg)

    info = VehicleInfo(lambda: session.cf, reply)

    def serve() -> None:
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                session.ui_lost()
                return
            cmd = msg[0]
            if cmd == OperatorCommand.HEARTBEAT:
                session.heartbeat()
            elif cmd == OperatorCommand.START:
                session.start()
            elif cmd == OperatorCommand.HOLD:
                session.hold()
            elif cmd == OperatorCommand.RESUME:
                session.resume()
            elif cmd == OperatorCommand.ABORT:
                session.abort()
            elif cmd == OperatorCommand.KEY:
                session.operator_input(msg[1], msg[2])
            elif cmd == "estop":
                session.emergency.reason = (msg[1], msg[2])
                estop.set()
            elif cmd == "info":
                info.request(*msg[1:])

    threading.Thread(target=serve, name="commands", daemon=True).start()
    result = session.run()
    info.stop()
    with contextlib.suppress(OSError, ValueError):
        reply(("result", result.to_dict()))
    shared.close()


class FlightProcess:
    """Parent-side handle of one flight running in its own process."""

    def __init__(self, mission_path: str | Path, options: dict[str, Any] | None = None,
                 mission_text: str | None = None, stderr_path: str | Path | None = None,
                 start_method: str = "spawn") -> None:
        """``start_method``: ``spawn`` (a fresh interpreter), or ``forkserver`` for a parent
        that lowered its own CPU priority after starting the fork server (the child is forked
        from the server and keeps the server's priority; see groundstation.tui.priority)."""
        path = str(mission_path)
        text = mission_text if mission_text is not None else Path(path).read_text(
            encoding="utf-8")
        self.spec = FlightSpec(path, text, dict(options or {}),
                               str(stderr_path) if stderr_path is not None else None)
        self._ctx = mp.get_context(start_method)
        self.estop_event = ProcessEvent(self._ctx)
        self._estop_t = self._ctx.Value("q", 0, lock=False)
        self._estop_why = self._ctx.Array("c", ESTOP_WHY_BYTES, lock=False)
        """Why the e-stop came, written before the event is set: the flight's e-stop thread
        wakes on the event and records this, not a placeholder the pipe would correct late."""
        self.shared = SharedStatus(create=True)
        self._conn, child_conn = self._ctx.Pipe()
        self._child_conn = child_conn
        self.process = self._ctx.Process(
            target=_child, name="groundstation-flight",
            args=(self.spec, self.shared.name, child_conn, self.estop_event, self._estop_t,
                  self._estop_why),
            daemon=False,
        )
        self._result: FlightResult | None = None
        self._send_lock = threading.Lock()
        self._inbox: deque[dict[str, Any]] = deque(maxlen=INBOX_KEEP)
        self._next_request = 0

    def start(self) -> FlightProcess:
        self.process.start()
        self._child_conn.close()
        return self

    # -- commands ------------------------------------------------------------------------
    def _send(self, *msg: Any) -> None:
        with self._send_lock, contextlib.suppress(OSError, ValueError):
            self._conn.send(msg)

    def command(self, name: str) -> None:
        """One of :class:`~groundstation.flight.operator.OperatorCommand`."""
        self._send(name)

    def key(self, key: str, action: str) -> None:
        self._send(OperatorCommand.KEY, key, action)

    def request_info(self, what: str, *args: Any) -> int:
        """Ask the Crazyflie something (:mod:`groundstation.flight.vehicle_info`); the answer
        arrives later in :meth:`info_replies` with this request id."""
        self._next_request += 1
        self._send("info", self._next_request, what, *args)
        return self._next_request

    def info_replies(self) -> list[dict[str, Any]]:
        """Answers (and pushed console text) received so far; each is returned once. They
        are read from the pipe by :meth:`poll_result`, so call that regularly."""
        out = list(self._inbox)
        self._inbox.clear()
        return out

    def estop(self, reason: str = "operator", source: str = "ui") -> None:
        """The emergency stop: the event (the shortest path), with the why and the time in
        shared memory just before it (a few hundred bytes), and the why on the pipe too."""
        if self._estop_t.value <= 0:
            self._estop_t.value = time.monotonic_ns()
            _write_why(self._estop_why, reason, source)
        self.estop_event.set()
        self._send("estop", reason, source)

    # -- state ---------------------------------------------------------------------------
    def status(self) -> tuple[int, FlightStatus | None]:
        return self.shared.read()

    @property
    def alive(self) -> bool:
        return self.process.is_alive()

    def poll_result(self, timeout_s: float = 0.0) -> FlightResult | None:
        if self._result is None:
            try:
                wait = timeout_s
                while self._result is None and self._conn.poll(wait):
                    kind, payload = self._conn.recv()
                    if kind == "result":
                        self._result = FlightResult.from_dict(payload)
                    else:
                        self._inbox.append(payload)
                    wait = 0.0  # drain what is there, then return
            except (EOFError, OSError):
                pass
        return self._result

    def wait(self, timeout_s: float | None = None) -> FlightResult:
        """The flight's result once it ends (a synthetic failure if the child died)."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while self._result is None:
            if self.poll_result(0.1) is not None:
                break
            if not self.process.is_alive() and not self._conn.poll(0.2):
                code = self.process.exitcode
                self._result = FlightResult(False, 1, f"flight process ended (exit code {code})"
                                            " without a result")
                break
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError("flight still running")
        self.process.join(5.0)
        return self._result

    def kill(self) -> None:
        """SIGKILL the flight process (tests: the watchdog must stop the drone)."""
        if self.process.pid is not None:
            self.process.kill()

    def close(self) -> None:
        if self.process.is_alive():
            self.process.join(1.0)
        with contextlib.suppress(OSError):
            self._conn.close()
        self.shared.close()
        self.shared.unlink()

    def __enter__(self) -> FlightProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        if self.process.is_alive():
            self.estop("handle closed while flying", "api")
            self.process.join(5.0)
            if self.process.is_alive():
                self.process.kill()
        self.close()
