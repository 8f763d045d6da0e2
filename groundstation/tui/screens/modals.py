"""Confirmations: arm/start, quit while flying, setting a parameter.

Each is a ``ModalScreen`` with its own y/n/escape keys (docs/tui.md, the keys). A modal on top
cuts the App's ordinary bindings out of the chain, but not the priority e-stop, which is why
the e-stop is one.
"""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, Static

from groundstation.tui.keys import CONFIRM_BINDINGS
from groundstation.tui.screens import apply_cursor_blink


class ConfirmModal(ModalScreen[bool]):
    """A yes/no question; dismisses with True on yes."""

    BINDINGS = CONFIRM_BINDINGS

    def __init__(self, title: str, body: str, yes: str = "Yes", no: str = "No") -> None:
        super().__init__(classes="confirm")
        self._title, self._body, self._yes, self._no = title, body, yes, no

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog"):
            yield Label(self._title, id="dialog-title")
            yield Static(self._body, id="dialog-body")
            with Horizontal(id="dialog-buttons"):
                yield Button(f"{self._yes} (y)", variant="warning", id="yes")
                yield Button(f"{self._no} (n)", variant="primary", id="no")

    def on_mount(self) -> None:
        self.query_one("#no", Button).focus()  # the safe answer is the default

    def on_button_pressed(self, event: Button.Pressed) -> None:
        self.dismiss(event.button.id == "yes")

    def action_confirm(self) -> None:
        self.dismiss(True)

    def action_cancel(self) -> None:
        self.dismiss(False)


class ParamSetModal(ModalScreen[str | None]):
    """A new value for one parameter, confirmed; dismisses with the value or None."""

    BINDINGS = [b for b in CONFIRM_BINDINGS if b.id == "confirm-no"]

    def __init__(self, name: str, current: str, ptype: str) -> None:
        super().__init__(classes="confirm")
        self._name, self._current, self._type = name, current, ptype

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog"):
            yield Label(f"Set {self._name}", id="dialog-title")
            yield Static(f"type {self._type}, now {self._current}. Enter sets it on the "
                         "Crazyflie; Escape cancels.", id="dialog-body")
            yield Input(self._current, id="param-value")
            with Horizontal(id="dialog-buttons"):
                yield Button("Set", variant="warning", id="yes")
                yield Button("Cancel (esc)", variant="primary", id="no")

    def on_mount(self) -> None:
        apply_cursor_blink(self)
        self.query_one(Input).focus()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self.dismiss(event.value.strip() or None)

    def on_button_pressed(self, event: Button.Pressed) -> None:
        self.dismiss(self.query_one(Input).value.strip() if event.button.id == "yes" else None)

    def action_cancel(self) -> None:
        self.dismiss(None)
