"""Command a flight yourself: start it, watch its published state, hold, resume, e-stop.

    uv run python examples/command_a_flight.py [--uri URI]

This is what a UI does (the TUI uses the same calls): the flight runs in a process of its
own; the script reads its state from shared memory at its own pace and sends commands
through a pipe. The e-stop is an inter-process event that the flight's e-stop thread sleeps
on, so it works whatever the control loop is doing.
"""

from __future__ import annotations

import argparse
import sys
import time

from groundstation.flight import FlightProcess


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--uri", default=None)
    ap.add_argument("--mission", default="missions/hover.yaml")
    args = ap.parse_args()

    options = {"uri": args.uri, "speed": 1, "auto_start": False, "ui_heartbeat": True}
    with FlightProcess(args.mission, options) as flight:
        held = resumed = False
        held_since = 0.0
        t_end = time.monotonic() + 120
        while time.monotonic() < t_end:
            flight.command("heartbeat")  # without these the UI-loss failsafe lands it
            _, st = flight.status()
            if st is not None:
                print(f"\r{st.state:<9} {st.step_name:<12} t={st.t_s:5.1f} s "
                      f"z={st.pos_m[2]:5.2f} m  {st.message[:40]:<40}", end="", flush=True)
                if st.state == "ready":
                    flight.command("start")
                elif st.state == "flying" and st.step_name.endswith("hover") and not held:
                    flight.command("hold")  # the mission clock stops; the drone holds
                    held, held_since = True, time.monotonic()
                elif st.state == "held" and not resumed and time.monotonic() > held_since + 2:
                    flight.command("resume")  # never block this loop: heartbeats must flow
                    resumed = True
            result = flight.poll_result(0.1)
            if result is not None:
                print(f"\n{result.reason}; log {result.log_path}")
                return result.exit_code
        flight.estop("example timed out", "script")
        return 1


if __name__ == "__main__":
    sys.exit(main())
