"""FlightSession: one flight of one mission on one Crazyflie, through cflib.

This object runs inside the flight process (design.md §2; :mod:`groundstation.flight.process`
starts it there), or in a script's own process for scripts and lockstep tests. It owns:

- the cflib link (connect with a timeout and retries: cflib alone waits forever on a lost
  reply), the preflight, and the log blocks feeding the :class:`TelemetryStore`;
- the **control-loop thread**: absolute deadlines at the mission's rate; every tick snapshot →
  state → executor → controller (and the shadow controller) → safety envelope → RPYT
  setpoint (periodic or event-triggered); overruns are skipped and counted, never bursted;
- the **e-stop thread**: it sleeps on an event (a ``threading.Event`` or a
  ``multiprocessing.Event`` set by another process) and sends the emergency stop the moment it
  is set, whatever the loop is doing; afterwards the loop sends only stop setpoints. While
  flying the loop feeds the firmware's emergency-stop watchdog, so a hung or killed flight
  process stops the drone within about 1 s;
- the failsafes (:mod:`groundstation.flight.safety`), commands from a UI (start, hold,
  resume, abort, heartbeat) and the published :class:`FlightStatus`;
- the recording: every sample, setpoint, reference, controller internal, event, command, link
  statistic and per-tick timing goes to the :class:`Recorder` (its own thread, never waited on).
"""

from __future__ import annotations

import gc
import logging
import math
import os
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from cflib.crazyflie import Crazyflie

import groundstation.sim  # noqa: F401  (registers sim:// with cflib)
from controllers import Command, Controller, VehicleModel, load_config, make_controller
from groundstation.flight import uri as uri_rules
from groundstation.flight.clock import Clock, ClockTimeBase, RealClock, VirtualClock
from groundstation.flight.height_guard import HeightGuard
from groundstation.flight.safety import (
    IDLE,
    Failsafe,
    FailsafeConfig,
    FailsafeMonitor,
    SafetyEnvelope,
    Setpoint,
)
from groundstation.flight.state import STATE_VARIABLES, Measured, measure
from groundstation.flight.status import FlightResult, FlightStatus
from groundstation.flight.summary import FlightTrace, summarise
from groundstation.flight.telemetry_store import TelemetryStore
from groundstation.flight.transmission import Transmitter
from groundstation.flight.wall_aiding import WallAiding
from groundstation.link import log_plan as plans
from groundstation.link import preflight as preflight_checks
from groundstation.link import toc_cache
from groundstation.mission.commands import CommandedExecutor
from groundstation.mission.executor import ExecutorOutput
from groundstation.mission.model import Mission
from groundstation.recording import Recorder
from groundstation.recording.foxglove_messages import frame_transform, pose_in_frame
from groundstation.sim.physics import quaternion_from_euler

log = logging.getLogger("groundstation.flight")

UNLOCK_PACKETS = 3
"""Copies of the thrust-unlock setpoint (at 10 % loss all three are lost once in 1000)."""

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
WATCHDOG_FEED_EVERY = 2
"""Ticks between emergency-stop watchdog keepalives (20 ms at 100 Hz; the firmware's is 1 s)."""
STOP_TAIL_S = 0.3
"""After the end (landed, cut or e-stopped) stop setpoints keep going out this long."""
LINK_STATS_PERIOD_S = 1.0
TRIGGER_WINDOW_NS = 8_000_000
"""Real time: the loop waits up to this long before a deadline for the state sample; the phase
lock keeps arrivals mid-window, so ±4 ms of radio and scheduling jitter still catch the tick."""
REANCHOR_SETTLE_S = 0.5
"""After the wall the position stays pinned this long while the flow deck's velocity
settles (the onboard estimate's drifted velocity is corrected in a few frames)."""
WALL_STAGES = ("contact-pitch", "contact-hold", "wall-leave", "wall-settle", "wall-climb")
"""``Reference.stage`` while the vehicle is on the wall (or leaving it)."""
MODE_SWITCH_TIMEOUT_S = 0.2
"""Longest wait for the Crazyflie to confirm a stabilisation-mode switch."""
PHASE_STEP_NS = 20_000
"""Largest shift of the loop's phase per tick when locking onto the telemetry."""
CONSOLE_EVERY = 5
"""Ticks between refreshes of the operator console's extra status fields (20 Hz at 100 Hz:
a UI draws numbers at most that fast, and the controller's internals cost a few µs)."""


class FlightError(Exception):
    """A flight that could not start: bad input, no link, preflight failure (one line)."""

    def __init__(self, message: str, exit_code: int = EXIT_FAILED, lines: list[str] | None = None):
        super().__init__(message)
        self.exit_code = exit_code
        self.lines = lines or []


class EventLike(Protocol):
    def is_set(self) -> bool: ...
    def set(self) -> None: ...
    def wait(self, timeout: float | None = None) -> bool: ...


@dataclass
class FlightOptions:
    uri: str | None = None
    """None: ``CFLIB_URI`` or ``sim://`` (design.md §4)."""
    controller: str | None = None
    """Overrides the mission's ``controller.type``."""
    shadow: str | None = None
    """A second controller run on the same state every tick, recorded, never sent."""
    speed: str | float = 1
    """Real-time factor (sim:// only; hardware is always 1), or ``max`` = lockstep."""
    seed: int | None = None
    log_dir: str | Path = "logs"
    record: bool = True
    connect_timeout_s: float = 10.0
    connect_attempts: int = 3
    toc_cache_dir: str | None = None
    """Where cflib keeps the TOCs between connections (hardware only; None: the default,
    ``~/.cache/groundstation/toc``; "": none). See :mod:`groundstation.link.toc_cache`."""
    auto_start: bool = True
    """Take off as soon as the preflight passes (headless); a UI sends ``start`` instead."""
    ui_heartbeat: bool = False
    """Apply the UI-loss failsafe when heartbeats stop."""
    require_decks: bool = True
    failsafe: dict[str, float] = field(default_factory=dict)
    """Overrides of :class:`FailsafeConfig` fields."""
    max_duration_s: float | None = None
    """Safety net for scripts: abort (land) after this long; None = the mission's own limits."""
    vehicle_id: str | None = None
    """sim:// vehicle name (default: unique per flight)."""
    controller_factory: Callable[[str, dict[str, Any], VehicleModel], Controller] | None = None
    """For tests and research scripts: build controllers yourself."""
    pacing: str = "deadline"
    """``deadline`` (absolute deadlines, phase-locked to the telemetry in real time), or
    ``naive``: ``sleep(period)`` after each tick, the common script pattern; only the
    benchmark's baseline uses it."""
    on_tick: Callable[[FlightSession, float], None] | None = None
    """Called by the loop every tick (tests: fault injection at a given time). Keep it cheap."""


@dataclass(frozen=True, slots=True)
class TickTiming:
    tick: int
    scheduled_ns: int
    start_ns: int
    compute_ns: int
    send_ns: int
    telemetry_age_ms: float
    overrun: bool


