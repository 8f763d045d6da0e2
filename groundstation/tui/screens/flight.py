"""The flight screen: is everything healthy, where is the mission, and one key to stop.

Panels (each a fixed-size :class:`Panel` updated with ``layout=False``, so a refresh
re-renders only that panel, and only its lines that changed): link, battery, supervisor; live
telemetry; the mission's steps with the current one's progress; the controller per channel;
loop health; three traces (z, x, pitch against their references); the event log, written in
batches. The large e-stop button calls the App's e-stop action, the same one the priority
keys call. Once a flight has ended with the vehicle locked or crashed, a recovery button (and
``b``) appears under it: the App's recovery (a new flight process that recovers the vehicle,
then connects and runs the preflight). The header shows the connected firmware.

The App's frame tick calls :meth:`FlightScreen.show` with the parts due on that frame
(:mod:`groundstation.tui.redraw`); a due panel is redrawn only if what it shows changed (its
:func:`signature`). The screen never reads the flight itself.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Hashable

from rich.table import Table
from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Button, Footer, Log

from groundstation.flight.operator import OperatorCommand
from groundstation.flight.status import FlightResult, FlightState, FlightStatus
from groundstation.tui import format as fmt
from groundstation.tui.keys import ESTOP_KEYS, FLIGHT_BINDINGS
from groundstation.tui.monitor import FlightMonitor
from groundstation.tui.redraw import Due, due
from groundstation.tui.screens.modals import ConfirmModal
from groundstation.tui.widgets.panel import Panel
from groundstation.tui.widgets.plot import TracePlot

LOG_LINES = 500
EVERY_PART = due(0, staggered=False)


Rows = list[tuple[str | Text, ...]]
"""A panel's content as rows of cells, before it becomes a Rich table."""


def _kv(rows: Rows) -> Table:
    t = Table.grid(padding=(0, 1))
    t.add_column(style="dim", no_wrap=True)
    t.add_column(no_wrap=True)
    for k, v in rows:
        t.add_row(k, v)
    return t


def signature(content: str | Text | Rows) -> Hashable:
    """What a panel shows, comparable: equal signatures draw the same cells (text, style and
    spans), so the panel need not be redrawn."""
    if isinstance(content, str):
        return content
    if isinstance(content, Text):
        return content.plain, str(content.style), tuple(content.spans)
    return tuple(signature(cell) for row in content for cell in row)


def header_text(app_uri: str, mission: str, st: FlightStatus | None,
                result: FlightResult | None, firmware: str = "", recovering: bool = False,
                recovery: str | None = None) -> Text:
    """Two lines: the state, mission, clock, step, URI and firmware; then the result (with
    the recovery's offer, ``recovery``: why it is needed) or the flight's latest message."""
    state = st.state if st is not None else FlightState.CONNECTING
    text = Text(no_wrap=True, overflow="ellipsis")  # two lines at any width
    if recovering and result is None and state == FlightState.CONNECTING:
        text.append(f" {'RECOVERING':^10} ", style="bold yellow")
    else:
        text.append(f" {state.upper():^10} ", style=fmt.STATE_STYLE.get(state, "bold"))
    text.append(f" {mission} ", style="bold")
    text.append(f"t {fmt.clock(st.t_s if st else 0.0)} ")
    if st is not None and st.step_name:
        text.append(f"{st.step_name} ", style="bold")
        text.append(f"{st.activity} ", style="dim")
    text.append(f" {app_uri[:40]}", style="dim")
    if firmware:
        text.append(f"  fw {firmware_short(firmware)}", style="dim")
    if result is not None:
        text.append(f"\n {'OK' if result.ok else 'FAILED'}: {result.reason}",
                    style="green" if result.ok else "bold red")
        if recovery is not None:
            text.append("  b: recover", style="bold yellow")
    elif st is not None and st.message:
        text.append(f"\n {st.message[:110]}", style="italic")
    return text


def firmware_short(text: str) -> str:
    """``2025.02 on Crazyflie 2.1, CRTP protocol 12; warning…`` → ``2025.02 on Crazyflie
    2.1`` (the release and platform; the full line is in the event log and the preflight)."""
    return text.split(", CRTP", 1)[0].split(";", 1)[0]


