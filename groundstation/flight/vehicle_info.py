"""What an operator's console asks of the connected Crazyflie: its parameters (read and set),
its log TOC and its console text, answered from inside the flight process.

Only the flight process holds the cflib link (docs/architecture.md, processes and threads), so
the console cannot ask cflib itself. Questions arrive over the command pipe and are answered
on a thread of their own: a parameter write waits for the Crazyflie's echo (up to a second on
a lossy radio), and that wait must delay neither the heartbeats nor the other commands, let
alone the control loop.
Answers go back over the same pipe as ``("info", {...})`` messages; console text is pushed
only after a ``console`` subscription, so the headless runner, which never asks, never sees
any of this.

A request is ``(request_id, what, *args)``:

| what | args | answer ``data`` |
|---|---|---|
| ``params`` | | ``[{"name", "type", "access", "value"}, ...]`` (``access`` ``RW``/``RO``) |
| ``param_set`` | name, value | ``{"name", "value"}`` once the Crazyflie echoed it |
| ``log_toc`` | | ``[{"name", "type"}, ...]`` |
| ``console`` | | ``{"text": ...}``: everything so far, then pushed as it arrives |
| ``firmware`` | | the release and platform, one line (``FirmwareInfo.text``) |
"""

from __future__ import annotations

import logging
import math
import queue
import threading
from collections import deque
from collections.abc import Callable
from typing import Any

log = logging.getLogger("groundstation.flight.vehicle_info")

PARAM_SET_TIMEOUT_S = 2.0
CONSOLE_KEEP_CHARS = 20_000
CONSOLE_PUSH_PERIOD_S = 0.2
"""Console text is batched: a burst of characters becomes one message a fifth of a second."""


class VehicleInfo:
    """Answers the console's questions; see the module docstring. ``get_cf`` returns the
    connected ``cflib`` Crazyflie or None; ``reply`` sends one message to the UI."""

    def __init__(self, get_cf: Callable[[], Any], reply: Callable[[tuple[Any, ...]], None]):
        self._get_cf = get_cf
        self._reply = reply
        self._requests: queue.SimpleQueue[tuple[Any, ...] | None] = queue.SimpleQueue()
        self._attached: Any = None
        self._lock = threading.Lock()
        self._console: deque[str] = deque()
        self._console_len = 0
        self._pending = ""
        self._subscribed = False
        self._thread = threading.Thread(target=self._main, name="vehicle-info", daemon=True)
        self._thread.start()

    # -- any thread ------------------------------------------------------------------------
    def request(self, request_id: int, what: str, *args: Any) -> None:
        self._requests.put((request_id, what, *args))

    def stop(self) -> None:
        self._requests.put(None)

    # -- cflib's thread ----------------------------------------------------------------------
    def _on_console(self, text: str) -> None:
        with self._lock:
            self._console.append(text)
            self._console_len += len(text)
            while self._console_len > CONSOLE_KEEP_CHARS and len(self._console) > 1:
                self._console_len -= len(self._console.popleft())
            if self._subscribed:
                self._pending += text

    # -- the info thread ---------------------------------------------------------------------
    def _main(self) -> None:
        while True:
            self._attach()
            try:
                item = self._requests.get(timeout=CONSOLE_PUSH_PERIOD_S)
            except queue.Empty:
                item = ()
            if item is None:
                return
            self._push_console()
            if not item:
                continue
            request_id, what, *args = item
            try:
                data = self._answer(what, args)
                self._send({"id": request_id, "what": what, "ok": True, "data": data})
            except Exception as exc:  # the question failed, not the flight
                self._send({"id": request_id, "what": what, "ok": False, "error": str(exc)})

    def _send(self, payload: dict[str, Any]) -> None:
        try:
            self._reply(("info", payload))
        except Exception as exc:  # a closed or broken pipe (any of several types): the UI
            # that asked is gone, and the flight must not notice
            log.debug("info reply lost: %r", exc)

    def _attach(self) -> None:
        cf = self._get_cf()
        if cf is not None and cf is not self._attached:
            cf.console.receivedChar.add_callback(self._on_console)
            self._attached = cf

    def _push_console(self) -> None:
        with self._lock:
            text, self._pending = self._pending, ""
        if text:
            self._send({"id": 0, "what": "console", "ok": True, "data": {"text": text}})

    def _answer(self, what: str, args: list[Any]) -> Any:
        if what == "console":
            with self._lock:
                self._subscribed = True
                self._pending = ""
                return {"text": "".join(self._console)}
        cf = self._get_cf()
        if cf is None:
            raise RuntimeError("not connected to a Crazyflie")
        if what == "params":
            return params_of(cf)
        if what == "log_toc":
            return log_toc_of(cf)
        if what == "firmware":
            from groundstation.link.firmware import read_firmware

            return read_firmware(cf).text()
        if what == "param_set":
            name, value = str(args[0]), str(args[1])
            return {"name": name, "value": set_param(cf, name, value)}
        raise ValueError(f"unknown request {what!r}")


def params_of(cf: Any) -> list[dict[str, str]]:
    """Every parameter in the TOC with its type, access and current value (as cflib has it)."""
    rows: list[dict[str, str]] = []
    toc = cf.param.toc.toc
    values = cf.param.values
    for group in sorted(toc):
        for name in sorted(toc[group]):
            el = toc[group][name]
            value = values.get(group, {}).get(name, "")
            rows.append({"name": f"{group}.{name}", "type": str(el.ctype),
                         "access": "RO" if el.access == el.RO_ACCESS else "RW",
                         "value": str(value)})
    return rows


def log_toc_of(cf: Any) -> list[dict[str, str]]:
    """Every log variable in the TOC with its type."""
    toc = cf.log.toc.toc
    return [{"name": f"{group}.{name}", "type": str(toc[group][name].ctype)}
            for group in sorted(toc) for name in sorted(toc[group])]


def set_param(cf: Any, full_name: str, value: str, timeout_s: float = PARAM_SET_TIMEOUT_S) -> str:
    """Write one parameter and wait for the Crazyflie's echo; returns the echoed value."""
    group, sep, name = full_name.partition(".")
    toc = cf.param.toc.toc
    if not sep or group not in toc or name not in toc[group]:
        raise ValueError(f"no parameter {full_name!r} on this Crazyflie")
    el = toc[group][name]
    if el.access == el.RO_ACCESS:
        raise ValueError(f"{full_name} is read-only")
    try:
        wanted = float(value)
    except ValueError:
        raise ValueError(f"{full_name}: {value!r} is not a number") from None
    echoed: list[str] = []
    done = threading.Event()

    def on_update(_name: str, text: str) -> None:
        try:
            if math.isclose(float(text), wanted, rel_tol=1e-6, abs_tol=1e-9):  # float32
                echoed.append(text)
                done.set()
        except ValueError:
            pass

    cf.param.add_update_callback(group=group, name=name, cb=on_update)
    try:
        cf.param.set_value(full_name, value)
        if not done.wait(timeout_s):
            raise TimeoutError(f"{full_name}: no echo from the Crazyflie within {timeout_s:g} s")
    finally:
        try:
            cf.param.remove_update_callback(group=group, name=name, cb=on_update)
        except ValueError as exc:  # cflib: the callback was not (or no longer) registered
            log.debug("remove_update_callback: %r", exc)
    return echoed[0]
