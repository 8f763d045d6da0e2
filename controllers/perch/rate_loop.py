"""The host's copy of the firmware's roll and pitch rate PIDs, for the rate-mode perch stages.

In rate mode the host commands body rates, and the firmware's rate PID turns the rate error
into the mixer's roll/pitch output u = kp·e + ki·I. Keeping a copy Î of its integrator lets the
host command the rate q_cmd = gyro + e that makes u a chosen couple (docs/perch-physics.md,
rate mode). The gains are the firmware's defaults (pid_attitude.c); units are the rate PID's:
deg/s in, the int16 mixer's units out.
"""

from __future__ import annotations

import math

from controllers.types import RateLoopState

_isfinite = math.isfinite

FW_PITCH_RATE_KP = 250.0
"""The firmware's pitch rate PID kp (PID_PITCH_RATE_KP)."""
FW_PITCH_RATE_KI = 500.0
"""The firmware's pitch rate PID ki (PID_PITCH_RATE_KI)."""
FW_PITCH_RATE_ILIMIT = 33.3
"""The firmware's pitch rate integral limit (PID_PITCH_RATE_INTEGRATION_LIMIT)."""
FW_ROLL_RATE_KP = 250.0
"""The firmware's roll rate PID kp (PID_ROLL_RATE_KP)."""
FW_ROLL_RATE_KI = 500.0
"""The firmware's roll rate PID ki (PID_ROLL_RATE_KI)."""
FW_ROLL_RATE_ILIMIT = 33.3
"""The firmware's roll rate integral limit (PID_ROLL_RATE_INTEGRATION_LIMIT)."""

RATE_TORQUE_MAX = 20000.0
"""Largest pitch-rate PID output targeted, firmware torque units (of the int16 range)."""
RATE_TORQUE_MARGIN = 1000.0
"""Margin kept below the mixer's headroom 2·(65535 − thrust), torque units, so that the couple
never makes the mixer lower the collective."""
RATE_ERROR_MAX_DPS = 200.0
"""Largest commanded pitch-rate error (rate − gyro), deg/s."""


def couple_limit(thrust: int) -> float:
    """The largest rate-loop output (firmware units) that the mixer's headroom above this
    collective allows without lowering it (±u/2 per motor), within :data:`RATE_TORQUE_MAX`."""
    u = 2.0 * (65535 - thrust) - RATE_TORQUE_MARGIN
    return u if u < RATE_TORQUE_MAX else RATE_TORQUE_MAX  # min(max, u)


class HostRateLoop:
    """Î of the firmware's pitch-rate integrator and what is left of its roll-rate one."""

    __slots__ = ("i_hat", "i_roll_hat")

    def __init__(self) -> None:
        self.i_hat = 0.0
        """Host copy of the firmware's pitch-rate integrator, deg."""
        self.i_roll_hat = 0.0
        """What is left of the firmware's roll-rate integral from before the rate-mode
        stages (:meth:`roll_unwind`), deg."""

    def reset(self) -> None:
        self.i_hat = 0.0
        self.i_roll_hat = 0.0

    def sync(self, loop: RateLoopState | None) -> None:
        """Start the copies where the firmware's integrators are (the logged loop state,
        ``VehicleState.rate_loop``), else at zero: an integrator wound in free flight and
        assumed 0 is a couple nobody asked for."""
        self.i_hat = self.i_roll_hat = 0.0
        if loop is None:
            return
        lim_p, lim_r = FW_PITCH_RATE_ILIMIT, FW_ROLL_RATE_ILIMIT
        if _isfinite(loop.pitch_i_out):
            self.i_hat = min(lim_p, max(-lim_p, loop.pitch_i_out / FW_PITCH_RATE_KI))
        if _isfinite(loop.roll_i_out):
            self.i_roll_hat = min(lim_r, max(-lim_r, loop.roll_i_out / FW_ROLL_RATE_KI))

    def torque_error(self, u: float, dt_s: float) -> float:
        """The rate error e (deg/s) that makes the firmware's pitch-rate PID output ``u``:
        u = kp·e + ki·I with I its integrator, of which :attr:`i_hat` is the host's copy
        (I += e·dt, clamped to ±ilimit like the firmware's)."""
        e = (u - FW_PITCH_RATE_KI * self.i_hat) / FW_PITCH_RATE_KP
        e_max = RATE_ERROR_MAX_DPS
        e = e_max if e > e_max else (-e_max if e < -e_max else e)
        lim = FW_PITCH_RATE_ILIMIT
        i = self.i_hat + e * dt_s
        i = i if i > -lim else -lim
        self.i_hat = i if i < lim else lim  # min(lim, max(−lim, i))
        return e

    def roll_unwind(self, dt_s: float) -> float:
        """The roll-rate command (deg/s) that takes out what free flight left in the
        firmware's roll-rate integral, and nothing else.

        With the integral I = D + J, J the integral of this stage's own rate error, the
        command δ = −(ki/kp)·D cancels ki·D in the output (kp·δ + ki·D = 0) and D decays with
        kp/ki (0.5 s), while J keeps the roll-rate loop's hold of the roll the vehicle touched
        with. That leftover is a roll couple on the wall that takes the pitch-up's motor
        headroom. D starts at the logged integral (:meth:`sync`; 0 if none was logged: then
        the command is 0)."""
        if not _isfinite(dt_s) or dt_s < 0.0:
            return 0.0
        cmd = -FW_ROLL_RATE_KI / FW_ROLL_RATE_KP * self.i_roll_hat
        self.i_roll_hat += cmd * dt_s
        return cmd