def health_rows(st: FlightStatus, min_battery_v: float, rate_hz: float) -> Rows:
    loss = fmt.link_loss_pct(st)
    link = Text(f"{fmt.num(st.link_quality_pct, '.0f', 3, 0.0)} % ok, loss "
                f"{fmt.num(loss, '.0f', 3)} %",
                style="red" if loss > 10 else ("yellow" if loss > 2 else "green"))
    lat = Text(f"{fmt.num(st.link_latency_ms, '.1f', 5)} ms RSSI "
               f"{fmt.num(st.link_rssi, '.0f', 4, 0.0)} age "
               f"{fmt.num(st.telemetry_age_ms, '.0f', 4)} ms")
    pct = fmt.battery_pct(st)
    bat = Text(f"{fmt.num(st.battery_v, '.2f', 5, 0.0)} V  {fmt.num(pct, '.0f', 3)} %",
               style=fmt.battery_style(st.battery_v, min_battery_v))
    sup_text, sup_style = fmt.supervisor_summary(st.supervisor_bits)
    sup = Text(f"{sup_text:<12}", style=sup_style)
    flags = ", ".join(f for f in fmt.supervisor_flags(st.supervisor_bits)
                      if f in ("can arm", "can fly", "hl active"))
    if flags:
        sup.append(f" {flags}", style="dim")
    lp99 = st.lateness_p99_ms
    loop = Text(f"{rate_hz:5.1f} Hz p99 {lp99:5.2f} ms ovr {st.overruns:3d}",
                style="red" if st.overruns else ("yellow" if lp99 > 2 else "green"))
    rec = Text(f"dropped {st.recorder_dropped}", style="red" if st.recorder_dropped else "green")
    return [("link", link), ("", lat), ("batt", bat), ("sup", sup),
            ("loop", loop), ("rec", rec)]


def telemetry_rows(st: FlightStatus) -> Rows:
    x, y, z = st.pos_m
    vx, vy, vz = st.vel_mps
    rr, pp, yy = (fmt.deg(a) for a in st.rpy_rad)
    wall = fmt.num(st.front_range_m, ".3f", 6)
    contact = ("PERCHED" if st.perched else ("contact" if st.contact else "")).ljust(7)
    return [
        ("pos m", f"{x:+6.2f} {y:+6.2f} {z:+6.2f}"),
        ("ref m", f"{st.ref_m[0]:+6.2f} {st.ref_m[1]:+6.2f} {st.ref_m[2]:+6.2f}"),
        ("vel m/s", f"{vx:+6.2f} {vy:+6.2f} {vz:+6.2f}"),
        ("att °", f"{rr:+6.1f} {pp:+6.1f} {yy:+6.1f}"),
        ("pitch→θd", f"{pp:+6.1f}° → {fmt.deg(st.theta_d_rad):+6.1f}°"),
        ("wall m", f"{wall}  {contact}"),
        ("flow", f"squal {fmt.num(st.flow_squal, '.0f', 3)}"),
        ("thrust", f"{st.setpoint[3]:6.0f}  (r {st.setpoint[0]:+5.1f} p {st.setpoint[1]:+5.1f})"),
    ]


def controller_cells(st: FlightStatus) -> Rows:
    return [(axis, f"{e:+7.3f}", f"{big_e:+7.3f}", f"{w:6.3f}",
             Text("SAT", style="bold yellow") if sat else Text("·", style="dim"),
             Text("FRZ", style="cyan") if frozen else Text("·", style="dim"))
            for axis, e, big_e, w, sat, frozen in fmt.controller_rows(st)]


def controller_table(rows: Rows) -> Table:
    t = Table(box=None, padding=(0, 1), pad_edge=False, show_edge=False, header_style="dim")
    for col in ("ch", "e m", "E", "‖Ŵ‖", "sat", "frz"):
        t.add_column(col, justify="right", no_wrap=True)
    for row in rows:
        t.add_row(*row)
    return t


def steps_text(monitor: FlightMonitor) -> Text:
    text = Text()
    for v in monitor.steps():
        mark = {"done": "✔", "current": "▶", "pending": " "}[v.state]
        style = {"done": "green", "current": "bold", "pending": "dim"}[v.state]
        planned = f"{v.planned_s:4.1f}s" if v.planned_s is not None else "  ?  "
        name = v.kind if v.name == f"{v.index + 1}:{v.kind}" else v.name
        text.append(f"{mark}{v.index + 1:>2} {name[:11]:<11} {planned}", style=style)
        if v.state == "current":
            bar = round(v.progress * 10)
            text.append(f" {'█' * bar}{'░' * (10 - bar)} {v.elapsed_s:4.1f}")
        text.append("\n")
    return text


