"""The flight screen: is everything healthy, where is the mission, and one key to stop.

Panels (each a fixed-size ``Static`` updated with ``layout=False``, so a refresh re-renders
only that panel): link, battery, supervisor; live telemetry; the mission's steps with the
current one's progress; the controller per channel; loop health; three traces (z, x, pitch
against their references); the event log, written in batches. The large e-stop button calls
the App's e-stop action, the same one the priority keys call.

The App's frame tick calls :meth:`FlightScreen.show`; the screen never reads the flight itself.
"""

from __future__ import annotations

from rich.table import Table
from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Button, Footer, Log, Static

from groundstation.flight.operator import OperatorCommand
from groundstation.flight.status import FlightResult, FlightState, FlightStatus
from groundstation.tui import format as fmt
from groundstation.tui.keys import ESTOP_KEYS, FLIGHT_BINDINGS
from groundstation.tui.monitor import FlightMonitor
from groundstation.tui.screens.modals import ConfirmModal
from groundstation.tui.widgets.plot import TracePlot

LOG_LINES = 500


def _kv(rows: list[tuple[str, str | Text]]) -> Table:
    t = Table.grid(padding=(0, 1))
    t.add_column(style="dim", no_wrap=True)
    t.add_column(no_wrap=True)
    for k, v in rows:
        t.add_row(k, v)
    return t


def header_text(app_uri: str, mission: str, st: FlightStatus | None,
                result: FlightResult | None) -> Text:
    state = st.state if st is not None else FlightState.CONNECTING
    text = Text()
    text.append(f" {state.upper():^10} ", style=fmt.STATE_STYLE.get(state, "bold"))
    text.append(f"  mission {mission}  ", style="bold")
    text.append(f"t {fmt.clock(st.t_s if st else 0.0)}  ")
    if st is not None and st.step_name:
        text.append(f"step {st.step_name} ", style="bold")
        text.append(f"{st.activity}  ", style="dim")
    text.append(app_uri[:60], style="dim")
    if result is not None:
        text.append(f"\n {'OK' if result.ok else 'FAILED'}: {result.reason}",
                    style="green" if result.ok else "bold red")
    elif st is not None and st.message:
        text.append(f"\n {st.message[:110]}", style="italic")
    return text


