"""The Crazyflie's roll/pitch stabilisation mode: angle (the firmware's default) or rate.

The perch's rate-mode stages command body rates (:attr:`controllers.stages.Stage.rate_mode`);
the firmware reads roll and pitch as angles or rates depending on
``flightmode.stabModeRoll/Pitch`` (1 angle, 0 rate). A switch writes both and waits for the
Crazyflie's echo, blocking the tick for the round trip (a few ms on the radio; recorded in the
tick's timing), so that no angle is ever read as a rate or back. Back in angle mode the
envelope's rate limit restarts from the measured attitude (docs/architecture.md, the tick
pipeline).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from groundstation.flight.link import Link
from groundstation.flight.safety import SafetyEnvelope, Setpoint
from groundstation.flight.state import Measured
from groundstation.flight.telemetry_out import FlightRecording

MODE_SWITCH_TIMEOUT_S = 0.2
"""Longest wait, in real time, for the Crazyflie to confirm a stabilisation-mode switch."""
LOCKSTEP_ECHO_TIMEOUT_S = 10.0
"""The same wait in lockstep, where it is a barrier: no simulated time passes while the tick
waits, so the echo is always there in simulated time, only cflib's threads may take a while
to deliver it on a loaded machine. A wall-clock limit as short as the real-time one would
make a seeded flight depend on the machine's load (the switch counted as failed while the fake
had applied it); only a blocked callback reaches this one."""
STAB_MODE_PARAMS = ("flightmode.stabModeRoll", "flightmode.stabModePitch")
RATE_VALUE, ANGLE_VALUE = "0", "1"
"""The params' values for rate and angle mode."""


def echo_timeout_s(lockstep: bool) -> float:
    """How long a switch waits for the Crazyflie's echo (s, real time): the same wait for
    every param switch of the flight (this one and the tumble check's)."""
    return LOCKSTEP_ECHO_TIMEOUT_S if lockstep else MODE_SWITCH_TIMEOUT_S


class StabilisationMode:
    """What the firmware's stabilisation is in (:attr:`rate`), and the switch."""

    def __init__(self, link: Link, envelope: SafetyEnvelope, recording: FlightRecording,
                 log_line: Callable[[str, str], None], phase: Callable[[], str],
                 lockstep: Callable[[], bool]) -> None:
        self._link = link
        self._envelope = envelope
        self._recording = recording
        self._log_line = log_line
        self._phase = phase
        self._lockstep = lockstep
        self.rate = False
        """False: angle mode; True: rate mode (as last confirmed)."""

    def phase_of(self) -> str:
        """The flight's phase now (what a switch's event records)."""
        return self._phase()

    def lockstep_of(self) -> bool:
        """Whether the flight is in lockstep (a switch's echo wait is then a barrier)."""
        return self._lockstep()

    def switch(self, on: bool, m: Measured | None = None) -> bool:
        """Switch to rate (``on``) or angle mode; True once the Crazyflie has echoed both
        params, False (and logged) if it did not within ``MODE_SWITCH_TIMEOUT_S`` (in
        lockstep ``LOCKSTEP_ECHO_TIMEOUT_S``)."""
        value = RATE_VALUE if on else ANGLE_VALUE
        ok = self._link.set_params_sync({n: value for n in STAB_MODE_PARAMS},
                                        echo_timeout_s(self._lockstep()))
        if not ok:
            self._log_line("error",
                           f"the Crazyflie did not confirm {'rate' if on else 'angle'} mode")
            return False
        self.rate = on
        env = self._envelope
        if not on and m is not None and m.finite:  # the rate limit starts from the attitude
            roll, pitch = (math.degrees(a) for a in m.rpy_rad[:2])
            env.reset_to(Setpoint(roll, pitch, 0.0, env.last.thrust))
        self._recording.event({"event": "stabilisation",
                               "detail": "rate mode" if on else "angle mode",
                               "phase": self._phase()})
        return True