class FlightScreen(Screen[None]):
    """See the module docstring."""

    BINDINGS = FLIGHT_BINDINGS

    def __init__(self) -> None:
        super().__init__()
        self.redraws: Counter[str] = Counter()
        """Redraws per panel (and ``plots`` for the three traces at once) since mounting:
        the redraw budget's measure (tests/tui/test_redraw_budget.py)."""

    def compose(self) -> ComposeResult:
        yield Panel(id="flight-header")
        with Horizontal(id="flight-top"):
            with Vertical(id="flight-left"):
                yield Panel(id="health", classes="panel")
                yield Panel(id="telemetry", classes="panel")
            with Vertical(id="flight-mid"):
                yield TracePlot("z (m) vs reference", id="plot-z")
                yield TracePlot("x (m) vs reference", id="plot-x")
                yield TracePlot("pitch (°) vs θd", id="plot-pitch")
            with Vertical(id="flight-right"):
                yield Button(f"EMERGENCY STOP\n{ESTOP_KEYS.replace(',', ' / ').upper()}",
                             variant="error", id="estop-button")
                yield Button("Recover + reconnect (b)", variant="warning", id="recover-button")
                yield Panel(id="steps", classes="panel")
                yield Panel(id="controller", classes="panel")
        yield Log(max_lines=LOG_LINES, id="events", auto_scroll=True)
        yield Footer()

    def on_mount(self) -> None:
        self.query_one("#health").border_title = "health"
        self.query_one("#telemetry").border_title = "telemetry"
        self.query_one("#steps").border_title = "mission"
        self.query_one("#controller").border_title = "controller"
        self.query_one("#events").border_title = "events"
        self._widgets = {w.id: w for w in self.query("Panel, TracePlot, Log, Button") if w.id}
        self._widgets["recover-button"].display = False
        self._shown: dict[str, Hashable] = {}
        """The traces' data as last drawn (first time, length, last time)."""

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "estop-button":
            self.app.action_estop("button")  # type: ignore[attr-defined]
        elif event.button.id == "recover-button":
            self.app.action_recover()  # type: ignore[attr-defined]

    # -- drawing (called by the App's frame tick) ----------------------------------------------
    def show(self, monitor: FlightMonitor, result: FlightResult | None,
             due: Due = EVERY_PART) -> None:
        """Redraw the parts ``due`` names whose content changed since they were last drawn."""
        if not getattr(self, "_widgets", None):
            return
        st = monitor.status
        mission = monitor.mission
        app = self.app
        recovery = app.recovery_reason() if result is not None else None  # type: ignore[attr-defined]
        if due.header:
            self._put("flight-header", header_text(
                getattr(app, "flight_uri", ""), mission.name if mission else "?", st, result,
                getattr(app, "firmware", ""), getattr(app, "recovering", False), recovery))
        button = self._widgets["recover-button"]
        if button.display != (recovery is not None):
            button.display = recovery is not None
        if st is not None and due.left:
            min_v = mission.safety.min_battery_v if mission else 3.2
            self._put("health", health_rows(st, min_v, monitor.loop_rate_hz), _kv, True)
            self._put("telemetry", telemetry_rows(st), _kv, True)
        if due.right:
            if st is not None:
                self._put("controller", controller_cells(st), controller_table)
            self._put("steps", steps_text(monitor), line_by_line=True)
        if due.plots:
            self._plot(monitor)
        if due.log:
            lines = monitor.drain_events()
            if lines:
                self._widgets["events"].write_lines(lines)
                self.redraws["events"] += 1

    def _put(self, wid: str, content: Text | Rows,
             build: Callable[[Rows], Table] | None = None, line_by_line: bool = False) -> None:
        if isinstance(content, Text):
            lines = [signature(line) for line in content.split("\n")] if line_by_line \
                else [signature(content)]
        else:
            lines = [signature([row]) for row in content] if line_by_line \
                else [signature(content)]
        shown = build(content) if build is not None else content  # type: ignore[arg-type]
        if self._widgets[wid].show(shown, lines, line_by_line):
            self.redraws[wid] += 1

    def _plot(self, monitor: FlightMonitor) -> None:
        s = monitor.series
        t = s["t"]
        key = (len(t), t[0], t[-1]) if t else ()
        if self._shown.get("plots") == key:
            return
        self._shown["plots"] = key
        w = self._widgets
        w["plot-z"].set_data(t, [(s["z"], "bold green"), (s["z_ref"], "bright_black")], 0.1)
        w["plot-x"].set_data(t, [(s["x"], "bold cyan"), (s["x_ref"], "bright_black")], 0.1)
        w["plot-pitch"].set_data(t, [(s["pitch"], "bold magenta"),
                                     (s["pitch_ref"], "bright_black")], 5.0)
        self.redraws["plots"] += 1

    # -- keys ----------------------------------------------------------------------------
    def action_start(self) -> None:
        app = self.app
        state = app.flight_state()  # type: ignore[attr-defined]
        if state != FlightState.READY:
            self.notify(f"Cannot start: the flight is {state} (it must be ready).",
                        severity="warning")
            return
        mission = app.mission  # type: ignore[attr-defined]

        def confirmed(yes: bool | None) -> None:
            if yes:
                app.send_command(OperatorCommand.START)  # type: ignore[attr-defined]

        self.app.push_screen(ConfirmModal(
            "Arm and take off?",
            f"Mission {mission.name if mission else '?'} on {app.flight_uri}: "  # type: ignore[attr-defined]
            "the motors start and the mission runs. E-stop: F12 / Ctrl+E.",
            yes="Arm and start", no="Cancel"), confirmed)

    def action_hold(self) -> None:
        self.app.send_command(OperatorCommand.HOLD)  # type: ignore[attr-defined]

    def action_resume(self) -> None:
        self.app.send_command(OperatorCommand.RESUME)  # type: ignore[attr-defined]

    def action_abort(self) -> None:
        self.app.send_command(OperatorCommand.ABORT)  # type: ignore[attr-defined]

    def action_new_flight(self) -> None:
        self.app.end_flight()  # type: ignore[attr-defined]
