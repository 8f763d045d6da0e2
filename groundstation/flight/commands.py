"""The flight's commands: from a UI (queued from any thread, applied by the control loop at
the start of a tick) and from the failsafes (applied within the tick that found them).

- ``start``: the thrust unlock, then the mission clock starts (:meth:`FlightCommands.begin`);
- ``hold`` / ``resume``: the executor holds the reference where it is, then goes on;
- ``abort``: land now, the mission counts as failed (before take-off: the flight just ends);
- ``key``: an operator's key, recorded (``/operator/input``);
- a failsafe: recorded, then its policy: ``cut`` (the e-stop), ``land`` or ``hold``.

The heartbeat and the UI's loss feed the UI-loss failsafe (:meth:`FlightCommands.ui_age_s`).
The e-stop is not a command: it has its own thread and event (the session's).
"""

from __future__ import annotations

import logging
import math
import queue
from collections.abc import Callable
from typing import Any

from groundstation.flight.clock import Clock
from groundstation.flight.operator import OperatorCommand
from groundstation.flight.safety import IDLE, Failsafe, SafetyEnvelope, Setpoint
from groundstation.flight.stabilisation import StabilisationMode
from groundstation.flight.status import FlightState
from groundstation.flight.telemetry_out import FlightReporter
from groundstation.mission.commands import CommandedExecutor
from groundstation.mission.model import FailurePolicy

log = logging.getLogger("groundstation.flight")

UNLOCK_PACKETS = 3
"""Copies of the thrust-unlock setpoint (at 10 % loss all three are lost once in 1000)."""
STOP_TAIL_S = 0.3
"""After the end (landed, cut or e-stopped) stop setpoints keep going out this long."""


