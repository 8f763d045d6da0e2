"""The operator console: a Textual App that is a face on a flight running in its own process.

What the App owns, and why here rather than on a screen:

- **the emergency stop** (``action_estop``): an App-level priority binding on non-printable
  keys (``f12``, ``ctrl+e``) that calls ``FlightProcess.estop()`` directly, before anything
  else; it works whatever screen, modal or palette is on top, and needs no worker, no timer
  and no screen to be alive (docs/tui.md, the emergency stop from a key press). The key
  itself stops the motors earlier still, as the App receives it (``post_message``, in the
  thread that read it), so the stop never waits for the event loop to finish a redraw;
- **the flight handle** and the **frame tick**: one timer reads the published state (shared
  memory, never blocking the flight), sends the UI heartbeat, drains the flight's replies and
  hands the derived views to whichever screen is showing. The UI pulls at its own rate; no
  queue can grow (the Memray pattern). Which parts of the screen a frame redraws, and how
  often, is :mod:`groundstation.tui.redraw`'s (each part at most 5 Hz, spread over the frames);
- **quitting**: refused while flying unless confirmed, and a confirmed quit lands first;
- **the recovery** (``action_recover``, docs/tui.md, flying again): once a flight has ended
  with the Crazyflie left locked or crashed (:func:`~groundstation.flight.recovery_offer.
  needs_recovery`), a new flight process for the same mission and URI that recovers the
  vehicle first (crash recovery or a reboot), then connects afresh and runs the preflight. It
  is a flight like any other: the e-stop keys and button act on it from its first moment.

The flight handle comes from ``flight_factory`` (a :class:`FlightProcess` by default), and
time from ``clock``, so tests can run the real App on a stepped, deterministic source.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, Protocol

from textual import events
from textual.app import App, SystemCommand
from textual.message import Message
from textual.screen import Screen

from groundstation.flight.operator import OperatorCommand
from groundstation.flight.recovery_offer import needs_recovery
from groundstation.flight.status import FlightResult, FlightState, FlightStatus
from groundstation.mission.model import Mission
from groundstation.tui.format import ENDED_STATES, FLYING_STATES
from groundstation.tui.keys import APP_BINDINGS, ESTOP_KEYS
from groundstation.tui.monitor import FlightMonitor
from groundstation.tui.redraw import FRAME_HZ, due
from groundstation.tui.screens.connect import ConnectScreen
from groundstation.tui.screens.crazyflie import CrazyflieScreen
from groundstation.tui.screens.flight import FlightScreen
from groundstation.tui.screens.modals import ConfirmModal
from groundstation.tui.screens.review import ReviewScreen

QUIT_TIMEOUT_S = 60.0
"""A quit waiting for the landing gives up after this long (the flight's own failsafes
still apply once the pipe closes)."""


class FlightHandle(Protocol):
    """What the console needs of a flight: :class:`FlightProcess` has all of it."""

    def status(self) -> tuple[int, FlightStatus | None]: ...
    def command(self, name: str) -> None: ...
    def key(self, key: str, action: str) -> None: ...
    def estop(self, reason: str = ..., source: str = ...) -> None: ...
    def poll_result(self, timeout_s: float = ...) -> FlightResult | None: ...
    def request_info(self, what: str, *args: Any) -> int: ...
    def info_replies(self) -> list[dict[str, Any]]: ...
    def close(self) -> None: ...

    @property
    def alive(self) -> bool: ...


FlightFactory = Callable[[str, dict[str, Any]], FlightHandle]


FLIGHT_STDERR = "flight-process.log"
"""In the log folder: the flight process's own messages (the console owns the terminal)."""


def start_flight_process(mission_path: str, options: dict[str, Any]) -> FlightHandle:
    from groundstation.flight.process import FlightProcess
    from groundstation.tui.priority import flight_start_method

    log_dir = Path(str(options.get("log_dir", "logs")))
    log_dir.mkdir(parents=True, exist_ok=True)
    return FlightProcess(mission_path, options, stderr_path=log_dir / FLIGHT_STDERR,
                         start_method=flight_start_method()).start()


