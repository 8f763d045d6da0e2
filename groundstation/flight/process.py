"""The flight in a process of its own (design.md §2), and the handle a UI or runner holds.

Measured on these 2-core machines, a 100 Hz loop beside a UI is late by up to 120 ms; in its
own process it stays within about 1 ms. :class:`FlightProcess` starts
:class:`~groundstation.flight.session.FlightSession` in a ``spawn``-ed child and gives the
parent three channels, none of which can block the flight:

- **e-stop**: a ``multiprocessing.Event`` (plus the request time, for the latency figure) that
  the child's e-stop thread sleeps on; setting it is the shortest path to the motors;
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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from groundstation.flight.shared import SharedStatus
from groundstation.flight.status import FlightResult, FlightStatus


@dataclass(frozen=True)
class FlightSpec:
    """Everything the child needs, picklable: the mission travels as its file and text."""

    mission_path: str
    mission_text: str
    options: dict[str, Any]


def _child(spec: FlightSpec, shm_name: str, conn: Any, estop: Any, estop_t: Any) -> None:
    """The flight process's main: build the session, serve commands, report the result."""
    import logging

    from groundstation.flight.session import FlightError, FlightOptions, FlightSession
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
            session._estop_reason = ("Ctrl-C", "SIGINT")
        estop.set()

    signal.signal(signal.SIGINT, on_sigint)
    try:
        mission, problems = loader.check_text(spec.mission_text, spec.mission_path)
        if mission is None:
            raise loader.MissionError(problems)
        session = FlightSession(mission, FlightOptions(**spec.options), estop_event=estop,
                                estop_time_ns=estop_time, status_sink=shared.write)
    except (FlightError, loader.MissionError, ValueError) as exc:
        code = getattr(exc, "exit_code", 2)
        conn.send(("result", FlightResult(False, code, str(exc)).to_dict()))
        shared.close()
        return

    def serve() -> None:
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                session.ui_lost()
                return
            cmd = msg[0]
            if cmd == "heartbeat":
                session.heartbeat()
            elif cmd == "start":
                session.start()
            elif cmd == "hold":
                session.hold()
            elif cmd == "resume":
                session.resume()
            elif cmd == "abort":
                session.abort()
            elif cmd == "key":
                session.operator_input(msg[1], msg[2])
            elif cmd == "estop":
                session._estop_reason = (msg[1], msg[2])
                estop.set()

    threading.Thread(target=serve, name="commands", daemon=True).start()
    result = session.run()
    with contextlib.suppress(OSError, ValueError):
        conn.send(("result", result.to_dict()))
    shared.close()


class FlightProcess:
    """Parent-side handle of one flight running in its own process."""

    def __init__(self, mission_path: str | Path, options: dict[str, Any] | None = None,
                 mission_text: str | None = None) -> None:
        path = str(mission_path)
        text = mission_text if mission_text is not None else Path(path).read_text(
            encoding="utf-8")
        self.spec = FlightSpec(path, text, dict(options or {}))
        self._ctx = mp.get_context("spawn")
        self.estop_event = self._ctx.Event()
        self._estop_t = self._ctx.Value("q", 0, lock=False)
        self.shared = SharedStatus(create=True)
        self._conn, child_conn = self._ctx.Pipe()
        self._child_conn = child_conn
        self.process = self._ctx.Process(
            target=_child, name="groundstation-flight",
            args=(self.spec, self.shared.name, child_conn, self.estop_event, self._estop_t),
            daemon=False,
        )
        self._result: FlightResult | None = None
        self._send_lock = threading.Lock()

    def start(self) -> FlightProcess:
        self.process.start()
        self._child_conn.close()
        return self

    # -- commands ------------------------------------------------------------------------
    def _send(self, *msg: Any) -> None:
        with self._send_lock, contextlib.suppress(OSError, ValueError):
            self._conn.send(msg)

    def command(self, name: str) -> None:
        """start | hold | resume | abort | heartbeat."""
        self._send(name)

    def key(self, key: str, action: str) -> None:
        self._send("key", key, action)

    def estop(self, reason: str = "operator", source: str = "ui") -> None:
        """The emergency stop: the event first (the shortest path), then the why."""
        if self._estop_t.value <= 0:
            self._estop_t.value = time.monotonic_ns()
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
                if self._conn.poll(timeout_s):
                    kind, payload = self._conn.recv()
                    if kind == "result":
                        self._result = FlightResult.from_dict(payload)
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