def health_table(st: FlightStatus, min_battery_v: float, rate_hz: float) -> Table:
    loss = fmt.link_loss_pct(st)
    link = Text(f"{fmt.num(st.link_quality_pct, '.0f', 3, 0.0)} % ok, loss "
                f"{fmt.num(loss, '.0f', 3)} %",
                style="red" if loss > 10 else ("yellow" if loss > 2 else "green"))
    lat = Text(f"{fmt.num(st.link_latency_ms, '.1f', 5)} ms  RSSI "
               f"{fmt.num(st.link_rssi, '.0f', 4, 0.0)}  age "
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
    return _kv([("link", link), ("", lat), ("battery", bat), ("sup", sup),
                ("loop", loop), ("recorder", rec)])


def telemetry_table(st: FlightStatus) -> Table:
    x, y, z = st.pos_m
    vx, vy, vz = st.vel_mps
    rr, pp, yy = (fmt.deg(a) for a in st.rpy_rad)
    wall = fmt.num(st.front_range_m, ".3f", 6)
    contact = ("PERCHED" if st.perched else ("contact" if st.contact else "")).ljust(7)
    return _kv([
        ("pos m", f"{x:+6.2f} {y:+6.2f} {z:+6.2f}"),
        ("ref m", f"{st.ref_m[0]:+6.2f} {st.ref_m[1]:+6.2f} {st.ref_m[2]:+6.2f}"),
        ("vel m/s", f"{vx:+6.2f} {vy:+6.2f} {vz:+6.2f}"),
        ("att °", f"{rr:+6.1f} {pp:+6.1f} {yy:+6.1f}"),
        ("pitch→θd", f"{pp:+6.1f}° → {fmt.deg(st.theta_d_rad):+6.1f}°"),
        ("wall m", f"{wall}  {contact}"),
        ("flow", f"squal {fmt.num(st.flow_squal, '.0f', 3)}"),
        ("thrust", f"{st.setpoint[3]:6.0f}  (r {st.setpoint[0]:+5.1f} p {st.setpoint[1]:+5.1f})"),
    ])


def controller_table(st: FlightStatus) -> Table:
    t = Table(box=None, padding=(0, 1), show_edge=False, header_style="dim")
    for col in ("ch", "e m", "E", "‖Ŵ‖", "sat", "frz"):
        t.add_column(col, justify="right", no_wrap=True)
    for axis, e, big_e, w, sat, frozen in fmt.controller_rows(st):
        t.add_row(axis, f"{e:+7.3f}", f"{big_e:+7.3f}", f"{w:6.3f}",
                  Text("SAT", style="bold yellow") if sat else Text("·", style="dim"),
                  Text("FRZ", style="cyan") if frozen else Text("·", style="dim"))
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

    def compose(self) -> ComposeResult:
        yield Static(id="flight-header")
        with Horizontal(id="flight-top"):
            with Vertical(id="flight-left"):
                yield Static(id="health", classes="panel")
                yield Static(id="telemetry", classes="panel")
            with Vertical(id="flight-mid"):
                yield TracePlot("z (m) vs reference", id="plot-z")
                yield TracePlot("x (m) vs reference", id="plot-x")
                yield TracePlot("pitch (°) vs θd", id="plot-pitch")
            with Vertical(id="flight-right"):
                yield Button(f"EMERGENCY STOP\n{ESTOP_KEYS.replace(',', ' / ').upper()}",
                             variant="error", id="estop-button")
                yield Static(id="steps", classes="panel")
                yield Static(id="controller", classes="panel")
        yield Log(max_lines=LOG_LINES, id="events", auto_scroll=True)
        yield Footer()

    def on_mount(self) -> None:
        self.query_one("#health").border_title = "health"
        self.query_one("#telemetry").border_title = "telemetry"
        self.query_one("#steps").border_title = "mission"
        self.query_one("#controller").border_title = "controller"
        self.query_one("#events").border_title = "events"
        self._widgets = {w.id: w for w in self.query("Static, TracePlot, Log") if w.id}

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "estop-button":
            self.app.action_estop("button")  # type: ignore[attr-defined]

    # -- drawing (called by the App's frame tick) ----------------------------------------------
    def show(self, monitor: FlightMonitor, result: FlightResult | None, *, plots: bool = True,
             log: bool = True) -> None:
        w = getattr(self, "_widgets", None)
        if not w:
            return
        app = self.app
        st = monitor.status
        mission = monitor.mission
        w["flight-header"].update(header_text(getattr(app, "flight_uri", ""),
                                              mission.name if mission else "?", st, result),
                                  layout=False)
        if st is not None:
            min_v = mission.safety.min_battery_v if mission else 3.2
            w["health"].update(health_table(st, min_v, monitor.loop_rate_hz), layout=False)
            w["telemetry"].update(telemetry_table(st), layout=False)
            w["controller"].update(controller_table(st), layout=False)
        w["steps"].update(steps_text(monitor), layout=False)
        if plots:
            s = monitor.series
            t = s["t"]
            w["plot-z"].set_data(t, [(s["z"], "bold green"), (s["z_ref"], "bright_black")], 0.1)
            w["plot-x"].set_data(t, [(s["x"], "bold cyan"), (s["x_ref"], "bright_black")], 0.1)
            w["plot-pitch"].set_data(t, [(s["pitch"], "bold magenta"),
                                         (s["pitch_ref"], "bright_black")], 5.0)
        if log:
            lines = monitor.drain_events()
            if lines:
                w["events"].write_lines(lines)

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
