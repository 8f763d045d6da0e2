"""The connect screen: which Crazyflie (URI, or one found by a scan), which mission (validated
as it is picked, every problem shown as ``file:line:col: message``), and Connect.

The scan runs cflib's ``scan_interfaces`` in a thread worker (it can take seconds with a
radio attached) that only posts its result back; the validation is the loader's own check,
the same as ``groundstation check``. Connecting starts the flight process, which connects and
runs the preflight; nothing takes off until the operator arms on the flight screen.
"""

from __future__ import annotations

import os
from pathlib import Path

from rich.text import Text
from textual import on, work
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.screen import Screen
from textual.widgets import Button, Footer, Input, Label, OptionList, Select, Static
from textual.widgets.option_list import Option

from groundstation.mission.loader import check, summary
from groundstation.mission.model import Mission
from groundstation.tui.keys import CONNECT_BINDINGS
from groundstation.tui.screens import apply_cursor_blink

DEFAULT_URI = "sim://"


def default_uri(given: str | None) -> str:
    """``--uri``, else ``$CFLIB_URI``, else ``sim://`` (never a radio by accident)."""
    return given or os.environ.get("CFLIB_URI") or DEFAULT_URI


def scan() -> list[tuple[str, str]]:
    """What cflib finds on every interface (radios, USB, UDP, the built-in sim://)."""
    import cflib.crtp

    import groundstation.sim  # noqa: F401  (registers sim://)

    cflib.crtp.init_drivers()
    return [(str(uri), str(desc)) for uri, desc in cflib.crtp.scan_interfaces()]


class ConnectScreen(Screen[None]):
    """See the module docstring."""

    BINDINGS = CONNECT_BINDINGS

    def __init__(self, mission: str | None, uri: str | None, speed: str,
                 missions_dir: Path) -> None:
        super().__init__()
        self._initial_mission = mission
        self._uri = default_uri(uri)
        self._speed = speed if speed in ("1", "max") else "1"
        self._missions_dir = missions_dir
        self.mission: Mission | None = None
        self.mission_path: str | None = None

    def compose(self) -> ComposeResult:
        with Horizontal(id="connect-body"):
            with Vertical(id="connect-left"):
                yield Label("Crazyflie URI", classes="field-label")
                yield Input(self._uri, id="uri", placeholder="sim:// radio://0/80/2M/E7E7E7E7E7 "
                            "usb://0 udp://127.0.0.1:19850")
                with Horizontal(classes="row"):
                    yield Button("Scan ^s", id="scan")
                    yield Select([("real time", "1"), ("lockstep, as fast as possible", "max")],
                                 value=self._speed, allow_blank=False, id="speed")
                    yield Select([("mission ctl", ""), ("ChNN", "chnn"),
                                  ("FL + PD", "fl"), ("PID", "pid")], value="",
                                 allow_blank=False, id="controller")
                yield OptionList(id="scan-results")
                yield Label("Mission", classes="field-label")
                yield Input(self._initial_mission or "", id="mission-path",
                            placeholder="path to a mission YAML")
                yield OptionList(*self._mission_options(), id="missions")
                yield Button("Connect and preflight (ctrl+g)", variant="success", id="connect")
            with VerticalScroll(id="connect-right"):
                yield Static("Pick a mission.", id="validation")
        yield Footer()

    def _mission_options(self) -> list[Option]:
        d = self._missions_dir
        files = sorted(d.glob("*.yaml")) if d.is_dir() else []
        return [Option(str(p), id=str(p)) for p in files]

    def on_mount(self) -> None:
        apply_cursor_blink(self)
        self.query_one("#validation").border_title = "validation"
        self._scan_status("found: press Scan to list what cflib finds")
        self.query_one("#missions").border_title = f"missions in {self._missions_dir}/"
        if self._initial_mission:
            self.validate(self._initial_mission)
        self.query_one("#mission-path", Input).focus()

    # -- the mission ---------------------------------------------------------------------
    def validate(self, path: str) -> bool:
        """Check the mission and show the plan, or every problem with its position."""
        box = self.query_one("#validation", Static)
        self.mission, self.mission_path = None, None
        if not path:
            box.update("Pick a mission.")
            return False
        if not Path(path).is_file():
            box.update(Text(f"{path}: no such file", style="bold red"))
            return False
        mission, problems = check(path)
        if mission is None or problems:
            text = Text()
            text.append(f"{len(problems)} problem(s); cannot fly:\n", style="bold red")
            for p in problems:
                text.append(f"{p}\n", style="red")
            box.update(text)
            return False
        self.mission, self.mission_path = mission, path
        text = Text()
        text.append("valid\n", style="bold green")
        text.append(summary(mission))
        box.update(text)
        return True

    @on(OptionList.OptionSelected, "#missions")
    def _picked(self, event: OptionList.OptionSelected) -> None:
        path = str(event.option.id)
        self.query_one("#mission-path", Input).value = path
        self.validate(path)

    @on(Input.Submitted, "#mission-path")
    def _typed(self, event: Input.Submitted) -> None:
        self.validate(event.value.strip())

    @on(OptionList.OptionSelected, "#scan-results")
    def _picked_uri(self, event: OptionList.OptionSelected) -> None:
        self.query_one("#uri", Input).value = str(event.option.id)

    # -- scanning ------------------------------------------------------------------------
    def _scan_status(self, text: str) -> None:
        """The scan's state, in the title of the list it fills (one line less on a small
        terminal than a line of its own)."""
        self.query_one("#scan-results").border_title = text

    def action_scan(self) -> None:
        self._scan_status("scanning ...")
        self._scan()

    @work(thread=True, exclusive=True, exit_on_error=False, group="scan")
    def _scan(self) -> None:
        try:
            found = scan()
            error = ""
        except Exception as exc:  # a missing radio driver must not take the console down
            found, error = [], str(exc)
        self.app.call_from_thread(self._show_scan, found, error)

    def _show_scan(self, found: list[tuple[str, str]], error: str) -> None:
        results = self.query_one("#scan-results", OptionList)
        results.clear_options()
        for uri, desc in found:
            results.add_option(Option(f"{uri}  {desc}", id=uri))
        self._scan_status(f"scan failed: {error}" if error else f"{len(found)} found")

    # -- connecting ----------------------------------------------------------------------
    @on(Button.Pressed, "#scan")
    def _scan_pressed(self) -> None:
        self.action_scan()

    @on(Button.Pressed, "#connect")
    def _connect_pressed(self) -> None:
        self.action_connect()

    def action_connect(self) -> None:
        path = self.query_one("#mission-path", Input).value.strip()
        if (self.mission_path != path or self.mission is None) and not self.validate(path):
            self.notify("Fix the mission first.", severity="error")
            return
        assert self.mission is not None and self.mission_path is not None
        uri = self.query_one("#uri", Input).value.strip() or DEFAULT_URI
        speed = str(self.query_one("#speed", Select).value)
        if speed == "max" and not uri.startswith("sim://"):
            self.notify("Lockstep needs sim://; flying in real time.", severity="warning")
            speed = "1"
        options: dict[str, object] = {"uri": uri, "speed": speed}
        controller = str(self.query_one("#controller", Select).value or "")
        if controller:
            options["controller"] = controller
        self.app.begin_flight(self.mission_path, self.mission, options)  # type: ignore[attr-defined]