class FlightCommands:
    """The commands' state (held, armed, started, the mission clock's start) and their effect
    on the executor, the envelope and the Crazyflie."""

    def __init__(self, *, now_ns: Callable[[], int], cf: Callable[[], Any],
                 envelope: SafetyEnvelope, reporter: FlightReporter,
                 estop: Callable[[str, str], None], watch_heartbeat: bool) -> None:
        self._now_ns = now_ns
        self._cf = cf
        self._envelope = envelope
        self._reporter = reporter
        self._estop = estop
        self._watch_heartbeat = watch_heartbeat
        self._queue: queue.SimpleQueue[tuple[str, str]] = queue.SimpleQueue()
        self.executor: CommandedExecutor | None = None
        """Set once the preflight has passed."""
        self.held = False
        self.armed = False
        """The thrust is unlocked and the stop tail has not ended."""
        self.started = False
        self.start_t_ns: int | None = None
        """Clock time of the take-off: mission time 0."""
        self.abort_requested = False
        self.ui_lost = False
        self.last_heartbeat_ns: int | None = None

    # -- any thread ------------------------------------------------------------------------
    def put(self, command: str, arg: str = "") -> None:
        self._queue.put((command, arg))

    def heartbeat(self) -> None:
        self.last_heartbeat_ns = self._now_ns()

    def mission_t_s(self) -> float:
        """Seconds since the take-off (0 before it)."""
        if self.start_t_ns is None:
            return 0.0
        return (self._now_ns() - self.start_t_ns) / 1e9

    def ui_age_s(self) -> float | None:
        """The UI-loss failsafe's input: inf once the UI's pipe closed, else (when heartbeats
        are watched) the seconds since the last one, counted from the take-off if none came;
        None when nobody watches."""
        if self.ui_lost:  # the pipe to the UI (or the headless runner) closed: it died
            return math.inf
        if self._watch_heartbeat:  # never heard from: count from the start
            since = self.last_heartbeat_ns or self.start_t_ns or self._now_ns()
            return (self._now_ns() - since) / 1e9
        return None

    # -- the control loop ------------------------------------------------------------------
    def drain(self) -> None:
        """Apply every queued command, in order. Called every tick: without a command (the
        usual tick) it is one look at the queue; the e-stop never comes this way."""
        q = self._queue
        if q.empty():
            return
        while True:
            try:
                cmd, arg = q.get_nowait()
            except queue.Empty:
                return
            t_s = self.mission_t_s()
            self._reporter.recording.record("/operator/input", {
                "command": cmd, "key": arg.split("\t")[0], "action": arg.split("\t")[-1],
                "estop": False})
            ex = self.executor
            if cmd == OperatorCommand.START and not self.started:
                self.begin()
            elif cmd == OperatorCommand.HOLD and self.started and not self.held:
                self.hold(t_s, "operator")
            elif cmd == OperatorCommand.RESUME and self.held and ex is not None:
                evs = ex.resume(t_s)
                if evs:
                    self.held = False
                    self._reporter.emit(evs)
                    self._reporter.set_state(FlightState.FLYING, "resumed")
            elif cmd == OperatorCommand.ABORT and self.started:
                self.abort(t_s)
            elif cmd == OperatorCommand.ABORT:
                self.abort_requested = True  # before take-off: the loop ends the flight

    def begin(self) -> None:
        """Thrust unlock, then the mission clock starts. The zero setpoint goes out
        ``UNLOCK_PACKETS`` times: setpoints are not acknowledged end to end, and a lost
        unlock leaves the thrust locked for the whole take-off."""
        cf = self._cf()
        assert cf is not None
        for _ in range(UNLOCK_PACKETS):
            cf.commander.send_setpoint(0.0, 0.0, 0.0, 0)
        self._reporter.recording.setpoint(IDLE, "unlock")
        self._envelope.reset_to(IDLE)
        self.start_t_ns = self._now_ns()
        self.started = True
        self.armed = True
        self._reporter.set_state(FlightState.FLYING, "taking off")

    def stop_tail(self, clock: Clock, period_ns: int, stabilisation: StabilisationMode,
                  estopped: bool) -> None:
        """Motors off at the end, the counterpart of :meth:`begin`: stop setpoints for
        ``STOP_TAIL_S`` (the drone is on the floor), paced by ``clock`` at the loop's period,
        and the stabilisation mode back to the firmware's default (angle) unless e-stopped."""
        cf = self._cf()
        if stabilisation.rate and not estopped:
            stabilisation.switch(False)
        n = max(1, int(STOP_TAIL_S * 1e9 / period_ns))
        t = clock.now_ns()
        for i in range(n):
            try:
                cf.commander.send_stop_setpoint()
            except Exception as exc:  # a dead link raises anything; keep the tail's timing
                log.debug("stop setpoint: %r", exc)
            if i == 0:
                self._reporter.recording.setpoint(Setpoint(0.0, 0.0, 0.0, 0), "stop")
            t += period_ns
            clock.sleep_until_ns(t)
        self.armed = False

    def hold(self, t_s: float, why: str) -> None:
        assert self.executor is not None
        self.held = True
        self._reporter.emit(self.executor.hold(t_s, why))
        self._reporter.set_state(FlightState.HELD, f"holding ({why})")

    def abort(self, t_s: float) -> None:
        """Land now; the mission then counts as failed."""
        assert self.executor is not None
        self.abort_requested = True
        self.held = False
        self._reporter.emit(self.executor.land(t_s, "abort", fail=True))
        self._reporter.set_state(FlightState.LANDING, "aborting: landing")

    def apply_failsafe(self, fs: Failsafe, t_s: float, last_out: Any) -> None:
        """Record a new failsafe and do what its policy says: cut (e-stop), land or hold."""
        ex = self.executor
        assert ex is not None
        rep = self._reporter
        detail = f"{fs.cause}: {fs.detail}; policy {fs.policy} ({fs.phase} phase)"
        rep.recording.event({"event": "failsafe", "detail": detail, "phase": fs.phase,
                             "step_index": last_out.step_index if last_out else 0,
                             "step_name": last_out.step_name if last_out else ""})
        rep.events.append({"t_s": round(t_s, 3), "event": "failsafe", "detail": detail})
        rep.log("warning", f"FAILSAFE {detail}")
        rep.publisher.status.failsafe = f"{fs.cause} -> {fs.policy}"
        rep.recording.critical()
        if fs.policy == FailurePolicy.CUT:
            self._estop(f"failsafe {fs.cause}: {fs.detail}", "failsafe")
        elif fs.policy == FailurePolicy.LAND:
            if not ex.done:
                self.held = False
                rep.emit(ex.land(t_s, f"failsafe {fs.cause}", fail=True))
                rep.set_state(FlightState.LANDING, f"failsafe {fs.cause}: landing")
        elif fs.policy == FailurePolicy.HOLD and not self.held:
            self.hold(t_s, f"failsafe {fs.cause}")
