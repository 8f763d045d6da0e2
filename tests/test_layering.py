"""The layering rules (docs/architecture.md): the contracts in pyproject.toml's
``[tool.importlinter]`` (Textual only in the TUI, pure controllers, a simulator that knows
nothing of the app, a flight that does not import the simulator), and at run time that a
radio flight loads neither the simulator nor numba nor Textual."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from importlinter.cli import lint_imports

ROOT = Path(__file__).resolve().parent.parent

RADIO_FLIGHT = """
import sys
from groundstation.flight.session import FlightOptions, FlightSession
from groundstation.mission import loader

mission = loader.load(sys.argv[1])
opts = FlightOptions(uri="radio://0/80/2M/E7E7E7E7E7", connect_attempts=1,
                     connect_timeout_s=1.0, record=False)
result = FlightSession(mission, opts).run()  # no Crazyradio here: it fails to connect
loaded = sorted(name for name in sys.modules
                if name.split(".")[0] in ("numba", "textual")
                or name == "groundstation.sim" or name.startswith("groundstation.sim."))
print("exit", result.exit_code)
print("loaded", ",".join(loaded))
"""


def test_the_import_contracts_are_kept():
    assert lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True) == 0


def test_a_radio_flight_loads_neither_the_simulator_nor_numba_nor_textual():
    proc = subprocess.run(
        [sys.executable, "-c", RADIO_FLIGHT, str(ROOT / "missions" / "hover.yaml")],
        capture_output=True, text=True, timeout=60, cwd=ROOT,
    )
    lines = dict(line.split(" ", 1) for line in proc.stdout.splitlines()
                 if line.startswith(("exit ", "loaded ")))
    assert lines.get("exit") == "1", proc.stdout + proc.stderr
    assert lines.get("loaded") == "", lines
