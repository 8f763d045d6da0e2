"""The console's keys, as data: every binding has an id, so an operator can remap it
(``--keys FILE`` or ``$GROUNDSTATION_KEYS``) through Textual's public ``App.set_keymap``.

The emergency stop is special (docs/tui.md, the emergency stop from a key press): it is an
App-level ``priority`` binding, the only kind that fires in every state (an input focused, a
modal or the command palette open, another screen pushed), and only on a *non-printable* key,
because inputs swallow printable ones. A keymap that would give it a printable key is refused.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml
from textual.binding import Binding

ESTOP_KEYS = "f12,ctrl+e"

APP_BINDINGS: list[Binding] = [
    Binding(ESTOP_KEYS, "estop", "E-STOP", priority=True, id="estop",
            tooltip="Emergency stop: the motors stop at once, from any screen"),
    Binding("q", "request_quit", "Quit", id="quit"),
    Binding("ctrl+q", "request_quit", "Quit", show=False, priority=True, id="quit-any"),
    Binding("f2", "show_flight", "Flight", id="flight-screen"),
    Binding("f3", "show_crazyflie", "Crazyflie", id="crazyflie-screen"),
    Binding("f4", "show_review", "Review", id="review-screen"),
]

FLIGHT_BINDINGS: list[Binding] = [
    Binding("s", "start", "Arm+start", id="start"),
    Binding("h", "hold", "Hold", id="hold"),
    Binding("r", "resume", "Resume", id="resume"),
    Binding("a", "abort", "Abort→land", id="abort"),
    Binding("n", "new_flight", "New flight", id="new-flight"),
    Binding("b", "app.recover", "Recover", id="recover",
            tooltip="After a flight: crash recovery or a reboot, reconnect, a fresh preflight"),
]

CONNECT_BINDINGS: list[Binding] = [
    Binding("ctrl+s", "scan", "Scan", id="scan", priority=True),
    Binding("ctrl+g", "connect", "Connect", id="connect", priority=True),
]

CRAZYFLIE_BINDINGS: list[Binding] = [
    Binding("escape", "app.pop_screen", "Back", id="back"),
    Binding("ctrl+r", "reload", "Reload", id="reload", priority=True),
]

REVIEW_BINDINGS: list[Binding] = [
    Binding("escape", "app.pop_screen", "Back", id="back"),
    Binding("ctrl+r", "reload", "Reload", id="reload", priority=True),
]

CONFIRM_BINDINGS: list[Binding] = [
    Binding("y", "confirm", "Yes", id="confirm-yes"),
    Binding("n,escape", "cancel", "No", id="confirm-no"),
]

ALL_IDS = {b.id for b in (*APP_BINDINGS, *FLIGHT_BINDINGS, *CONNECT_BINDINGS,
                          *CRAZYFLIE_BINDINGS, *REVIEW_BINDINGS, *CONFIRM_BINDINGS)}


class KeymapError(ValueError):
    """A keymap that names an unknown binding or makes the e-stop unreliable."""


def _printable(key: str) -> bool:
    """Textual names keys: single characters and names of printable ones ('space', 'comma'...)
    reach an Input as text; f-keys and ctrl/alt chords do not."""
    key = key.strip()
    if len(key) == 1:
        return True
    if "+" in key:
        mods = key.split("+")[:-1]
        return not any(m in ("ctrl", "alt", "meta", "super") for m in mods)
    return not (key.startswith("f") and key[1:].isdigit()) and key not in (
        "escape", "tab", "enter", "up", "down", "left", "right", "home", "end", "pageup",
        "pagedown", "insert", "delete", "backspace")


def validate_keymap(keymap: dict[str, str]) -> dict[str, str]:
    """``{binding id: "key,key"}`` checked: known ids, an e-stop on non-printable keys only."""
    out: dict[str, str] = {}
    for bid, keys in keymap.items():
        if bid not in ALL_IDS:
            known = ", ".join(sorted(ALL_IDS))
            raise KeymapError(f"unknown key binding id {bid!r} (known: {known})")
        keys = str(keys).replace(" ", "")
        if not keys:
            raise KeymapError(f"{bid}: no key given")
        if bid == "estop":
            bad = [k for k in keys.split(",") if _printable(k)]
            if bad:
                raise KeymapError(f"estop: {', '.join(bad)} would be swallowed by text inputs; "
                                  "use an f-key or a ctrl+ chord")
        out[bid] = keys
    return out


def load_keymap(path: str | Path | None = None, env: str | None = None) -> dict[str, str]:
    """A YAML file of ``id: keys`` and/or ``$GROUNDSTATION_KEYS`` (``id=keys;id=keys``)."""
    keymap: dict[str, str] = {}
    if path is not None:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
        if not isinstance(data, dict):
            raise KeymapError(f"{path}: expected a mapping of binding id to keys")
        keymap.update({str(k): str(v) for k, v in data.items()})
    text = os.environ.get("GROUNDSTATION_KEYS", "") if env is None else env
    for item in filter(None, (s.strip() for s in text.split(";"))):
        bid, sep, keys = item.partition("=")
        if not sep:
            raise KeymapError(f"GROUNDSTATION_KEYS: expected id=keys, got {item!r}")
        keymap[bid.strip()] = keys.strip()
    return validate_keymap(keymap)