class GroundStationApp(App[int]):
    """See the module docstring."""

    CSS_PATH = "app.tcss"
    TITLE = "groundstation"
    BINDINGS = APP_BINDINGS
    HORIZONTAL_BREAKPOINTS = [(0, "-narrow"), (100, "-wide")]
    VERTICAL_BREAKPOINTS = [(0, "-short"), (34, "-tall")]
    """Screen classes by the terminal's size (app.tcss): down to 80×24 every screen shows its
    controls (Connect, the mission list, the e-stop) without scrolling."""

    def __init__(self, mission: str | None = None, uri: str | None = None, *,
                 speed: str = "1", log_dir: str | Path | None = None,
                 flight_factory: FlightFactory | None = None,
                 clock: Callable[[], float] = time.monotonic, frame_hz: float = FRAME_HZ,
                 keymap: dict[str, str] | None = None, missions_dir: str | Path = "missions",
                 cursor_blink: bool = True, staggered: bool | None = None) -> None:
        super().__init__()
        from multiprocessing import resource_tracker

        from groundstation.tui.recording_summary import default_log_dir

        # spawn needs the tracker started while stderr is still a real file: Textual
        # replaces sys.stderr once it runs, and the tracker's start then fails
        resource_tracker.ensure_running()

        self.initial_mission = mission
        self.initial_uri = uri
        self.initial_speed = speed
        self.log_dir = Path(log_dir) if log_dir is not None else default_log_dir()
        self.missions_dir = Path(missions_dir)
        self.flight_factory = flight_factory or start_flight_process
        self.clock = clock
        self.frame_hz = frame_hz
        self.cursor_blink = cursor_blink
        """Off in snapshot tests: a blinking cursor makes screenshots differ."""
        self.staggered = frame_hz > 0 if staggered is None else staggered
        """Redraw the flight screen's parts on their own frames (:func:`redraw.due`); by
        default only with a frame timer (a test stepping frames by hand sees every part)."""
        self._keymap = keymap or {}
        self.flight: FlightHandle | None = None
        self.mission: Mission | None = None
        self.flight_uri = ""
        self.monitor: FlightMonitor | None = None
        self.result: FlightResult | None = None
        self.flight_screen: FlightScreen | None = None
        self.firmware = ""
        """The connected Crazyflie's firmware release and platform (the header shows it)."""
        self.recovering = False
        """The current flight process was started to recover the vehicle (until it has
        connected: the recovery runs before the preflight)."""
        self._last_flight: tuple[str, Mission, dict[str, Any]] | None = None
        self._firmware_asked = False
        self._frame = 0
        self._quit_requested_at: float | None = None
        self._info_handlers: dict[int, Callable[[dict[str, Any]], None]] = {}
        self._console_sink: Callable[[str], None] | None = None
        self.estops_sent = 0

    # -- lifecycle ---------------------------------------------------------------------------
    def on_mount(self) -> None:
        if self._keymap:
            self.set_keymap(self._keymap)
        self.push_screen(ConnectScreen(self.initial_mission, self.initial_uri,
                                       self.initial_speed, self.missions_dir))
        if self.frame_hz > 0:
            self.set_interval(1.0 / self.frame_hz, self.frame, name="frame")

    def on_unmount(self) -> None:
        self._close_flight()

    # -- the emergency stop --------------------------------------------------------------
    def post_message(self, message: Message) -> bool:
        """Every event reaches the App here, from the terminal driver's input thread too: an
        e-stop key stops the motors right here, before it is queued behind whatever the event
        loop is drawing; the binding then runs :meth:`action_estop` (the feedback) as usual."""
        if isinstance(message, events.Key) and message.key in self.estop_keys:
            self.estop_now("key")
        return super().post_message(message)

    @property
    def estop_keys(self) -> frozenset[str]:
        """The keys bound to the e-stop now (a keymap may have remapped them)."""
        keys = getattr(self, "_keymap", {}).get("estop", ESTOP_KEYS)
        return frozenset(k.strip() for k in keys.split(","))

    def estop_now(self, source: str) -> None:
        """The motors' part of the e-stop, safe from any thread and repeatable: the flight's
        inter-process event (:meth:`FlightProcess.estop`)."""
        flight = self.flight
        if flight is not None:
            flight.estop(f"operator ({source})", "ui")

    def action_estop(self, source: str = "key") -> None:
        """The motors stop: the inter-process event first (again, if the key's fast path in
        :meth:`post_message` already set it), everything else after."""
        self.estop_now(source)
        flight = self.flight
        self.estops_sent += 1
        if flight is None:
            self.notify("No flight to stop.", severity="warning")
            return
        if self.monitor is not None:
            self.monitor.note(f"EMERGENCY STOP sent ({source})")
        self.notify("EMERGENCY STOP sent", severity="error", timeout=8)

    # -- the flight ----------------------------------------------------------------------
    def begin_flight(self, mission_path: str, mission: Mission, options: dict[str, Any]) -> None:
        """Start the flight process (connect and preflight; no take-off) and show it."""
        self._close_flight()
        self._last_flight = (mission_path, mission, dict(options))
        self.recovering = bool(options.get("reboot"))
        self.firmware, self._firmware_asked = "", False
        opts = {"auto_start": False, "log_dir": str(self.log_dir), **options}
        opts.setdefault("ui_heartbeat", str(opts.get("speed", "1")) not in ("max", "lockstep"))
        self.mission = mission
        self.flight_uri = opts.get("uri") or "sim://"
        self.result = None
        self.monitor = FlightMonitor(mission)
        self.flight = self.flight_factory(mission_path, opts)
        if self.recovering:
            self.monitor.note("recovery: crash recovery or a reboot, then a fresh preflight")
        self.flight_screen = FlightScreen()
        self.push_screen(self.flight_screen)
        self.frame()

    def recovery_reason(self) -> str | None:
        """Why the ended flight left the vehicle needing a recovery, or None (still flying,
        not connected yet, or nothing to recover)."""
        return needs_recovery(self.result) if self._last_flight is not None else None

    def action_recover(self) -> None:
        """Recover the vehicle and connect again, for the same mission on the same URI: a
        new flight process with the ``reboot`` option (``fly --reboot``'s path: the recovery
        that fits, then the usual connect and preflight). Only once the flight has ended."""
        if self._last_flight is None:
            self.notify("Nothing to recover: connect first.", severity="warning")
            return
        if self.result is None:
            state = self.flight_state()
            hint = "land (a) or e-stop first" if state in FLYING_STATES else "end it first (n)"
            self.notify(f"The flight is {state}: {hint}.", severity="warning")
            return
        path, mission, options = self._last_flight
        while len(self.screen_stack) > 2:
            self.pop_screen()
        self.begin_flight(path, mission, {**options, "reboot": True})

    def send_command(self, name: str) -> None:
        """hold / resume / abort / start, logged in the console's event log."""
        if self.flight is None:
            self.notify("Not connected.", severity="warning")
            return
        self.flight.command(name)
        if self.monitor is not None:
            self.monitor.note(f"sent {name}")

    def flight_state(self) -> str:
        st = self.monitor.status if self.monitor is not None else None
        if self.result is not None:
            return "ended"
        return st.state if st is not None else (FlightState.CONNECTING if self.flight else "none")

    def end_flight(self) -> None:
        """Back to the connect screen after a flight ended (or before take-off)."""
        state = self.flight_state()
        if state in FLYING_STATES:
            self.notify("Still flying: land (a) or e-stop first.", severity="warning")
            return
        if state not in ("ended", "none") and state not in ENDED_STATES:
            # connected, not flying: end the flight process
            self.send_command(OperatorCommand.ABORT)
        self._close_flight()
        while len(self.screen_stack) > 2:
            self.pop_screen()

    def _close_flight(self) -> None:
        flight, self.flight = self.flight, None
        if flight is not None:
            flight.close()
        self.flight_screen = None

    def request_info(self, what: str, handler: Callable[[dict[str, Any]], None],
                     *args: Any) -> bool:
        """Ask the Crazyflie (through the flight process); ``handler`` gets the answer."""
        if self.flight is None or self.result is not None:
            return False
        rid = self.flight.request_info(what, *args)
        self._info_handlers[rid] = handler
        return True

    def set_console_sink(self, sink: Callable[[str], None] | None) -> None:
        self._console_sink = sink

    # -- the frame -----------------------------------------------------------------------
    def frame(self) -> None:
        """Read the flight once, heartbeat it, and refresh what is on screen; nothing once the
        App has stopped running (it is shutting down: a frame timer may still fire while the
        screens are pruned, and a write to the event log then starts a thread worker on a Log
        already unmounted, which no unmount cancels and which fails with NoActiveAppError
        once the Log is detached)."""
        if not self.is_running:
            return
        self._frame += 1
        flight = self.flight
        if flight is not None and self.result is None:
            flight.command(OperatorCommand.HEARTBEAT)
            result = flight.poll_result(0.0)
            for reply in flight.info_replies():
                self._dispatch_info(reply)
            seq, st = flight.status()
            assert self.monitor is not None
            self.monitor.update(seq, st, self.clock())
            if st is not None and st.state != FlightState.CONNECTING:
                self.recovering = False
            if not self._firmware_asked and st is not None and st.state == FlightState.READY:
                self._firmware_asked = self.request_info("firmware", self._got_firmware)
            if result is not None:
                self.result = result
                self.recovering = False
                self.monitor.note(f"flight ended: {result.reason}")
                if result.log_path:
                    self.monitor.note(f"recording: {result.log_path}")
                if not self.firmware:
                    self.firmware = firmware_of(result.preflight)
                why = needs_recovery(result)
                if why is not None:
                    self.monitor.note(f"{why}: b recovers it")
        screen = self.screen
        if isinstance(screen, FlightScreen) and self.monitor is not None:
            screen.show(self.monitor, self.result, due(self._frame, self.staggered))
        if self._quit_requested_at is not None:
            if self.flight is None or self.result is not None or not self.flight.alive:
                self.exit(0 if self.result is None or self.result.ok else 1)
            elif self.clock() - self._quit_requested_at > QUIT_TIMEOUT_S:
                self.exit(1)

    def _got_firmware(self, reply: dict[str, Any]) -> None:
        if reply.get("ok") and reply.get("data"):
            self.firmware = str(reply["data"])
            if self.monitor is not None:
                self.monitor.note(f"firmware: {self.firmware}")

    def _dispatch_info(self, reply: dict[str, Any]) -> None:
        if reply.get("what") == "console" and reply.get("id") == 0:
            if self._console_sink is not None:
                self._console_sink(reply.get("data", {}).get("text", ""))
            return
        handler = self._info_handlers.pop(int(reply.get("id", -1)), None)
        if handler is not None:
            handler(reply)

    # -- navigation ----------------------------------------------------------------------
    def action_show_flight(self) -> None:
        if self.flight_screen is None or self.flight_screen not in self.screen_stack:
            self.notify("No flight yet: connect first.", severity="information")
            return
        while self.screen is not self.flight_screen:
            self.pop_screen()

    def action_show_crazyflie(self) -> None:
        if not isinstance(self.screen, CrazyflieScreen):
            self.push_screen(CrazyflieScreen())

    def action_show_review(self) -> None:
        if not isinstance(self.screen, ReviewScreen):
            self.push_screen(ReviewScreen(self.log_dir))

    # -- quitting ------------------------------------------------------------------------
    def action_request_quit(self) -> None:
        state = self.flight_state()
        if self.flight is None or state in ("ended", *ENDED_STATES):
            self.exit(0)
            return
        if self._quit_requested_at is not None:
            self.notify("Quitting once the flight has ended (e-stop: F12).")
            return
        if state in FLYING_STATES:
            def confirmed(yes: bool | None) -> None:
                if yes:
                    self.send_command(OperatorCommand.ABORT)
                    self._quit_requested_at = self.clock()
                    self.notify("Landing; the console quits once the drone is down.")

            self.push_screen(ConfirmModal(
                "Quit while flying?",
                "The drone lands first (as abort does); the console quits once it is down. "
                "The emergency stop stays on F12 / Ctrl+E.", yes="Land and quit",
                no="Keep flying"), confirmed)
            return
        # connected but on the ground: end the flight process
        self.send_command(OperatorCommand.ABORT)
        self._quit_requested_at = self.clock()

    def action_quit(self) -> None:  # Textual's own quit (palette, ctrl+q) goes the same way
        self.action_request_quit()

    # -- the command palette -----------------------------------------------------------------
    def get_system_commands(self, screen: Screen[Any]) -> Iterable[SystemCommand]:
        yield SystemCommand("Emergency stop", "Stop the motors now (F12 / Ctrl+E)",
                            lambda: self.action_estop("palette"))
        yield SystemCommand("Hold", "Hold position; the mission clock stops",
                            lambda: self.send_command(OperatorCommand.HOLD))
        yield SystemCommand("Resume", "Resume the mission",
                            lambda: self.send_command(OperatorCommand.RESUME))
        yield SystemCommand("Abort and land", "Land now; the mission counts as failed",
                            lambda: self.send_command(OperatorCommand.ABORT))
        yield SystemCommand("Recover and reconnect",
                            "After a flight: crash recovery or a reboot, then a new preflight (b)",
                            self.action_recover)
        yield SystemCommand("Crazyflie", "Parameters, log TOC, console",
                            self.action_show_crazyflie)
        yield SystemCommand("Review", "Recordings in the log folder", self.action_show_review)
        yield SystemCommand("Quit", "Quit (lands first while flying)", self.action_request_quit)
        yield from super().get_system_commands(screen)


def firmware_of(preflight: list[str]) -> str:
    """The firmware text of a preflight's report (its ``firmware`` line), or ''."""
    line = next((ln for ln in preflight if ln.startswith(("ok   firmware: ", "FAIL firmware: "))),
                "")
    return line.split(": ", 1)[1] if line else ""
