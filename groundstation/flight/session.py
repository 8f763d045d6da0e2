"""FlightSession: one flight of one mission on one Crazyflie, through cflib.

This object runs inside the flight process (:mod:`groundstation.flight.process` starts it
there; docs/architecture.md, processes and threads), or in a script's own process for scripts
and lockstep tests. It orchestrates; the jobs live in modules named for them:

- :mod:`~groundstation.flight.link`: the cflib link (connect with a timeout and retries, link
  statistics, log blocks, parameter writes);
- :mod:`~groundstation.flight.pacing`: the control loop's absolute deadlines, the phase lock
  to the telemetry, overruns (skipped and counted, never bursted);
- :mod:`~groundstation.flight.tick`: one tick, snapshot → corrected state → failsafes →
  executor → controller (and the shadow) → safety envelope → RPYT setpoint;
- :mod:`~groundstation.flight.estimation`: the state corrections near and on the wall;
- :mod:`~groundstation.flight.commands`: what the commands do (start, hold, resume, abort,
  a failsafe's hold, land or cut);
- :mod:`~groundstation.flight.telemetry_out`: the recording's payloads, the log lines and
  events, the published :class:`FlightStatus`;
- :mod:`~groundstation.flight.result`: the :class:`FlightResult` at the end.

What stays here: the lifecycle (connect, preflight, fly, close), the command methods a UI
calls (from any thread: they only queue), and the **e-stop thread**: it sleeps on an event (a
``threading.Event`` or a ``multiprocessing.Event`` set by another process) and sends the
emergency stop the moment it is set, straight to the Crazyflie, whatever the loop, the UI or
the recorder are doing (it waits on none of them); afterwards the loop sends only stop
setpoints. While flying the loop feeds the firmware's emergency-stop watchdog, so a hung or
killed flight process stops the drone within about 1 s.
"""

from __future__ import annotations

import gc
import logging
import os
import threading
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from cflib.crazyflie import Crazyflie

from controllers import Controller, VehicleModel, load_config, make_controller
from groundstation.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, FlightError
from groundstation.flight import uri as uri_rules
from groundstation.flight.blind import BlindPolicy
from groundstation.flight.clock import Clock, ClockTimeBase, RealClock, VirtualClock
from groundstation.flight.commands import FlightCommands
from groundstation.flight.estimation import StateCorrector
from groundstation.flight.estop import EmergencyStop, EventLike
from groundstation.flight.link import Link, forget_sim_vehicle, sim_vehicle
from groundstation.flight.operator import OperatorCommand
from groundstation.flight.options import FlightOptions
from groundstation.flight.pacing import Pacer, wait_for
from groundstation.flight.result import FlightRecord, error_result, flight_result
from groundstation.flight.safety import FailsafeConfig, FailsafeMonitor, SafetyEnvelope
from groundstation.flight.stabilisation import StabilisationMode
from groundstation.flight.state import STATE_VARIABLES, measure
from groundstation.flight.status import FlightResult, FlightState, FlightStatus
from groundstation.flight.summary import FlightTrace
from groundstation.flight.telemetry_out import (
    FlightRecording,
    FlightReporter,
    StatusPublisher,
    TickTiming,
)
from groundstation.flight.telemetry_store import TelemetryStore
from groundstation.flight.tick import TickParts, TickPipeline
from groundstation.flight.timings import TickTimings
from groundstation.flight.transmission import Transmitter
from groundstation.flight.tumble_check import TumbleCheck
from groundstation.link import log_plan as plans
from groundstation.link import preflight as preflight_checks
from groundstation.mission.commands import CommandedExecutor
from groundstation.mission.executor import ExecutorOutput
from groundstation.mission.model import Mission
from groundstation.mission.phases import MissionPhase
from groundstation.recording import Recorder

log = logging.getLogger("groundstation.flight")

__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_OK", "FlightError", "FlightOptions",
           "FlightResult", "FlightSession", "FlightStatus", "TickTiming"]