class FlightSession:
    """Connect, preflight, fly one mission, record it; see the module docstring."""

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
        self.options = options or FlightOptions()
        opts = self.options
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
        model = VehicleModel(
            mass_kg=mission.vehicle.mass_kg, inertia_kgm2=mission.vehicle.inertia_kgm2,
            arm_m=mission.vehicle.arm_m,
            thrust_max_per_motor_n=mission.vehicle.thrust_max_per_motor_n,
            thrust_cap_cmd=mission.vehicle.thrust_cap_cmd,
        )
        self.model = model
        factory = opts.controller_factory or (lambda k, c, m: make_controller(k, c, m))
        try:
            self.controller: Controller = factory(self.controller_kind, mission.controller, model)
            self.shadow: Controller | None = (
                factory(self.shadow_kind, mission.controller, model) if self.shadow_kind else None)
        except ValueError as exc:
            raise FlightError(f"controller: {exc}", EXIT_BAD_INPUT) from exc
        self.envelope = SafetyEnvelope.for_mission(mission)
        self.failsafes = FailsafeMonitor(
            mission, replace(FailsafeConfig.for_mission(mission), **opts.failsafe))
        self.transmitter = Transmitter(mission.transmission)
        self.period_ns = round(1e9 / mission.loop_rate_hz)
        self.estop_event: EventLike = estop_event or threading.Event()
        self._estop_reason: tuple[str, str] = ("operator", "event")
        self.estop_why_reader: Callable[[], tuple[str, str] | None] | None = None
        """Where a process parent put (reason, source) before setting the event (see
        groundstation.flight.process); None: ``_estop_reason`` alone."""
        """(reason, source) of the e-stop; set before the event, read by the e-stop thread."""
        self._estop_time_ns = estop_time_ns
        self.status = FlightStatus()
        self._status_sink = status_sink
        self._commands: queue.SimpleQueue[tuple[str, str]] = queue.SimpleQueue()
        self.cf: Crazyflie | None = None
        self.vehicle: Any = None
        """The simulated vehicle (sim:// only): ground truth for the record and the summary."""
        self.clock: Clock = RealClock()
        self.store: TelemetryStore | None = None
        self.recorder: Recorder | None = None
        self.plan: Any = None
        self.executor: CommandedExecutor | None = None
        self.trace = FlightTrace()
        self.preflight_lines: list[str] = []
        self.timings: list[TickTiming] = []
        self.overruns = 0
        self.skipped_ticks = 0
        self.estopped = False
        self.estop_info: dict[str, Any] | None = None
        self._estop_lock = threading.Lock()
        self._started = False
        self._start_t_ns: int | None = None
        self._done = threading.Event()
        self._finish_reason = ""
        self._failed = False
        self._held = False
        self._abort_requested = False
        self._last_heartbeat_ns: int | None = None
        self._ui_lost = False
        self._blind_since_s: float | None = None
        self._armed = False
        self._pos_corr = np.zeros(3)
        """Added to the estimated position after the wall (see :meth:`_reanchor`)."""
        self._on_wall = False
        self._wall_visited = False
        """Once on the wall the range aiding is over (the re-anchoring's correction rules)."""
        self._wall_aid = WallAiding()
        """Range-aided x before the wall (see :meth:`_reanchor`)."""
        self._height_guard = HeightGuard()
        """When the height estimate is not to be trusted in free flight near the wall (see
        :meth:`_guard_height`)."""
        self._guard_error_m = 0.0
        """The height loop's error while the guard holds (reference − last trusted height)."""
        self._wall_left_s: float | None = None
        self._rate_mode = False
        """What the Crazyflie's roll/pitch stabilisation is in: False angle, True rate."""
        self._last_out: ExecutorOutput | None = None
        self._link_stats: dict[str, float] = {}
        self._last_link_record_s = -1e9
        self._result: FlightResult | None = None
        self._threads: list[threading.Thread] = []
        self.events: list[dict[str, Any]] = []

    # -- commands (any thread) -----------------------------------------------------------
    def start(self) -> None:
        self._commands.put(("start", ""))

    def hold(self) -> None:
        self._commands.put(("hold", ""))

    def resume(self) -> None:
        self._commands.put(("resume", ""))

    def abort(self) -> None:
        """Land now; the mission then counts as failed."""
        self._commands.put(("abort", ""))

    def heartbeat(self) -> None:
        self._last_heartbeat_ns = self.clock.now_ns()

    def ui_lost(self) -> None:
        """The UI's pipe closed: the UI-loss failsafe applies at once."""
        self._ui_lost = True

    def operator_input(self, key: str, action: str) -> None:
        self._commands.put(("key", f"{key}\t{action}"))

    def estop(self, reason: str = "operator", source: str = "api") -> None:
        """Emergency stop through the same path as every other: the e-stop event."""
        self._estop_reason = (reason, source)
        self.estop_event.set()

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
            self._result = self._error_result(str(exc), exc.exit_code, exc.lines)
        except Exception as exc:  # a bug must still stop the drone and close the file
            log.exception("flight crashed")
            self._trigger_estop(f"flight error: {exc}", "flight")
            self._result = self._error_result(f"internal error: {exc!r}", EXIT_FAILED)
        finally:
            self.close()
        assert self._result is not None
        return self._result

    # -- connect -------------------------------------------------------------------------
    def connect(self) -> None:
        import cflib.crtp

        cflib.crtp.init_drivers()
        self._set_state("connecting", f"connecting to {self.uri}")
        if self.simulated:
            from groundstation.sim import registry

            try:
                self.vehicle = registry.vehicle_for_uri(self.uri)
            except ValueError as exc:
                raise FlightError(f"{self.uri}: {exc}", EXIT_BAD_INPUT) from exc
            if self.speed is None:
                self.clock = VirtualClock(self._advance_sim)
        cache = toc_cache.cache_dir(self.simulated, self.options.toc_cache_dir)
        if cache is None:
            toc_cache.quiet_uncached_warning()
        last_error = ""
        for attempt in range(1, max(1, self.options.connect_attempts) + 1):
            cf = Crazyflie(rw_cache=cache)
            ok = threading.Event()
            failed: list[str] = []

            def on_failed(_uri: str, msg: str, ok: threading.Event = ok,
                          failed: list[str] = failed) -> None:
                failed.append(msg)
                ok.set()

            cf.fully_connected.add_callback(lambda _uri, ok=ok: ok.set())
            cf.connection_failed.add_callback(on_failed)
            cf.open_link(self.uri)
            # the fake answers requests at once, even in lockstep: no time has to pass, and
            # none does, so a seeded lockstep flight starts from the same simulated instant
            ok.wait(self.options.connect_timeout_s)
            if ok.is_set() and not failed:
                self.cf = cf
                cf.connection_lost.add_callback(self._on_connection_lost)
                cf.link_statistics.link_quality_updated.add_callback(
                    lambda v: self._link_stats.__setitem__("link_quality_pct", float(v)))
                cf.link_statistics.latency_updated.add_callback(
                    lambda v: self._link_stats.__setitem__("latency_ms", float(v)))
                cf.link_statistics.uplink_rate_updated.add_callback(
                    lambda v: self._link_stats.__setitem__("uplink_rate_pps", float(v)))
                cf.link_statistics.downlink_rate_updated.add_callback(
                    lambda v: self._link_stats.__setitem__("downlink_rate_pps", float(v)))
                cf.link_statistics.uplink_rssi_updated.add_callback(
                    lambda v: self._link_stats.__setitem__("uplink_rssi", float(v)))
                return
            last_error = failed[0] if failed else (
                f"no answer within {self.options.connect_timeout_s:g} s")
            with _suppress():
                cf.close_link()
            log.warning("connect attempt %d to %s failed: %s", attempt, self.uri, last_error)
        raise FlightError(f"cannot connect to {self.uri}: {last_error} "
                          f"({self.options.connect_attempts} attempts)")

    def _advance_sim(self, seconds: float) -> None:
        self.vehicle.advance(seconds)

    def _on_connection_lost(self, _uri: str, msg: str) -> None:
        self._link_stats["connected"] = 0.0
        log.error("connection lost: %s", msg)

    # -- preflight and telemetry ---------------------------------------------------------
    def _fence_view(self, m: Measured) -> Measured:
        """What the failsafes see. While the vehicle pitches on the wall or off it (stages
        ``contact-pitch``, ``wall-leave``, ``wall-settle``) the down ranger's ray can meet
        the wall, and the height estimate reads decimetres low, even below the floor, for
        a few tenths of a second: the geofence then checks the height at the touch, which
        the wall holds. In the hold the estimate is good again (the ranger's cone model)."""
        out = self._last_out
        ex = self.executor
        touch_z = getattr(ex, "touch_z_m", None)
        if out is None or touch_z is None or not m.complete \
                or out.reference.stage not in ("contact-pitch", "wall-leave", "wall-settle"):
            return m
        return m.shifted(np.array([0.0, 0.0, touch_z - float(m.pos_m[2])]))

    def _record_console(self, text: str) -> None:
        """cflib's incoming thread: hand the text to the recorder's queue, nothing more."""
        rec = self.recorder
        if rec is not None:
            with _suppress():
                rec.console_text(text)

    def prepare(self) -> None:
        """Plan and start the log blocks, start the recorder, run the preflight."""
        assert self.cf is not None
        self._set_state("preflight", "preflight")
        cf = self.cf
        self.store = TelemetryStore(self.clock.now_ns)
        try:
            self.plan = plans.plan_for_crazyflie(cf, plans.FLIGHT_NEEDS)
        except plans.LogPlanError as exc:
            raise FlightError(f"preflight: {exc}", EXIT_FAILED,
                              [f"FAIL log blocks: {exc}"]) from exc
        if self.options.record:
            info = {"uri": self.uri, "controller": self.controller_kind,
                    "shadow": self.shadow_kind or "", "speed": str(self.options.speed),
                    "seed": "" if self.options.seed is None else str(self.options.seed)}
            self.recorder = Recorder(
                self.options.log_dir, self.mission.name, flight_info=info,
                mission_text=self.mission.text, timebase=ClockTimeBase(self.clock))
            self.recorder.start()
            self.status.log_path = str(self.recorder.part_path)
            for block in self.plan.blocks:
                self.recorder.add_log_block(block.name, block.record_variables())
            self.store.add_listener(self._record_sample)
            with _suppress():
                self.recorder.param_snapshot(_param_values(cf))
            with _suppress():  # the Crazyflie's console text, line by line on /cf/console
                cf.console.receivedChar.add_callback(self._record_console)
        self._start_log_blocks()
        state_names = STATE_VARIABLES
        if not self._wait_for(lambda: self.store.snapshot().has(*state_names), 3.0):
            missing = [n for n in state_names if n not in self.store.snapshot().values]
            raise FlightError("preflight: no state telemetry within 3 s (missing "
                              f"{', '.join(missing)})", EXIT_FAILED)
        self._wait_for(lambda: self.store.snapshot().has("pm.vbat"), 1.0)
        snap = self.store.snapshot()
        m = measure(snap, 0.0)
        report = preflight_checks.preflight(
            cf, self.mission, self.plan, require_decks=self.options.require_decks,
            battery_v=snap.get("pm.vbat"), position_m=tuple(float(a) for a in m.pos_m),
            supervisor_info=snap.get("supervisor.info"))
        self.preflight_lines = report.lines()
        for line in self.preflight_lines:
            self._log("info" if line.startswith("ok") else "error", f"preflight: {line}")
        if not report.ok:
            first = next((c for c in report.checks if not c.ok), None)
            why = first.message if first is not None else "failed"
            raise FlightError(f"preflight failed: {why}", EXIT_FAILED, self.preflight_lines)
        self.executor = CommandedExecutor(self.mission, m.pos_m, float(m.rpy_rad[2]))
        self._set_state("ready", "ready: " + ("taking off" if self.options.auto_start
                                               else "waiting for start"))

    def _start_log_blocks(self) -> None:
        assert self.cf is not None and self.store is not None
        store = self.store
        configs: list[Any] = []
        for lc, decode in self.plan.log_configs():
            name = lc.name

            def cb(ts: int, data: dict[str, Any], _lc: Any, name: str = name,
                   decode: Callable[..., Any] = decode) -> None:
                store.on_block(name, ts, decode(data))

            lc.data_received_cb.add_callback(cb)
            self.cf.log.add_config(lc)
            lc.start()
            configs.append(lc)
        # wait (without advancing a lockstep clock) until the Crazyflie confirmed every
        # block: the first samples then come from the same tick in every seeded run
        deadline = time.monotonic() + 3.0
        while not all(lc.started for lc in configs) and time.monotonic() < deadline:
            time.sleep(0.001)
        if not all(lc.started for lc in configs):
            bad = ", ".join(lc.name for lc in configs if not lc.started)
            raise FlightError(f"preflight: the Crazyflie did not start the log blocks ({bad})")

    def _wait_for(self, cond: Callable[[], bool], timeout_s: float) -> bool:
        """Poll ``cond``; in lockstep the simulator is advanced meanwhile (in 10 ms steps)."""
        if isinstance(self.clock, VirtualClock):
            steps = int(timeout_s / 0.01)
            for _ in range(steps):
                if cond():
                    return True
                self.clock.sleep_until_ns(self.clock.now_ns() + 10_000_000)
            return cond()
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if cond():
                return True
            time.sleep(0.005)
        return cond()

    def _record_sample(self, block: str, cf_ms: int, rx_ns: int, values: Any) -> None:
        """The store's listener (cflib's thread): a queue append, stamped at arrival."""
        rec = self.recorder
        if rec is not None:
            tb = rec.timebase
            at = tb.log_ns(rx_ns) if isinstance(tb, ClockTimeBase) else None
            rec.record_log_block(block, cf_ms, dict(values), at)

    # -- flying --------------------------------------------------------------------------
    def fly(self) -> None:
        """Run the loop and e-stop threads until the mission ends; blocks."""
        if self.executor is None:
            raise FlightError("fly() before prepare()")
        estop_thread = threading.Thread(target=self._estop_main, name="estop", daemon=True)
        estop_thread.start()
        self._threads.append(estop_thread)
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
            self._threads.append(loop)
            while loop.is_alive():
                loop.join(0.1)
        self._done.set()
        estop_thread.join(1.0)

    def _estop_main(self) -> None:
        ev = self.estop_event
        while not self._done.is_set():
            if ev.wait(0.05):
                reader = self.estop_why_reader
                why = reader() if reader is not None else None
                reason, source = why if why is not None else self._estop_reason
                self._trigger_estop(reason, source)
                return

    def _trigger_estop(self, reason: str, source: str) -> None:
        """Send the emergency stop now (any thread); record it; idempotent."""
        with self._estop_lock:
            if self.estopped:
                return
            self.estopped = True
            cf = self.cf
            t_sent = time.monotonic_ns()
            if cf is not None:
                with _suppress():
                    cf.supervisor.send_emergency_stop()
            t_after = time.monotonic_ns()
            t_req = self._estop_time_ns() if self._estop_time_ns is not None else None
            latency_ms = (t_after - t_req) / 1e6 if t_req else (t_after - t_sent) / 1e6
            self.estop_info = {"reason": reason, "source": source,
                               "latency_ms": round(latency_ms, 3),
                               "t_s": self._mission_t_s()}
        if self.recorder is not None:
            self.recorder.emergency_stop(reason, source, latency_ms)
        self.status.message = f"EMERGENCY STOP ({source}): {reason}"
        log.critical("EMERGENCY STOP (%s): %s", source, reason)

    def _mission_t_s(self) -> float:
        if self._start_t_ns is None:
            return 0.0
        return (self.clock.now_ns() - self._start_t_ns) / 1e9

    def _loop_main(self) -> None:
        try:
            self._loop()
        except Exception as exc:
            log.exception("control loop crashed")
            self._trigger_estop(f"control loop error: {exc!r}", "flight")
            self._finish("control loop error", failed=True)
            self._stop_tail()

    def _loop(self) -> None:
        """Tick k is due at t0 + k·period. In real time the ticks are phase-locked to the
        telemetry: the loop wakes ``TRIGGER_WINDOW_NS`` before the deadline and starts the
        tick as soon as the state sample arrives (or at the deadline without one), and t0
        drifts slowly so that samples land mid-window: telemetry-to-setpoint latency is then
        the wake-up time, not up to a period of waiting. Lateness is measured from when the
        tick was due: the sample's arrival within the window, else the deadline."""
        assert self.cf is not None and self.store is not None and self.executor is not None
        clock = self.clock
        period = self.period_ns
        dt_s = period / 1e9
        store = self.store
        phase_locked = not isinstance(clock, VirtualClock)
        naive = self.options.pacing == "naive" and phase_locked
        window = min(TRIGGER_WINDOW_NS, period * 4 // 5)
        t0 = clock.now_ns() + period
        k = 0
        max_s = self.options.max_duration_s
        while True:
            deadline = t0 + k * period
            due = deadline
            if naive:
                if k:
                    time.sleep(dt_s)
            elif phase_locked:
                clock.sleep_until_ns(deadline - window)
                remaining = deadline - clock.now_ns()
                if remaining > 0:
                    store.fresh.wait(remaining / 1e9)
                rx = store.trigger_rx_ns
                if store.fresh.is_set():
                    store.fresh.clear()
                    due = min(deadline, max(rx, deadline - window))
                    # steer t0 so arrivals sit in the middle of the window: jump there when
                    # far off (the start, a reconnection), then follow crystal drift slowly
                    err = rx - (deadline - window // 2)
                    if abs(err) > window // 4:
                        t0 += err
                    else:
                        t0 += max(-PHASE_STEP_NS, min(PHASE_STEP_NS, err // 20))
                else:
                    clock.sleep_until_ns(deadline)
            else:
                clock.sleep_until_ns(deadline)
            start = clock.now_ns()
            late = start - due
            overrun = late > period and not naive  # the naive baseline just drifts
            if overrun:
                missed = late // period
                self.overruns += 1
                self.skipped_ticks += int(missed)
                k += int(missed)
                deadline = t0 + k * period
                self.failsafes.note_overrun(self._mission_t_s())
            if self.estopped:
                self._send_stop_tail_and_finish("emergency stop")
                return
            self._drain_commands()
            if not self._started:
                if self._abort_requested or self._ui_lost:  # never took off: nothing to land
                    self._finish("aborted before take-off" if self._abort_requested
                                 else "the UI was lost before take-off", failed=True)
                    return
                self._publish_idle()
                k += 1
                continue
            t_s = (deadline - self._start_t_ns) / 1e9 if self._start_t_ns is not None else 0.0
            t_s = max(t_s, 0.0)
            _, age_ms, sent_ns = self._tick(t_s, dt_s, k)
            end = clock.now_ns()
            timing = TickTiming(k, due, start, (sent_ns or end) - start,
                                (end - sent_ns) if sent_ns else 0, age_ms, overrun)
            self.timings.append(timing)
            self._record_timing(timing)
            if self.on_tick_hook is not None:
                self.on_tick_hook(self, t_s)
            if self._done.is_set() or self.executor.done:
                if not self.estopped:
                    self._stop_tail()
                return
            if max_s is not None and t_s > max_s and not self._abort_requested:
                self._log("warning", f"max duration {max_s:g} s reached: landing")
                self._command_abort(t_s)
            k += 1

    @property
    def on_tick_hook(self) -> Callable[[FlightSession, float], None] | None:
        return self.options.on_tick

    def _drain_commands(self) -> None:
        while True:
            try:
                cmd, arg = self._commands.get_nowait()
            except queue.Empty:
                return
            t_s = self._mission_t_s()
            self._record("/operator/input", {"command": cmd, "key": arg.split("\t")[0],
                                             "action": arg.split("\t")[-1],
                                             "estop": False})
            if cmd == "start" and not self._started:
                self._begin()
            elif cmd == "hold" and self._started and not self._held:
                self._apply_hold(t_s, "operator")
            elif cmd == "resume" and self._held and self.executor is not None:
                evs = self.executor.resume(t_s)
                if evs:
                    self._held = False
                    self._emit_events(evs)
                    self._set_state("flying", "resumed")
            elif cmd == "abort" and self._started:
                self._command_abort(t_s)
            elif cmd == "abort":
                self._abort_requested = True  # before take-off: the loop ends the flight

    def _begin(self) -> None:
        """Thrust unlock, then the mission clock starts. The zero setpoint goes out
        ``UNLOCK_PACKETS`` times: setpoints are not acknowledged end to end, and a lost
        unlock leaves the thrust locked for the whole take-off."""
        assert self.cf is not None
        for _ in range(UNLOCK_PACKETS):
            self.cf.commander.send_setpoint(0.0, 0.0, 0.0, 0)
        self._record_setpoint(IDLE, "unlock")
        self.envelope.reset_to(IDLE)
        self._start_t_ns = self.clock.now_ns()
        self._started = True
        self._armed = True
        self._set_state("flying", "taking off")

    def _apply_hold(self, t_s: float, why: str) -> None:
        assert self.executor is not None
        self._held = True
        self._emit_events(self.executor.hold(t_s, why))
        self._set_state("held", f"holding ({why})")

    def _command_abort(self, t_s: float) -> None:
        assert self.executor is not None
        self._abort_requested = True
        self._held = False
        self._emit_events(self.executor.land(t_s, "abort", fail=True))
        self._set_state("landing", "aborting: landing")

    def _tick(self, t_s: float, dt_s: float, k: int) -> tuple[Setpoint | None, float, int]:
        """One control tick; returns (the setpoint sent or None, telemetry age at the start
        in ms, clock time just after the send or 0)."""
        assert self.store is not None and self.executor is not None and self.cf is not None
        snap = self.store.snapshot()
        age_ms = snap.age_of_ms("stateEstimate.x")
        m = self._guard_height(self._reanchor(measure(snap, t_s)))
        phase = self.executor.phase
        ui_age = None
        if self._ui_lost:  # the pipe to the UI (or the headless runner) closed: it died
            ui_age = math.inf
        elif self.options.ui_heartbeat:  # never heard from: count from the start
            since = self._last_heartbeat_ns or self._start_t_ns or self.clock.now_ns()
            ui_age = (self.clock.now_ns() - since) / 1e9
        for fs in self.failsafes.check(t_s, phase, self._fence_view(m), age_ms / 1e3, ui_age,
                                       self._armed):
            self._apply_failsafe(fs, t_s)
            if self.estopped:
                return None, age_ms, 0
        blind = "link_loss" in self.failsafes.active or "nan" in self.failsafes.active
        out = self.executor.update(t_s, None if blind else m.telemetry)
        self._last_out = out
        self._emit_events(out.events, out.phase)
        if out.action == "cut":
            self._trigger_estop(f"mission step {out.step_name}: on_failure cut", "mission")
            return None, age_ms, 0
        if out.done:
            self._finish("mission failed" if out.failed else "mission complete", out.failed)
            return None, age_ms, 0
        contact = self.executor.detector.contact
        if blind:  # no state: the controller would only learn from a stale one
            cmd = self._blind_command(out.phase, t_s)
        else:
            self._blind_since_s = None
            cmd = self._control(self.controller, m, out, t_s, dt_s, contact)
        if cmd.rate_mode != self._rate_mode and not self._switch_rate_mode(cmd.rate_mode, m):
            last = self.envelope.last  # not confirmed: keep what the firmware understands
            cmd = Command(last.roll_deg, last.pitch_deg, 0.0, last.thrust,
                          frozenset({"mode_switch_failed"}), self._rate_mode)
        sp = self.envelope.apply(cmd.roll_deg, cmd.pitch_deg, cmd.yawrate_dps, cmd.thrust,
                                 out.reference.phase, dt_s, cmd.rate_mode)
        force = blind or self._held
        sent = False
        sent_ns = 0
        if self.estopped:  # the e-stop thread fired during this tick: nothing more leaves
            return None, age_ms, 0
        if self.transmitter.should_send(sp, t_s, force):
            self.cf.commander.send_setpoint(*sp.as_tuple())
            sent_ns = self.clock.now_ns()
            self.transmitter.mark_sent(sp, t_s)
            sent = True
        else:
            self.transmitter.mark_skipped()
        if k % WATCHDOG_FEED_EVERY == 0:
            self.cf.supervisor.send_emergency_stop_watchdog()
        if self.shadow is not None:  # after the send: it must not delay the real command
            shadow_cmd = self._control(self.shadow, m, out, t_s, dt_s, contact)
            self._record("/shadow/setpoint", _setpoint_payload(
                Setpoint(*shadow_cmd.as_setpoint(), shadow_cmd.flags, shadow_cmd.rate_mode),
                "shadow"))
            self._record("/shadow/state", self.shadow.internals())
        self._record_tick(t_s, m, out, sp, sent, snap)
        self.trace.add(t_s, m, out, sp, self.executor.detector, self._truth())
        self._publish(t_s, m, out, sp, snap, age_ms)
        return (sp if sent else None), age_ms, sent_ns

    def _reanchor(self, m: Measured) -> Measured:
        """Before the wall, in free flight with the wall within ``WallAidingConfig.engage_m``
        of the front ranger, x and its velocity are range-aided (:class:`WallAiding`: the
        flow estimate comes loose near the wall, the ranger does not); the correction
        freezes when the readings stop, and the touch pins from there. On the wall the flow
        deck is blind (tilt > 45°) and the onboard x, y estimate
        drifts by decimetres while the wall holds the vehicle where it touched. From the
        touch until it has left the wall (and ``REANCHOR_SETTLE_S`` more) the position is
        pinned there (the correction follows the drift); afterwards the last correction
        stays applied, so the release, the
        landing and the geofence work from where the vehicle really is. z (the down ranger)
        needs none."""
        ex = self.executor
        out = self._last_out
        stage = out.reference.stage if out is not None else ""
        if stage in WALL_STAGES:
            self._wall_left_s = None
        elif self._on_wall and self._wall_left_s is None:
            self._wall_left_s = m.telemetry.t_s if m.telemetry is not None else 0.0
        settling = (self._wall_left_s is not None and m.telemetry is not None
                    and m.telemetry.t_s - self._wall_left_s < REANCHOR_SETTLE_S)
        on_wall = ((stage in WALL_STAGES or settling)
                   and ex is not None and getattr(ex, "touch_x_m", None) is not None)
        vel_corr = None
        if on_wall and m.finite and m.complete:
            assert ex is not None
            corr = np.array([ex.touch_x_m - m.pos_m[0], ex.touch_y_m - m.pos_m[1], 0.0])
            if not self._on_wall:
                self._on_wall = True
                self._wall_visited = True
            self._pos_corr = corr
        elif self._on_wall:
            self._on_wall = False
            self._wall_left_s = None
            c = self._pos_corr
            self._record("/mission/event", {
                "event": "reanchor", "phase": out.reference.phase if out else "",
                "detail": f"off the wall: estimate corrected by ({c[0]:+.3f}, {c[1]:+.3f}) m"})
        elif not self._wall_visited and m.finite and m.complete and m.telemetry is not None:
            # before the wall: range-aided x near it (see groundstation.flight.wall_aiding)
            tel = m.telemetry
            free = ex is not None and ex.phase == "free" and stage not in WALL_STAGES
            was = self._wall_aid.last.active
            aid = self._wall_aid.update(tel.t_s, float(m.pos_m[0]), float(m.vel_mps[0]),
                                        tel.front_range_m, float(m.rpy_rad[1]), enabled=free)
            if aid.active != was:
                self._record("/mission/event", {
                    "event": "wall_aiding", "phase": out.reference.phase if out else "",
                    "detail": (f"{'on' if aid.active else 'frozen'}: x corrected by "
                               f"{aid.dx_m:+.3f} m")})
            self._pos_corr = np.array([aid.dx_m, 0.0, 0.0])
            vel_corr = np.array([aid.dvx_mps, 0.0, 0.0])
        return m.shifted(self._pos_corr, still_xy=self._on_wall, vel_correction_mps=vel_corr)

    def _guard_height(self, m: Measured) -> Measured:
        """In free flight near the wall, while the down ranger's ray is on the wall (see
        :mod:`groundstation.flight.height_guard`), the height loop keeps the error it had
        and the reference's vertical velocity; on the wall the stages have their own (the
        touch height, :meth:`_fence_view`)."""
        tel = m.telemetry
        if tel is None or not m.finite or not m.complete:
            return m
        ex = self.executor
        out = self._last_out
        stage = out.reference.stage if out is not None else ""
        enabled = ex is not None and ex.phase == "free" and stage not in WALL_STAGES
        guard = self._height_guard
        was = guard.holding
        h = guard.update(tel.t_s, float(m.pos_m[2]), float(m.vel_mps[2]), float(m.rpy_rad[1]),
                         tel.front_range_m, enabled=enabled)
        if guard.holding != was:
            self._record("/mission/event", {
                "event": "height_guard", "phase": out.reference.phase if out else "",
                "detail": (f"holding z {h.z_m:.3f} m: the down ranger sees the wall"
                           if guard.holding else
                           f"estimate trusted again at z {float(m.pos_m[2]):.3f} m")})
        if not h.held or out is None:
            return m
        ref_z = float(out.reference.pos_m[2])
        if not was:  # the loop's error as it was at the last trusted height, kept
            self._guard_error_m = ref_z - h.z_m
        return m.with_height(ref_z - self._guard_error_m, float(out.reference.vel_mps[2]))

    def _control(self, ctl: Controller, m: Measured, out: ExecutorOutput, t_s: float,
                 dt_s: float, contact: bool) -> Command:
        try:
            return ctl.update(m.vehicle_state(t_s, contact), out.reference, dt_s)
        except Exception as exc:  # never let a controller bug leave the loop without output
            log.error("controller %s failed: %s", getattr(ctl, "name", "?"), exc)
            last = self.envelope.last
            if self._rate_mode:  # hold still
                return Command(0.0, 0.0, 0.0, last.thrust, frozenset({"controller_error"}), True)
            return Command(last.roll_deg, last.pitch_deg, 0.0, last.thrust,
                           frozenset({"controller_error"}))

    def _switch_rate_mode(self, on: bool, m: Measured | None = None) -> bool:
        """Switch roll and pitch stabilisation to rate (on) or angle mode; True once the
        Crazyflie has echoed both params. Blocks the tick for the round trip (a few ms on the
        radio; recorded in its timing), so that no angle is ever read as a rate or back."""
        assert self.cf is not None
        value = "0" if on else "1"
        names = ("flightmode.stabModeRoll", "flightmode.stabModePitch")
        ok = _set_params_sync(self.cf, {n: value for n in names}, MODE_SWITCH_TIMEOUT_S)
        if not ok:
            self._log("error", f"the Crazyflie did not confirm {'rate' if on else 'angle'} mode")
            return False
        self._rate_mode = on
        if not on and m is not None and m.finite:  # the rate limit starts from the attitude
            roll, pitch = (math.degrees(a) for a in m.rpy_rad[:2])
            self.envelope.reset_to(Setpoint(roll, pitch, 0.0, self.envelope.last.thrust))
        self._record("/mission/event", {"event": "stabilisation",
                                        "detail": "rate mode" if on else "angle mode",
                                        "phase": self.executor.phase if self.executor else ""})
        return True

    def _blind_command(self, phase: str, t_s: float) -> Command:
        """What goes out while the state is unknown: the last setpoint (hold; pressed on the
        wall that is the perch), or level with a slowly falling thrust (land)."""
        if self._blind_since_s is None:
            self._blind_since_s = t_s
        last = self.envelope.last
        if self._rate_mode:  # rates: hold the attitude still, keep pressing
            return Command(0.0, 0.0, 0.0, last.thrust, rate_mode=True)
        policy = next((fs.policy for fs in self.failsafes.active.values()
                       if fs.cause in ("link_loss", "nan")), "hold")
        if policy == "hold" or phase == "perch":
            return Command(last.roll_deg, last.pitch_deg, 0.0, last.thrust)
        hover = self.model.thrust_cmd(self.model.hover_thrust_n)
        thrust = max(0.0, min(last.thrust, hover) * (0.9 - 0.1 * (t_s - self._blind_since_s)))
        return Command(0.0, 0.0, 0.0, int(thrust))

    def _apply_failsafe(self, fs: Failsafe, t_s: float) -> None:
        assert self.executor is not None
        detail = f"{fs.cause}: {fs.detail}; policy {fs.policy} ({fs.phase} phase)"
        self._record("/mission/event", {"event": "failsafe", "detail": detail,
                                        "phase": fs.phase,
                                        "step_index": self._last_out.step_index
                                        if self._last_out else 0,
                                        "step_name": self._last_out.step_name
                                        if self._last_out else ""})
        self.events.append({"t_s": round(t_s, 3), "event": "failsafe", "detail": detail})
        self._log("warning", f"FAILSAFE {detail}")
        self.status.failsafe = f"{fs.cause} -> {fs.policy}"
        if self.recorder is not None:
            self.recorder.critical()
        if fs.policy == "cut":
            self._trigger_estop(f"failsafe {fs.cause}: {fs.detail}", "failsafe")
        elif fs.policy == "land":
            if not self.executor.done:
                self._held = False
                self._emit_events(self.executor.land(t_s, f"failsafe {fs.cause}", fail=True))
                self._set_state("landing", f"failsafe {fs.cause}: landing")
        elif fs.policy == "hold" and not self._held:
            self._apply_hold(t_s, f"failsafe {fs.cause}")

    def _finish(self, reason: str, failed: bool) -> None:
        if not self._finish_reason:
            self._finish_reason = reason
            self._failed = failed
        self._done.set()

    def _stop_tail(self) -> None:
        """Motors off at the end: stop setpoints for a moment (the drone is on the floor);
        the stabilisation mode back to the firmware's default (angle)."""
        cf = self.cf
        if cf is None:
            return
        if self._rate_mode and not self.estopped:
            self._switch_rate_mode(False)
        n = max(1, int(STOP_TAIL_S * 1e9 / self.period_ns))
        t = self.clock.now_ns()
        for i in range(n):
            with _suppress():
                cf.commander.send_stop_setpoint()
            if i == 0:
                self._record_setpoint(Setpoint(0.0, 0.0, 0.0, 0), "stop")
            t += self.period_ns
            self.clock.sleep_until_ns(t)
        self._armed = False

    def _send_stop_tail_and_finish(self, reason: str) -> None:
        self._finish(reason, failed=True)
        self._set_state("estopped", self.status.message or "emergency stop")
        self._stop_tail()

    # -- recording and publishing ----------------------------------------------------------
    def _record(self, topic: str, payload: dict[str, Any]) -> None:
        if self.recorder is not None:
            self.recorder.record(topic, payload)

    def _log(self, level: str, message: str) -> None:
        getattr(log, "warning" if level == "warning" else
                ("error" if level in ("error", "fatal") else "info"))(message)
        self.status.message = message
        if self.recorder is not None:
            self.recorder.log("/log", level, message)

    def _emit_events(self, events: list[Any], phase: str | None = None) -> None:
        for ev in events:
            payload = {"step_index": int(ev.step_index), "step_name": ev.step_name,
                       "event": ev.event, "detail": ev.detail,
                       "phase": phase or (self.executor.phase if self.executor else "")}
            self._record("/mission/event", payload)
            self.events.append({"t_s": round(float(ev.t_s), 3), **payload})
            if ev.event in ("timeout", "abort", "perched", "contact", "done", "start"):
                text = f"{ev.step_name}: {ev.event}" + (f" ({ev.detail})" if ev.detail else "")
                self._log("warning" if ev.event in ("timeout", "abort") else "info", text)

    def _record_setpoint(self, sp: Setpoint, kind_source: str) -> None:
        kind = "stop" if kind_source == "stop" else "rpyt"
        self._record("/cf/setpoint", _setpoint_payload(sp, kind_source, kind))

    def _record_timing(self, t: TickTiming) -> None:
        self._record("/loop/timing", {
            "tick": t.tick, "lateness_ms": (t.start_ns - t.scheduled_ns) / 1e6,
            "compute_ms": t.compute_ns / 1e6, "send_ms": t.send_ns / 1e6,
            "telemetry_age_ms": t.telemetry_age_ms if math.isfinite(t.telemetry_age_ms)
            else -1.0, "overrun": t.overrun, "overruns": self.overruns})

    def _truth(self) -> Any:
        if self.vehicle is None:
            return None
        return self.vehicle.truth()

    def _record_tick(self, t_s: float, m: Measured, out: ExecutorOutput, sp: Setpoint,
                     sent: bool, snap: Any) -> None:
        rec = self.recorder
        if rec is None:
            return
        now = rec.timebase.now_ns()
        ref = out.reference
        if sent:
            rec.record("/cf/setpoint", _setpoint_payload(sp, self.controller_kind), now)
        rs = out.sample
        r_ddot = ref.acc_mps2
        rec.record("/reference", {
            "phase": ref.phase, "theta_d_rad": float(ref.theta_d_rad),
            "r": _xyz(ref.pos_m, yaw=ref.yaw_rad), "r_dot": _xyz(ref.vel_mps),
            "r_ddot": _xyz(r_ddot), "step": out.step_name, "activity": out.activity,
            "theta_dot_rad": float(getattr(rs, "theta_dot_radps", 0.0) or 0.0),
        }, now)
        rec.record("/controller/state", self.controller.internals(), now)
        if m.finite and m.complete:
            q = _quat(m.rpy_rad)
            rec.record("/cf/pose", pose_in_frame(now, *m.pos_m.tolist(), q), now)
            rec.record("/tf", frame_transform(now, *m.pos_m.tolist(), q), now)
        truth = self._truth()
        if truth is not None:
            rec.record("/sim/truth", _truth_payload(truth), now)
            tq = (truth.qx, truth.qy, truth.qz, truth.qw)
            rec.record("/sim/truth_pose", pose_in_frame(
                now, truth.x_m, truth.y_m, truth.z_m, tq), now)
        if t_s - self._last_link_record_s >= LINK_STATS_PERIOD_S:
            self._last_link_record_s = t_s
            payload = {k: float(v) for k, v in self._link_stats.items()}
            payload["connected"] = bool(self._link_stats.get("connected", 1.0))
            rec.record("/link/quality", payload, now)

    def _publish_idle(self) -> None:
        if self.store is None:
            return
        snap = self.store.snapshot()
        m = measure(snap, 0.0)
        if m.finite and m.complete:
            self.status.pos_m = tuple(m.pos_m.tolist())  # type: ignore[assignment]
            self.status.rpy_rad = tuple(m.rpy_rad.tolist())  # type: ignore[assignment]
        vb = snap.get("pm.vbat")
        if vb is not None:
            self.status.battery_v = float(vb)
        _console_fields(self.status, snap, self._link_stats, self.controller)
        self._push_status()

    def _publish(self, t_s: float, m: Measured, out: ExecutorOutput, sp: Setpoint, snap: Any,
                 age_ms: float) -> None:
        st = self.status
        st.t_s = t_s
        st.phase = out.phase
        st.step_index = out.step_index
        st.step_name = out.step_name
        st.activity = out.activity
        if m.finite and m.complete:
            st.pos_m = tuple(m.pos_m.tolist())  # type: ignore[assignment]
            st.vel_mps = tuple(m.vel_mps.tolist())  # type: ignore[assignment]
            st.rpy_rad = tuple(m.rpy_rad.tolist())  # type: ignore[assignment]
        st.ref_m = tuple(out.reference.pos_m.tolist())  # type: ignore[assignment]
        st.theta_d_rad = float(out.reference.theta_d_rad)
        fr = m.telemetry.front_range_m if m.telemetry is not None else None
        st.front_range_m = -1.0 if fr is None else float(fr)
        vb = snap.get("pm.vbat")
        if vb is not None and math.isfinite(vb):
            st.battery_v = float(vb)
        assert self.executor is not None
        st.contact = bool(self.executor.detector.contact)
        st.perched = bool(self.executor.detector.perched)
        st.setpoint = sp.as_tuple()  # type: ignore[assignment]
        st.overruns = self.overruns
        st.telemetry_age_ms = age_ms if math.isfinite(age_ms) else -1.0
        st.link_quality_pct = float(self._link_stats.get("link_quality_pct", 0.0))
        if self.timings and len(self.timings) % 25 == 0:
            recent = [(t.start_ns - t.scheduled_ns) / 1e6 for t in self.timings[-100:]]
            recent.sort()
            st.lateness_p99_ms = recent[int(0.99 * (len(recent) - 1))]
            st.lateness_max_ms = recent[-1]
        if self.recorder is not None:
            st.recorder_dropped = self.recorder.stats.dropped
        st.ticks = len(self.timings)
        if st.ticks % CONSOLE_EVERY == 0:
            _console_fields(st, snap, self._link_stats, self.controller)
        if self._held:
            st.state = "held"
        elif self.executor.done:
            st.state = "failed" if self.executor.failed else "done"
        self._push_status()

    def _push_status(self) -> None:
        if self._status_sink is not None:
            with _suppress():
                self._status_sink(self.status)

    def _set_state(self, state: str, message: str) -> None:
        self.status.state = state
        self.status.message = message
        self._push_status()

    # -- the end ---------------------------------------------------------------------------
    def close(self) -> FlightResult | None:
        """Stop the link and the recorder, and compute the result (idempotent)."""
        self._done.set()
        if self._result is None:
            self._result = self._compute_result()
        if self.cf is not None:
            with _suppress():
                for lc in list(self.cf.log.log_blocks):
                    lc.delete()
            with _suppress():
                self.cf.close_link()
            self.cf = None
        if self.recorder is not None:
            reason = "estop" if self.estopped else ("failed" if not self._result.ok
                                                    else "completed")
            self._record("/mission/event", {"event": "flight_end", "detail":
                                            self._result.reason, "phase": "ground"})
            path = self.recorder.close(reason)
            self._result.log_path = str(path) if path else str(self.recorder.part_path)
            self.status.log_path = self._result.log_path
            self.recorder = None
        if self.simulated and self.options.vehicle_id is None:
            from groundstation.sim import registry

            with _suppress():
                registry.remove(self.uri)
        st = self.status
        if st.state not in ("estopped",):
            st.state = "done" if self._result.ok else "failed"
        st.message = self._result.reason
        self._push_status()
        return self._result

    def _compute_result(self) -> FlightResult:
        if self.executor is None:
            return self._error_result(self._finish_reason or "not flown", EXIT_FAILED)
        timings = self.timings
        lat = np.array([(t.start_ns - t.scheduled_ns) / 1e6 for t in timings]) if timings \
            else np.zeros(1)
        loop = {
            "ticks": len(timings), "overruns": self.overruns, "skipped_ticks": self.skipped_ticks,
            "lateness_p50_ms": float(np.percentile(lat, 50)),
            "lateness_p99_ms": float(np.percentile(lat, 99)),
            "lateness_max_ms": float(lat.max()),
            "setpoints_sent": self.transmitter.sent, "setpoints_skipped": self.transmitter.skipped,
            "nan_guards": self.envelope.nan_guards,
        }
        link = {"uri": self.uri, **{k: float(v) for k, v in self._link_stats.items()}}
        if self.plan is not None:
            link["downlink_packets_per_s"] = float(self.plan.packets_per_s)
            link["log_blocks"] = len(self.plan.blocks)
        result = summarise(self.mission, self.trace, self.events, self.executor,
                           vehicle=self.vehicle)
        result.uri = self.uri
        result.controller = self.controller_kind
        result.loop = loop
        result.link = link
        result.preflight = list(self.preflight_lines)
        result.failsafes = [{"t_s": round(f.t_s, 3), "cause": f.cause, "policy": f.policy,
                             "phase": f.phase, "detail": f.detail}
                            for f in self.failsafes.history]
        result.estop = self.estop_info
        if self.estopped:
            result.ok = False
            result.exit_code = EXIT_FAILED
            src = self.estop_info["source"] if self.estop_info else "?"
            why = self.estop_info["reason"] if self.estop_info else ""
            result.reason = f"emergency stop ({src}): {why}"
        elif self._abort_requested:
            result.ok = False
            result.exit_code = EXIT_FAILED
            result.reason = "aborted by the operator"
        elif self.failsafes.history:
            result.ok = False
            result.exit_code = EXIT_FAILED
            causes = ", ".join(f"{f.cause} -> {f.policy}" for f in self.failsafes.history)
            result.reason = f"failsafe: {causes}"
        return result

    def _error_result(self, reason: str, code: int, lines: list[str] | None = None) -> FlightResult:
        return FlightResult(ok=False, exit_code=code, reason=reason, mission=self.mission.name,
                            uri=self.uri, controller=self.controller_kind,
                            preflight=list(lines or self.preflight_lines))


# -- helpers ---------------------------------------------------------------------------------

class _suppress:
    """``contextlib.suppress(Exception)`` that also logs at debug level."""

    def __enter__(self) -> None:
        return None

    def __exit__(self, et: object, exc: object, tb: object) -> bool:
        if exc is not None:
            log.debug("suppressed: %r", exc)
        return et is not None and issubclass(et, Exception)  # type: ignore[arg-type]


def _xyz(v: np.ndarray, yaw: float | None = None) -> dict[str, float]:
    d = {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}
    if yaw is not None:
        d["yaw"] = float(yaw)
    return d


def _quat(rpy: Any) -> tuple[float, float, float, float]:
    """(x, y, z, w), as Foxglove wants it, of the project's roll/pitch/yaw."""
    w, x, y, z = quaternion_from_euler(*(float(a) for a in rpy))
    return x, y, z, w


def _reading(snap: Any, name: str) -> float:
    v = snap.get(name)
    return float(v) if v is not None and math.isfinite(v) else -1.0


def _console_fields(st: FlightStatus, snap: Any, link: dict[str, float], ctl: Controller) -> None:
    """The status fields only an operator's console reads: battery %, supervisor, flow
    quality, link, and the controller's per-channel internals (x, y, z)."""
    st.battery_pct = _reading(snap, "pm.batteryLevel")
    st.supervisor_bits = int(_reading(snap, "supervisor.info"))
    st.flow_squal = _reading(snap, "motion.squal")
    st.link_latency_ms = float(link.get("latency_ms", -1.0))
    st.link_rssi = float(link.get("uplink_rssi", 0.0))
    st.link_up_pps = float(link.get("uplink_rate_pps", -1.0))
    st.link_down_pps = float(link.get("downlink_rate_pps", -1.0))
    with _suppress():
        channels = ctl.internals().get("channels", {})
        rows = [channels.get(c, {}) for c in ("x", "y", "z")]
        st.ctl_e = tuple(float(r.get("e", 0.0)) for r in rows)  # type: ignore[assignment]
        st.ctl_big_e = tuple(float(r.get("E", 0.0)) for r in rows)  # type: ignore[assignment]
        st.ctl_w_norm = tuple(float(r.get("w_norm", 0.0)) for r in rows)  # type: ignore[assignment]
        st.ctl_flags = sum((1 << i) * bool(r.get("saturated")) + (8 << i) * bool(r.get("frozen"))
                           for i, r in enumerate(rows))


def _setpoint_payload(sp: Setpoint, source: str, kind: str = "rpyt") -> dict[str, Any]:
    """In rate mode ``roll_deg``/``pitch_deg`` carry deg/s (``rate_mode`` says so)."""
    return {"kind": kind, "roll_deg": sp.roll_deg, "pitch_deg": sp.pitch_deg,
            "yawrate_dps": sp.yawrate_dps, "thrust": int(sp.thrust), "source": source,
            "flags": sorted(sp.flags), "rate_mode": bool(sp.rate_mode)}


def _truth_payload(tr: Any) -> dict[str, Any]:
    return {"x_m": tr.x_m, "y_m": tr.y_m, "z_m": tr.z_m, "vx_mps": tr.vx_mps,
            "vy_mps": tr.vy_mps, "vz_mps": tr.vz_mps, "roll_rad": tr.roll_rad,
            "pitch_rad": tr.pitch_rad, "yaw_rad": tr.yaw_rad,
            "wall_normal_n": tr.wall_normal_n, "wall_friction_n": tr.wall_friction_n,
            "wall_contact": bool(tr.wall_contact), "wall_sliding": bool(tr.wall_sliding),
            "on_floor": bool(tr.on_floor), "motor_thrust_n": [float(f) for f in
                                                              tr.motor_thrust_n]}


def _set_params_sync(cf: Crazyflie, values: dict[str, str], timeout_s: float) -> bool:
    """Write params and wait (real time, never a lockstep clock: the fake answers at once)
    until the Crazyflie echoed every one."""
    pending = dict(values)
    done = threading.Event()
    callbacks = []
    for full, value in values.items():
        group, name = full.split(".")

        def cb(_name: str, text: str, full: str = full, value: str = value) -> None:
            with _suppress():
                if float(text) == float(value):
                    pending.pop(full, None)
                    if not pending:
                        done.set()

        cf.param.add_update_callback(group=group, name=name, cb=cb)
        callbacks.append((group, name, cb))
    for full, value in values.items():
        cf.param.set_value(full, value)
    ok = done.wait(timeout_s)
    for group, name, cb in callbacks:
        with _suppress():
            cf.param.remove_update_callback(group=group, name=name, cb=cb)
    return ok


def _param_values(cf: Crazyflie) -> dict[str, Any]:
    values: dict[str, Any] = {}
    toc = cf.param.toc.toc
    for group, names in toc.items():
        for name in names:
            full = f"{group}.{name}"
            with _suppress():
                values[full] = cf.param.get_value(full)
    return values
