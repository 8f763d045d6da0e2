"""The Crazyflie screen, as cfclient has it: parameters (browse by group, search, set with a
confirmation), the log TOC, and the Crazyflie's console text.

Only the flight process holds the link, so every question goes through it
(:mod:`groundstation.flight.vehicle_info`) and comes back on the App's frame tick; this
screen never waits for an answer.
"""

from __future__ import annotations

from typing import Any

from textual import on
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import (
    DataTable,
    Footer,
    Input,
    Log,
    OptionList,
    Static,
    TabbedContent,
    TabPane,
)
from textual.widgets.option_list import Option

from groundstation.tui.keys import CRAZYFLIE_BINDINGS
from groundstation.tui.screens import apply_cursor_blink
from groundstation.tui.screens.modals import ConfirmModal, ParamSetModal

ALL_GROUPS = "(all)"


def filter_params(rows: list[dict[str, str]], group: str, query: str) -> list[dict[str, str]]:
    """Rows of ``group`` (or all) whose full name contains ``query`` (case-insensitive)."""
    q = query.strip().lower()
    return [r for r in rows
            if (group == ALL_GROUPS or r["name"].split(".", 1)[0] == group)
            and (not q or q in r["name"].lower())]


class CrazyflieScreen(Screen[None]):
    """See the module docstring."""

    BINDINGS = CRAZYFLIE_BINDINGS

    def __init__(self) -> None:
        super().__init__()
        self.params: list[dict[str, str]] = []
        self.log_toc: list[dict[str, str]] = []
        self._group = ALL_GROUPS

    def compose(self) -> ComposeResult:
        yield Static("", id="cf-status")
        with TabbedContent(id="cf-tabs"):
            with TabPane("Parameters", id="tab-params"), Horizontal():
                yield OptionList(id="param-groups")
                with Vertical():
                    yield Input(placeholder="search parameters (e.g. stab, sim.loss)",
                                id="param-search")
                    yield DataTable(id="param-table", cursor_type="row", zebra_stripes=True)
            with TabPane("Log TOC", id="tab-log"):
                yield DataTable(id="log-table", cursor_type="row", zebra_stripes=True)
            with TabPane("Console", id="tab-console"):
                yield Log(max_lines=2000, id="cf-console")
        yield Footer()

    def on_mount(self) -> None:
        apply_cursor_blink(self)
        pt = self.query_one("#param-table", DataTable)
        pt.add_column("name", key="name", width=36)
        pt.add_column("type", key="type", width=10)
        pt.add_column("access", key="access", width=6)
        pt.add_column("value", key="value", width=24)
        lt = self.query_one("#log-table", DataTable)
        lt.add_column("name", key="name", width=40)
        lt.add_column("type", key="type", width=12)
        self.app.set_console_sink(self._console_text)  # type: ignore[attr-defined]
        self.action_reload()

    def on_unmount(self) -> None:
        self.app.set_console_sink(None)  # type: ignore[attr-defined]

    def _status(self, text: str) -> None:
        self.query_one("#cf-status", Static).update(text)

    # -- loading -------------------------------------------------------------------------
    def action_reload(self) -> None:
        app: Any = self.app
        ok = app.request_info("params", self._got_params)
        if ok:
            app.request_info("log_toc", self._got_log_toc)
            app.request_info("console", self._got_console)
            self._status(f"asking the Crazyflie on {app.flight_uri} ...")
        else:
            self._status("Not connected: connect on the first screen (the flight process "
                         "holds the link).")

    def _got_params(self, reply: dict[str, Any]) -> None:
        if not reply.get("ok"):
            self._status(f"parameters: {reply.get('error')}")
            return
        self.params = list(reply["data"])
        groups = sorted({r["name"].split(".", 1)[0] for r in self.params})
        ol = self.query_one("#param-groups", OptionList)
        ol.clear_options()
        ol.add_options([Option(ALL_GROUPS, id=ALL_GROUPS),
                        *(Option(g, id=g) for g in groups)])
        self._status(f"{len(self.params)} parameters in {len(groups)} groups; "
                     "Enter on a row sets it (confirmed).")
        self._fill_params()

    def _got_log_toc(self, reply: dict[str, Any]) -> None:
        if not reply.get("ok"):
            return
        self.log_toc = list(reply["data"])
        lt = self.query_one("#log-table", DataTable)
        lt.clear()
        for r in self.log_toc:
            lt.add_row(r["name"], r["type"], key=r["name"])

    def _got_console(self, reply: dict[str, Any]) -> None:
        if reply.get("ok"):
            self._console_text(reply["data"].get("text", ""))

    def _console_text(self, text: str) -> None:
        if text:
            self.query_one("#cf-console", Log).write(text)

    def _fill_params(self) -> None:
        query = self.query_one("#param-search", Input).value
        table = self.query_one("#param-table", DataTable)
        table.clear()
        for r in filter_params(self.params, self._group, query):
            table.add_row(r["name"], r["type"], r["access"], r["value"], key=r["name"])

    @on(OptionList.OptionHighlighted, "#param-groups")
    def _group_picked(self, event: OptionList.OptionHighlighted) -> None:
        self._group = str(event.option.id)
        self._fill_params()

    @on(Input.Changed, "#param-search")
    def _search(self) -> None:
        self._fill_params()

    # -- setting -------------------------------------------------------------------------
    @on(DataTable.RowSelected, "#param-table")
    def _row_selected(self, event: DataTable.RowSelected) -> None:
        self._edit(str(event.row_key.value))

    def action_set_param(self) -> None:
        table = self.query_one("#param-table", DataTable)
        if table.row_count:
            key = table.coordinate_to_cell_key(table.cursor_coordinate).row_key
            self._edit(str(key.value))

    def _edit(self, name: str) -> None:
        row = next((r for r in self.params if r["name"] == name), None)
        if row is None:
            return
        if row["access"] == "RO":
            self.notify(f"{name} is read-only.", severity="warning")
            return

        def got_value(value: str | None) -> None:
            if value is None or value == row["value"]:
                return

            def confirmed(yes: bool | None) -> None:
                if yes:
                    self._set(name, value)

            self.app.push_screen(ConfirmModal(
                f"Set {name} = {value}?",
                f"now {row['value']}; the Crazyflie applies it at once, in flight too.",
                yes="Set it", no="Cancel"), confirmed)

        self.app.push_screen(ParamSetModal(name, row["value"], row["type"]), got_value)

    def _set(self, name: str, value: str) -> None:
        def done(reply: dict[str, Any]) -> None:
            if reply.get("ok"):
                echoed = reply["data"]["value"]
                for r in self.params:
                    if r["name"] == name:
                        r["value"] = echoed
                self._fill_params()
                self._status(f"{name} = {echoed} (echoed by the Crazyflie)")
            else:
                self._status(f"{name}: {reply.get('error')}")
                self.notify(f"{name}: {reply.get('error')}", severity="error")

        if self.app.request_info("param_set", done, name, value):  # type: ignore[attr-defined]
            self._status(f"setting {name} = {value} ...")