STATE_TELEMETRY_TIMEOUT_S = 3.0
"""Longest wait in the preflight for every state variable's first sample (the log blocks run
at 100 Hz: a few periods are enough; this covers a slow radio's first packets)."""
BATTERY_TELEMETRY_TIMEOUT_S = 1.0
"""Longest wait for the battery's first sample (its block runs slower)."""
LOOP_JOIN_POLL_S = 0.1
"""The main thread joins the control loop in slices this long, so that it handles signals."""


class FlightSession:
    """Connect, preflight, fly one mission, record it; see the module docstring.

    Size: a little over the house's 25 methods because it is the flight's one public face:
    the command methods, the run steps and the few views scripts and tests read are its API,
    and each of them delegates to the modules named in the module docstring.
    """

    def __init__(
        self,
        mission: Mission,
        options: FlightOptions | None = None,
        *,
        estop_event: EventLike | None = None,
        estop_time_ns: Callable[[], int | None] | None = None,
        status_sink: Callable[[FlightStatus], None] | None = None,
    ) -> None:
        self.mission = mission
        self.options = opts = options or FlightOptions()
        self.speed = uri_rules.parse_speed(opts.speed)
        self.uri = uri_rules.resolve_uri(opts.uri)
        self.simulated = uri_rules.is_sim(self.uri)
        if self.simulated:
            vid = opts.vehicle_id or f"flight-{os.getpid()}-{id(self):x}"
            self.uri = uri_rules.sim_uri(self.uri, mission.world, seed=opts.seed,
                                         speed=self.speed, vehicle_id=vid)
        elif self.speed is None:
            raise FlightError("--speed max (lockstep) needs the simulator (sim://)", EXIT_BAD_INPUT)
        self.controller_kind = opts.controller or load_config(mission.controller).type or "chnn"
        self.shadow_kind = opts.shadow or mission.shadow_controller
        v = mission.vehicle
        self.model = VehicleModel(
            mass_kg=v.mass_kg, inertia_kgm2=v.inertia_kgm2, arm_m=v.arm_m,
            thrust_max_per_motor_n=v.thrust_max_per_motor_n, thrust_cap_cmd=v.thrust_cap_cmd)
        factory = opts.controller_factory or (lambda k, c, m: make_controller(k, c, m))
        try:
            self.controller: Controller = factory(self.controller_kind, mission.controller,
                                                  self.model)
            self.shadow: Controller | None = (
                factory(self.shadow_kind, mission.controller, self.model)
                if self.shadow_kind else None)
        except ValueError as exc:
            raise FlightError(f"controller: {exc}", EXIT_BAD_INPUT) from exc
        self.envelope = SafetyEnvelope.for_mission(mission)
        self.failsafes = FailsafeMonitor(
            mission, replace(FailsafeConfig.for_mission(mission), **opts.failsafe))
        self.transmitter = Transmitter(mission.transmission)
        self.period_ns = round(1e9 / mission.loop_rate_hz)
        self.clock: Clock = RealClock()
        self.vehicle: Any = None
        """The simulated vehicle (sim:// only): ground truth for the record and the summary."""
        self.store: TelemetryStore | None = None
        self.plan: Any = None
        self.executor: CommandedExecutor | None = None
        self.link = Link(self.uri, simulated=self.simulated,
                         connect_timeout_s=opts.connect_timeout_s,
                         connect_attempts=opts.connect_attempts,
                         toc_cache_dir=opts.toc_cache_dir, verbose=opts.verbose)
        self.recording = FlightRecording(self.controller_kind)
        self.reporter = FlightReporter(self.recording, StatusPublisher(status_sink),
                                       lambda: self.executor.phase if self.executor else "")
        self.events = self.reporter.events
        self.commands = FlightCommands(
            now_ns=lambda: self.clock.now_ns(), cf=lambda: self.link.cf,
            envelope=self.envelope, reporter=self.reporter,
            estop=lambda reason, source: self.emergency.trigger(reason, source),
            watch_heartbeat=opts.ui_heartbeat)
        self.corrector = StateCorrector(self.recording.event)
        self.blind = BlindPolicy(self.model)
        self.stabilisation = StabilisationMode(
            self.link, self.envelope, self.recording, self.reporter.log,
            lambda: self.executor.phase if self.executor else "",
            lambda: self.clock.lockstep)
        self.tumble_check = TumbleCheck(  # masked for the wall phase (tumble_check.py)
            self.link, self.recording, self.reporter.log, self.stabilisation,
            self.commands.mission_t_s, lambda: self.store)
        self.pacer: Pacer | None = None
        self.tick: TickPipeline | None = None
        self.trace = FlightTrace()
        self.preflight_lines: list[str] = []
        self.timings = TickTimings()
        """The ticks' timings: all counted, the recent kept (bounded memory)."""
        # the e-stop path: nothing in it waits on the loop, the UI or the recorder
        status = self.reporter.publisher.status
        self.emergency = EmergencyStop(
            estop_event, cf=lambda: self.link.cf, mission_t_s=self.commands.mission_t_s,
            recorder=lambda: self.recording.recorder,
            on_message=lambda text: setattr(status, "message", text),
            request_time_ns=estop_time_ns)
        self.estop_event = self.emergency.event
        self._done = threading.Event()
        self._recovery_line = ""
        """What ``--reboot``'s recovery did (:meth:`connect`), shown through the preflight."""
        self._finish_reason = ""
        self._result: FlightResult | None = None

    # -- views -----------------------------------------------------------------------------
    @property
    def cf(self) -> Crazyflie | None:
        return self.link.cf

    @property
    def status(self) -> FlightStatus:
        return self.reporter.publisher.status

    @property
    def estopped(self) -> bool:
        return self.emergency.fired

    @property
    def estop_info(self) -> dict[str, Any] | None:
        """reason, source, latency_ms, t_s of the e-stop (None: none)."""
        return self.emergency.info

    @property
    def overruns(self) -> int:
        return self.pacer.overruns if self.pacer is not None else 0

    @property
    def last_out(self) -> ExecutorOutput | None:
        """The executor's latest output (None before the first tick)."""
        return self.tick.last_out if self.tick is not None else None

    # -- commands (any thread) -----------------------------------------------------------
    def start(self) -> None:
        self.commands.put(OperatorCommand.START)

    def hold(self) -> None:
        self.commands.put(OperatorCommand.HOLD)

    def resume(self) -> None:
        self.commands.put(OperatorCommand.RESUME)

    def abort(self) -> None:
        """Land now; the mission then counts as failed."""
        self.commands.put(OperatorCommand.ABORT)

    def heartbeat(self) -> None:
        self.commands.heartbeat()

    def ui_lost(self) -> None:
        """The UI's pipe closed: the UI-loss failsafe applies at once."""
        self.commands.ui_lost = True

    def operator_input(self, key: str, action: str) -> None:
        self.commands.put(OperatorCommand.KEY, f"{key}\t{action}")

    def estop(self, reason: str = "operator", source: str = "api") -> None:
        """Emergency stop through the same path as every other: the e-stop event."""
        self.emergency.request(reason, source)

    # -- the whole flight ----------------------------------------------------------------
    def run(self) -> FlightResult:
        """Connect, preflight, fly, close; never raises for a flight problem."""
        try:
            self.connect()
            self.prepare()
            if self.options.auto_start:
                self.start()
            self.fly()
        except FlightError as exc:
            self._result = self._error(str(exc), exc.exit_code, exc.lines)
        except Exception as exc:  # a bug must still stop the drone and close the file
            log.exception("flight crashed")
            self.trigger_estop(f"flight error: {exc}", "flight")
            self._result = self._error(f"internal error: {exc!r}", EXIT_FAILED)
        finally:
            self.close()
        assert self._result is not None
        return self._result

    def connect(self) -> None:
        """The link (and, on sim://, the simulated vehicle and in lockstep its clock)."""
        Link.init_drivers(self.simulated)
        self.reporter.set_state(FlightState.CONNECTING, f"connecting to {self.uri}")
        if self.simulated:
            try:
                self.vehicle = sim_vehicle(self.uri)
            except ValueError as exc:
                raise FlightError(f"{self.uri}: {exc}", EXIT_BAD_INPUT) from exc
            if self.speed is None:
                self.clock = VirtualClock(self.vehicle.advance)
        self.link.open()
        if self.options.reboot:  # fly again without a power cycle
            from groundstation.flight.recovery import recover

            done = recover(self.link, log=self.reporter.log)
            self._recovery_line = done.line()
            self.reporter.log("warning" if done.action != "none" else "info", done.line())

    def prepare(self) -> None:
        """Plan and start the log blocks, start the recorder, run the preflight."""
        cf = self.cf
        assert cf is not None
        rep = self.reporter
        # the recovery's outcome stays on the status line through the preflight (a console
        # redraws at 5 Hz: the log line alone is overwritten before any frame shows it)
        after = self._recovery_line
        rep.set_state(FlightState.PREFLIGHT, f"preflight after {after}" if after else "preflight")
        self.store = store = TelemetryStore(self.clock.now_ns)
        try:
            self.plan = plans.plan_for_crazyflie(cf, plans.FLIGHT_NEEDS)
        except plans.LogPlanError as exc:
            raise FlightError(f"preflight: {exc}", EXIT_FAILED,
                              [f"FAIL log blocks: {exc}"]) from exc
        opts = self.options
        if opts.record:
            info = {"uri": self.uri, "controller": self.controller_kind,
                    "shadow": self.shadow_kind or "", "speed": str(opts.speed),
                    "seed": "" if opts.seed is None else str(opts.seed)}
            self.status.log_path = self.recording.start_recorder(
                Recorder(opts.log_dir, self.mission.name, flight_info=info,
                         mission_text=self.mission.text, timebase=ClockTimeBase(self.clock),
                         defer=opts.keep_recording is not None),
                self.plan, store, self.link.param_values(), cf, self.mission)
        self.link.start_log_blocks(self.plan, store.on_block)
        if not wait_for(self.clock, lambda: store.snapshot().has(*STATE_VARIABLES),
                        STATE_TELEMETRY_TIMEOUT_S):
            missing = [n for n in STATE_VARIABLES if n not in store.snapshot().values]
            raise FlightError(f"preflight: no state telemetry within "
                              f"{STATE_TELEMETRY_TIMEOUT_S:g} s (missing "
                              f"{', '.join(missing)})", EXIT_FAILED)
        wait_for(self.clock, lambda: store.snapshot().has("pm.vbat"), BATTERY_TELEMETRY_TIMEOUT_S)
        snap = store.snapshot()
        m = measure(snap, 0.0)
        report = preflight_checks.preflight(
            cf, self.mission, self.plan, require_decks=self.options.require_decks,
            battery_v=snap.get("pm.vbat"), position_m=tuple(float(a) for a in m.pos_m),
            supervisor_info=snap.get("supervisor.info"),
            wall_mu=preflight_checks.sim_wall_mu(self.vehicle))
        self.recording.firmware(report.firmware)
        self.tumble_check.preflight(report.firmware)  # 1 again if a lost link left it 0
        self.preflight_lines = report.lines()
        for line in self.preflight_lines:
            rep.log("info" if line.startswith("ok") else "error", f"preflight: {line}")
        if not report.ok:
            first = next((c for c in report.checks if not c.ok), None)
            why = first.message if first is not None else "failed"
            raise FlightError(f"preflight failed: {why}", EXIT_FAILED, self.preflight_lines)
        self.executor = CommandedExecutor(self.mission, m.pos_m, float(m.rpy_rad[2]))
        self.commands.executor = self.executor
        rep.set_state(FlightState.READY, "ready: " + ("taking off" if self.options.auto_start
                                             else "waiting for start"))

    # -- flying --------------------------------------------------------------------------
    def fly(self) -> None:
        """Run the loop and e-stop threads until the mission ends; blocks."""
        if self.executor is None:
            raise FlightError("fly() before prepare()")
        self.emergency.start(self._done)
        # Everything allocated so far (cflib, the TOCs, numba, the simulator) lives as long as
        # the flight: move it out of the collector's reach, so that a full collection during
        # the flight walks only what the flight allocates (tens of ms otherwise: an overrun)
        gc.collect()
        gc.freeze()
        if isinstance(self.clock, VirtualClock):
            self._loop_main()  # lockstep: the loop drives the simulator from this thread
        else:
            loop = threading.Thread(target=self._loop_main, name="control-loop", daemon=True)
            loop.start()
            while loop.is_alive():
                loop.join(LOOP_JOIN_POLL_S)
        self._done.set()
        self.emergency.retire()

    def trigger_estop(self, reason: str, source: str) -> None:
        """Send the emergency stop now (any thread); see :class:`EmergencyStop`."""
        self.emergency.trigger(reason, source)

    def _loop_main(self) -> None:
        try:
            self._loop()
        except Exception as exc:  # a bug in the loop must still stop the drone, then end
            log.exception("control loop crashed")
            self.trigger_estop(f"control loop error: {exc!r}", "flight")
            self.finish("control loop error", failed=True)
            self._stop_tail()

    def _loop(self) -> None:
        """Pace the ticks (:class:`Pacer`), apply the commands, then one tick each
        (:class:`TickPipeline`) until the mission ends, the flight is e-stopped, or it is
        aborted before take-off."""
        cf, store, ex = self.cf, self.store, self.executor
        assert cf is not None and store is not None and ex is not None
        clock = self.clock
        commands = self.commands
        dt_s = self.period_ns / 1e9
        self.tick = tick = TickPipeline(TickParts(
            cf=cf, clock=clock, store=store, executor=ex, failsafes=self.failsafes,
            corrector=self.corrector, blind=self.blind, controller=self.controller,
            shadow=self.shadow, stabilisation=self.stabilisation, tumble=self.tumble_check,
            envelope=self.envelope,
            transmitter=self.transmitter, commands=commands, reporter=self.reporter,
            trace=self.trace, truth=self.vehicle.truth if self.vehicle is not None else _none,
            link_stats=self.link.stats), self)
        self.pacer = pacer = Pacer(clock, self.period_ns, store,
                                   phase_locked=not isinstance(clock, VirtualClock),
                                   naive=self.options.pacing == "naive")
        max_s = self.options.max_duration_s
        on_tick, emergency, done = self.options.on_tick, self.emergency, self._done
        failsafes, timings, recording = self.failsafes, self.timings, self.recording
        while True:
            beat = pacer.wait()
            if beat.overrun:
                failsafes.note_overrun(commands.mission_t_s())
            if emergency.fired:
                self.finish("emergency stop", failed=True)
                self.reporter.set_state(FlightState.ESTOPPED,
                                        self.status.message or "emergency stop")
                self._stop_tail()
                return
            commands.drain()
            if not commands.started:
                if commands.abort_requested or commands.ui_lost:  # never took off: no landing
                    self.finish("aborted before take-off" if commands.abort_requested
                                else "the UI was lost before take-off", failed=True)
                    return
                self.reporter.publisher.idle(store.snapshot(), self.link.stats, self.controller)
                pacer.advance()
                continue
            start_ns = commands.start_t_ns
            t_s = max((beat.deadline_ns - start_ns) / 1e9 if start_ns is not None else 0.0, 0.0)
            outcome = tick.run(t_s, dt_s, beat.k)
            end = clock.now_ns()
            sent_ns = outcome.sent_ns
            timing = TickTiming(beat.k, beat.due_ns, beat.start_ns,
                                (sent_ns or end) - beat.start_ns,
                                (end - sent_ns) if sent_ns else 0, outcome.telemetry_age_ms,
                                beat.overrun)
            timings.append(timing)
            recording.timing(timing, pacer.overruns)
            if on_tick is not None:
                on_tick(self, t_s)
            if done.is_set() or ex.done:
                if not emergency.fired:
                    self._stop_tail()
                return
            if max_s is not None and t_s > max_s and not commands.abort_requested:
                self.reporter.log("warning", f"max duration {max_s:g} s reached: landing")
                commands.abort(t_s)
            pacer.advance()

    def finish(self, reason: str, failed: bool) -> None:
        """The flight ends for ``reason`` (the first one given counts). ``failed`` says
        whether that is a failure; the result's verdict itself comes from the criteria, the
        failsafes and the e-stop (:mod:`groundstation.flight.result`)."""
        if not self._finish_reason:
            self._finish_reason = reason
        self._done.set()

    def _stop_tail(self) -> None:
        if self.cf is not None:
            self.commands.stop_tail(self.clock, self.period_ns, self.stabilisation,
                                    self.estopped)
            self.tumble_check.restore_now("the flight's end" if not self.estopped
                                          else "after the emergency stop")

    # -- the end ---------------------------------------------------------------------------
    def close(self) -> FlightResult | None:
        """Stop the link and the recorder, and compute the result (idempotent)."""
        self._done.set()
        if self._result is None:
            self._result = self._compute_result()
        self.tumble_check.restore_now("the session's close", final=True)
        self.link.close()
        rec = self.recording.recorder
        if rec is not None:
            reason = "estop" if self.estopped else ("failed" if not self._result.ok
                                                    else "completed")
            self.recording.event({"event": "flight_end", "detail": self._result.reason,
                                  "phase": MissionPhase.GROUND})
            keep = self.options.keep_recording
            kept = keep is None or keep(self._result)
            path = rec.close(reason, keep=kept)
            self._result.log_path = str(path) if path else (str(rec.part_path) if kept else None)
            self.status.log_path = self._result.log_path or ""
            self.recording.recorder = None
        if self.simulated and self.options.vehicle_id is None:
            forget_sim_vehicle(self.uri)
        st = self.status
        if st.state != FlightState.ESTOPPED:
            st.state = FlightState.DONE if self._result.ok else FlightState.FAILED
        st.message = self._result.reason
        self.reporter.publisher.push()
        return self._result

    def _error(self, reason: str, code: int, lines: list[str] | None = None) -> FlightResult:
        return error_result(self.mission, self.uri, self.controller_kind, reason, code,
                            lines or self.preflight_lines)

    def _compute_result(self) -> FlightResult:
        if self.executor is None:
            return self._error(self._finish_reason or "not flown", EXIT_FAILED)
        pacer = self.pacer
        return flight_result(FlightRecord(
            mission=self.mission, uri=self.uri, controller_kind=self.controller_kind,
            trace=self.trace, events=self.events, executor=self.executor, vehicle=self.vehicle,
            timings=self.timings, overruns=self.overruns,
            skipped_ticks=pacer.skipped_ticks if pacer is not None else 0,
            loop_counters={"setpoints_sent": self.transmitter.sent,
                           "setpoints_skipped": self.transmitter.skipped,
                           "nan_guards": self.envelope.nan_guards},
            link_stats=self.link.stats, plan=self.plan, preflight_lines=self.preflight_lines,
            failsafe_history=self.failsafes.history, estop_info=self.estop_info,
            estopped=self.estopped, abort_requested=self.commands.abort_requested))

def _none() -> None:
    """The ground truth on hardware: none."""
    return None
