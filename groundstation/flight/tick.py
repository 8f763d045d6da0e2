"""One control tick: measure → correct → failsafes → executor → controller → envelope → send.

Then, after the send so that nothing delays the real command: the shadow controller, the
recording, the trace and the published status (docs/architecture.md, the tick pipeline).

- *measure*: the telemetry store's snapshot in SI and the project's signs
  (:func:`~groundstation.flight.state.measure`, docs/frames.md);
- *correct*: the estimation's corrections near and on the wall
  (:class:`~groundstation.flight.estimation.StateCorrector`); the failsafes see their own
  view of the result (the touch height while pitching on the wall);
- *failsafes*: each new one is applied (:class:`~groundstation.flight.commands.FlightCommands`:
  hold, land or cut) before anything else;
- *executor*: the mission's reference and events; without a state (link loss, NaN) it gets
  none, and the blind policy (:mod:`groundstation.flight.blind`) replaces the controller;
- *controller*: the command; a stabilisation-mode switch first if it changes mode, and on
  the wall phase's edges the firmware's tumble check switch
  (:mod:`~groundstation.flight.tumble_check`);
- *envelope*: the command made finite, in range and rate-limited
  (:class:`~groundstation.flight.safety.SafetyEnvelope`);
- *send*: when the transmission mode says so (always while blind or held), and the
  emergency-stop watchdog's keepalive every ``WATCHDOG_FEED_EVERY`` ticks.

An e-stop fired by the e-stop thread during the tick stops it before the send: nothing more
leaves but the stop tail.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

from cflib.crazyflie import Crazyflie

from controllers import Command, Controller
from groundstation.flight.blind import BlindPolicy
from groundstation.flight.clock import Clock
from groundstation.flight.commands import FlightCommands
from groundstation.flight.estimation import CorrectionContext, StateCorrector
from groundstation.flight.safety import FailsafeMonitor, SafetyEnvelope, Setpoint
from groundstation.flight.stabilisation import StabilisationMode
from groundstation.flight.state import Measured
from groundstation.flight.summary import FlightTrace
from groundstation.flight.telemetry_out import FlightReporter, TickTiming
from groundstation.flight.telemetry_store import TelemetryStore
from groundstation.flight.transmission import Transmitter
from groundstation.flight.tumble_check import FRESH_STATE_MS, TumbleCheck
from groundstation.mission.commands import CommandedExecutor
from groundstation.mission.executor import Action, ExecutorOutput

log = logging.getLogger("groundstation.flight")

WATCHDOG_FEED_EVERY = 2
"""Ticks between emergency-stop watchdog keepalives (20 ms at 100 Hz; the firmware's is 1 s)."""
_CUT = Action.CUT


class TickHost(Protocol):
    """What a tick needs of the flight around it (the :class:`FlightSession`)."""

    @property
    def estopped(self) -> bool: ...
    @property
    def timings(self) -> Sequence[TickTiming]: ...
    @property
    def overruns(self) -> int: ...

    def trigger_estop(self, reason: str, source: str) -> None: ...
    def finish(self, reason: str, failed: bool) -> None: ...


class TickOutcome(NamedTuple):
    """What the loop keeps of a tick (one a tick: a named tuple)."""

    sent: Setpoint | None
    """The setpoint sent, or None (none sent, or the tick ended early)."""
    telemetry_age_ms: float
    """The state sample's age at the start of the tick (inf without one)."""
    sent_ns: int
    """Clock time just after the send, or 0."""


_new = tuple.__new__
"""``_new(TickOutcome, (sent, telemetry_age_ms, sent_ns))``: without the named tuple's
keyword-capable ``__new__`` (a third of the cost, once a tick)."""


@dataclass(slots=True)
class TickParts:
    """The collaborators of a tick (built by the session once the preflight has passed)."""

    cf: Crazyflie
    clock: Clock
    store: TelemetryStore
    executor: CommandedExecutor
    failsafes: FailsafeMonitor
    corrector: StateCorrector
    blind: BlindPolicy
    controller: Controller
    shadow: Controller | None
    stabilisation: StabilisationMode
    tumble: TumbleCheck
    envelope: SafetyEnvelope
    transmitter: Transmitter
    commands: FlightCommands
    reporter: FlightReporter
    trace: FlightTrace
    truth: Callable[[], Any]
    link_stats: dict[str, float]


class TickPipeline:
    """One tick at a time (see the module docstring); :attr:`last_out` is the executor's
    latest output (None before the first tick)."""

    def __init__(self, parts: TickParts, host: TickHost) -> None:
        self.p = parts
        self.host = host
        self.last_out: ExecutorOutput | None = None

    def run(self, t_s: float, dt_s: float, k: int) -> TickOutcome:
        """Tick ``k`` at mission time ``t_s`` (s), ``dt_s`` the period."""
        p, host = self.p, self.host
        ex = p.executor
        corrector = p.corrector
        failsafes = p.failsafes
        snap = p.store.snapshot()
        age_ms = snap.age_of_ms("stateEstimate.x")
        phase = ex.phase  # (measuring does not change it)
        ctx = CorrectionContext.of(ex, self.last_out, phase)
        m = corrector.measure(snap, t_s, ctx)
        commands = p.commands
        ui_age = commands.ui_age_s()
        new = failsafes.check(t_s, phase, corrector.fence_view(m, ctx), age_ms / 1e3, ui_age,
                              commands.armed)
        for fs in new:  # usually none
            commands.apply_failsafe(fs, t_s, self.last_out)
            if host.estopped:
                return TickOutcome(None, age_ms, 0)
        blind_policy = p.blind
        blind = blind_policy.is_blind(failsafes.active)
        out = ex.update(t_s, None if blind else m.telemetry)
        self.last_out = out
        reporter = p.reporter
        if out.events:
            reporter.emit(out.events, out.phase)
        if out.action == _CUT:
            host.trigger_estop(f"mission step {out.step_name}: on_failure cut", "mission")
            return TickOutcome(None, age_ms, 0)
        if out.done:
            host.finish("mission failed" if out.failed else "mission complete", out.failed)
            return TickOutcome(None, age_ms, 0)
        contact = ex.detector.contact
        stab = p.stabilisation
        envelope = p.envelope
        if blind:  # no state: the controller would only learn from a stale one
            cmd = blind_policy.command(out.phase, t_s, envelope.last, stab.rate, failsafes.active)
        else:
            blind_policy.clear()
            cmd = self.control(p.controller, m, out, t_s, dt_s, contact)
        tumble = p.tumble  # the wall phase's edges, and the ticks while a restore is owed
        on_wall = out.reference.stage.on_wall
        if on_wall != tumble.wall or tumble.owed:
            tumble.update(on_wall, m, not blind and age_ms <= FRESH_STATE_MS, t_s)
        if cmd.rate_mode != stab.rate and not stab.switch(cmd.rate_mode, m):
            last = envelope.last  # not confirmed: keep what the firmware understands
            cmd = Command(last.roll_deg, last.pitch_deg, 0.0, last.thrust,
                          frozenset({"mode_switch_failed"}), stab.rate)
        sp = envelope.apply(cmd.roll_deg, cmd.pitch_deg, cmd.yawrate_dps, cmd.thrust,
                            out.reference.phase, dt_s, cmd.rate_mode)
        sent_ns = self._send(sp, t_s, k, force=blind or commands.held)
        if sent_ns is None:  # the e-stop thread fired during this tick: nothing more leaves
            return TickOutcome(None, age_ms, 0)
        sent = sent_ns > 0
        recording = reporter.recording
        shadow = p.shadow
        if shadow is not None:  # after the send: it must not delay the real command
            shadow_cmd = self.control(shadow, m, out, t_s, dt_s, contact)
            recording.shadow(_new(Setpoint, (*shadow_cmd.as_setpoint(), shadow_cmd.flags,
                                             shadow_cmd.rate_mode)), shadow.internals())
        truth = p.truth()  # once a tick: the recording and the trace share it
        recording.tick(t_s, m, out, sp, sent, p.controller, truth, p.link_stats)
        p.trace.add(t_s, m, out, sp, ex.detector, truth)
        reporter.publisher.tick(t_s, m, out, sp, snap, age_ms, executor=ex,
                                held=commands.held, timings=host.timings,
                                overruns=host.overruns, recorder=recording.recorder,
                                link_stats=p.link_stats, ctl=p.controller)
        return _new(TickOutcome, (sp if sent else None, age_ms, sent_ns))

    def _send(self, sp: Setpoint, t_s: float, k: int, *, force: bool) -> int | None:
        """Send ``sp`` if the transmission mode says so; feed the watchdog. Returns the clock
        time just after the send (0: not sent), None if the e-stop has fired. Both go through
        cflib's own calls (``Commander.send_setpoint``,
        ``Supervisor.send_emergency_stop_watchdog``)."""
        if self.host.estopped:
            return None
        p = self.p
        transmitter = p.transmitter
        sent_ns = 0
        if transmitter.should_send(sp, t_s, force):
            p.cf.commander.send_setpoint(sp.roll_deg, sp.pitch_deg, sp.yawrate_dps, sp.thrust)
            sent_ns = p.clock.now_ns()
            transmitter.mark_sent(sp, t_s)
        else:
            transmitter.mark_skipped()
        if k % WATCHDOG_FEED_EVERY == 0:
            p.cf.supervisor.send_emergency_stop_watchdog()
        return sent_ns

    def control(self, ctl: Controller, m: Measured, out: ExecutorOutput, t_s: float,
                dt_s: float, contact: bool) -> Command:
        """``ctl``'s command; a controller that raises gets a safe command in its place."""
        try:
            return ctl.update(m.vehicle_state(t_s, contact), out.reference, dt_s)
        except Exception as exc:  # never let a controller bug leave the loop without output
            log.error("controller %s failed: %s", getattr(ctl, "name", "?"), exc)
            last = self.p.envelope.last
            if self.p.stabilisation.rate:  # hold still
                return Command(0.0, 0.0, 0.0, last.thrust, frozenset({"controller_error"}), True)
            return Command(last.roll_deg, last.pitch_deg, 0.0, last.thrust,
                           frozenset({"controller_error"}))

