"""The Bitcraze PC client (cfclient, unmodified, Qt offscreen) against `groundstation sim`.

One run, shared by the tests: a `groundstation sim` process serves the fake over udp://; a
second process (this file run as a script, ``drive``) starts cfclient's main window as
``cfclient.gui`` does, connects it to the fake as the Connect button does, shows every tab
and the About box, presses the console tab's buttons and the tuning tab's "Store" and "Clear
stored", clicks the flight tab's "Take off" and then "Land", and prints what it saw as one
JSON line. The client's config and TOC cache go to a temporary HOME, removed afterwards.
Skipped only where Qt cannot start (no PyQt6, no platform plugin, a missing system library).
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

IMPORTED_AT = time.perf_counter()
CONNECT_TIMEOUT_S = 10.0
FLY_TIMEOUT_S = 6.0
RUN_TIMEOUT_S = 60.0
OWN_LOGGERS = ("cflib", "cfclient")
OFFLINE = ("cfclient.ui.dialogs.bootloader: Failed to make web request",
           "cfclient.ui.dialogs.bootloader: Failed to parse firmware-releases")
"""What the offline bootloader dialog logs; every other warning of cflib or cfclient fails."""
QT_FAILURES = ("no Qt platform plugin could be initialized", "Could not find the Qt platform",
               "No module named 'PyQt6'", "ImportError: lib")
"""How a process that cannot start Qt dies: no platform plugin, no PyQt6, a missing system
library (libEGL, libGL, libxkbcommon…). Only these skip the tests."""


# -- the driver (runs in its own process) -----------------------------------------------
def drive(uri: str) -> dict[str, Any]:
    """Run cfclient against ``uri``; return what happened (JSON-able)."""
    report: dict[str, Any] = {"exceptions": [], "log": [], "tabs": [], "events": {}}

    def excepthook(kind, value, tb) -> None:
        report["exceptions"].append("".join(traceback.format_exception(kind, value, tb)))

    def thread_excepthook(args) -> None:
        excepthook(args.exc_type, args.exc_value, args.exc_traceback)

    class Collect(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            report["log"].append(f"{record.levelname} {record.name}: {record.getMessage()}")

    sys.excepthook = excepthook
    threading.excepthook = thread_excepthook
    logging.getLogger().addHandler(Collect(logging.WARNING))

    from urllib.error import URLError

    import cfclient
    import cfclient.ui.dialogs.bootloader as bootloader
    from cfclient.ui.main import MainUI, UIState
    from PyQt6.QtWidgets import QApplication

    def offline(*args, **kwargs):
        raise URLError("the test does not reach GitHub")

    # the bootloader dialog fetches the list of firmware releases from GitHub at start-up
    bootloader.urlopen = offline

    t0 = time.perf_counter()
    report["events"]["imports"] = round(t0 - IMPORTED_AT, 3)
    app = QApplication([sys.argv[0]])
    mark = lambda name: report["events"].setdefault(name, round(time.perf_counter() - t0, 3))  # noqa: E731

    def wait(cond, timeout_s: float) -> bool:
        end = time.perf_counter() + timeout_s
        while time.perf_counter() < end:
            app.processEvents()
            if cond():
                return True
            time.sleep(0.01)
        return False

    ui = MainUI()
    ui.show()
    mark("window")
    report["config_path"] = cfclient.config_path
    # the start-up scan of the interfaces runs in a thread; then choose the fake's URI and
    # press Connect as a user does
    wait(lambda: ui.uiState == UIState.DISCONNECTED, 5.0)
    if sys.stdin.readline().strip() != "go":  # the fake is serving
        report["error"] = "no go from the test"
        return report
    mark("go")
    ui._connectivity_manager.set_interfaces([uri], 0)
    ui._connect()
    if not wait(lambda: ui.uiState == UIState.CONNECTED and ui.cf.param.is_updated,
                CONNECT_TIMEOUT_S):
        report["error"] = f"not connected after {CONNECT_TIMEOUT_S} s"
        return report
    mark("connected")
    report["toc_sizes"] = [sum(len(g) for g in toc.toc.values())
                           for toc in (ui.cf.log.toc, ui.cf.param.toc)]
    report["decks"] = {k: int(v) for k, v in ui.cf.param.values["deck"].items()}
    for name, tab in ui.loaded_tab_toolboxes.items():
        ui._tab_toolbox_show_as_tab(tab)
        ui.tab_widget.setCurrentWidget(tab)
        wait(lambda: False, 0.05)
        report["tabs"].append(name)
    ui._about_dialog.show()
    wait(lambda: False, 0.2)
    ui._about_dialog.hide()
    # the console tab's buttons, then the tuning tab's "Store" and "Clear stored" (the
    # persistent params), each answered on the console or by the param service
    console = ui.loaded_tab_toolboxes["Console"]
    for button in ("_dumpSystemLoadButton", "_dumpAssertInformation", "_propellerTestButton",
                   "_batteryTestButton", "_storageStatsButton"):
        getattr(console, button).click()
    tuning = ui.loaded_tab_toolboxes["Tuning"]
    tuning.store_button.click()
    tuning.clear_stored_button.click()
    # every answer, not only the battery test's: the storage stats come after it, and a
    # loaded machine delays them past the battery test's line
    wait(lambda: all(a in console.console.toPlainText()
                     for a in ("battery test", "persistent params stored")), 5.0)
    report["console"] = console.console.toPlainText()

    flight = ui.loaded_tab_toolboxes["Flight Control"]
    ui.tab_widget.setCurrentWidget(flight)
    pose = cfclient.ui.pluginhelper.pose_logger
    if not wait(lambda: flight.commanderTakeOffButton.isEnabled(), 3.0):
        report["error"] = "Take off stays disabled: " + flight.commanderBox.toolTip()
        return report
    report["z_before_m"] = pose.position[2]
    flight.commanderTakeOffButton.click()
    mark("take_off")
    flying = lambda: bool(flight._supervisor_info_bitfield & 0x10)  # noqa: E731
    # takeoff(z + 0.5 m, 1 s) on the high-level commander
    z_up = report["z_before_m"] + 0.4
    report["flying"] = wait(lambda: flying() and pose.position[2] > z_up, FLY_TIMEOUT_S)
    mark("flying")
    report["z_flying_m"] = pose.position[2]
    report["supervisor_text"] = flight._supervisor_state.text()
    flight.commanderLandButton.click()
    report["landed"] = wait(lambda: pose.position[2] < 0.1, FLY_TIMEOUT_S)
    mark("landed")
    ui.close()
    app.processEvents()
    return report


def _main() -> None:
    t0 = time.perf_counter()
    report = drive(sys.argv[1])
    report["events"]["total"] = round(time.perf_counter() - t0, 3)
    print("CFCLIENT-REPORT " + json.dumps(report), flush=True)
    os._exit(0)  # cflib's and cfclient's threads are not daemons in every version


# -- the tests ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Iterator[dict[str, Any]]:
    from tests.conftest import free_udp_port  # not at the top: the driver process skips it

    home = tmp_path_factory.mktemp("cfclient-home")
    port = free_udp_port()
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", "HOME": str(home),
           "XDG_CONFIG_HOME": str(home / ".config"), "XDG_CACHE_HOME": str(home / ".cache")}
    # both start at once (each takes seconds to load); the client connects on "go"
    sim = subprocess.Popen(
        [sys.executable, "-m", "groundstation", "sim", "--port", str(port), "--seed", "3"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    client = subprocess.Popen(
        [sys.executable, __file__, f"udp://127.0.0.1:{port}"], env=env, text=True,
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        cwd=Path(__file__).resolve().parents[2],
    )
    try:
        line = sim.stdout.readline() if sim.stdout else ""
        assert "udp://127.0.0.1" in line, (line, sim.stderr.read() if sim.stderr else "")
        try:
            stdout, stderr = client.communicate("go\n", timeout=RUN_TIMEOUT_S)
        except BrokenPipeError:  # it ended before reading "go"
            stdout, stderr = client.communicate(timeout=RUN_TIMEOUT_S)
    finally:
        client.kill()
        sim.terminate()
        sim.wait(timeout=10)
    out = [ln for ln in stdout.splitlines() if ln.startswith("CFCLIENT-REPORT ")]
    if not out:
        why = [ln for ln in stderr.splitlines() if any(s in ln for s in QT_FAILURES)]
        if why:
            pytest.skip(f"Qt cannot start here: {why[0].strip()}")
        raise AssertionError(f"the cfclient driver failed (exit {client.returncode}):\n"
                             f"{stderr[-3000:]}")
    report = json.loads(out[-1].removeprefix("CFCLIENT-REPORT "))
    report["home"] = str(home)
    print("cfclient run, s:", report["events"])  # shown with -s: where the time goes
    yield report
    shutil.rmtree(home, ignore_errors=True)  # the client's config, log configs, TOC cache


def test_cfclient_connects_and_its_tabs_raise_nothing(run):
    assert "error" not in run, run.get("error")
    assert run["exceptions"] == [], "\n".join(run["exceptions"])
    own = [line for line in run["log"] if line.split(" ", 2)[1].split(".")[0] in OWN_LOGGERS]
    assert [line for line in own if not line.split(" ", 1)[1].startswith(OFFLINE)] == []
    assert {"Flight Control", "Parameters", "Lighthouse Positioning", "LED Ring",
            "Loco Positioning", "Tuning"} <= set(run["tabs"])


def test_cfclient_console_buttons_get_the_fakes_answers(run):
    for answer in ("task dump", "No assert information", "propeller test is not simulated",
                   "battery test is not simulated", "persistent params stored"):
        assert answer in run["console"], run["console"]


def test_cfclient_sees_the_whole_deck_group_and_the_client_names(run):
    from groundstation.sim.decks import DECK_DRIVERS

    log_size, param_size = run["toc_sizes"]
    assert log_size > 96 and param_size > 57
    assert run["decks"] == {d.param: int(d.param in ("bcFlow2", "bcZRanger2", "bcMultiranger"))
                            for d in DECK_DRIVERS}


def test_cfclient_take_off_flies_the_fake(run):
    assert "error" not in run, run.get("error")
    assert run["flying"], run
    assert run["supervisor_text"] == "Flying"
    assert run["z_flying_m"] > run["z_before_m"] + 0.4
    assert run["landed"]


def test_cfclient_writes_only_in_its_temporary_home(run):
    assert run["config_path"].startswith(run["home"])
    assert (Path(run["config_path"]) / "config.json").is_file()


if __name__ == "__main__":
    _main()
