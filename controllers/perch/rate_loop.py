"""The host's view of the firmware's roll-rate PID, for the rate-mode perch stages.

In rate mode the firmware's rate PID turns the rate error into the mixer's roll/pitch output
u = kp·e + ki·I. Free flight leaves something in the roll-rate integral I; on the wall, where
the bumper holds the roll, that leftover is a roll couple nobody asked for, and it takes the
pitch's motor headroom. The host keeps what is left of it and commands the rate that unwinds it
(docs/perch-physics.md, rate mode). The gains are the firmware's defaults (pid_attitude.c);
units are the rate PID's: deg/s in, the int16 mixer's units out.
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
RATE_ERROR_MAX_DPS = 200.0
"""Largest pitch-rate error sent (command less gyro), deg/s."""
FW_ROLL_RATE_KP = 250.0
"""The firmware's roll rate PID kp (PID_ROLL_RATE_KP)."""
FW_ROLL_RATE_KI = 500.0
"""The firmware's roll rate PID ki (PID_ROLL_RATE_KI)."""
FW_ROLL_RATE_ILIMIT = 33.3
"""The firmware's roll rate integral limit (PID_ROLL_RATE_INTEGRATION_LIMIT)."""


class PitchRateLoop:
    """The pitch-rate command that makes the firmware's pitch-rate PID track the perch's rate
    reference, add the couple the thrust cannot make, and never ask more than the mixer's
    headroom.

    The firmware's PID outputs u = kp·e + ki·I (e the rate error it sees, I its clamped
    integral). The perch wants u* = u_ff + kp·(q_ref − q) + ki·J: the PID's own tracking of
    q_ref (J the integral of q_ref − q) plus the couple fed forward, within ±u_max, the
    headroom that keeps the mixer from lowering the collective (a saturated mixer lowers all
    four motors, and a pitch-up stalls at the weight's peak lever). With Î the host's copy of
    I (synced from the logged integral, integrated with what is sent), sending
    e = (u* − ki·Î)/kp makes u = u*. The firmware reacts at 500 Hz to the rate's change since
    the host's sample: the tracking is the firmware's, whether the tip is stuck, sliding or
    off the wall."""

    __slots__ = ("i_hat", "j_int", "output")

    def __init__(self) -> None:
        self.i_hat = 0.0
        """Host copy of the firmware's pitch-rate integral, deg."""
        self.j_int = 0.0
        """The integral of the tracking error q_ref − q, deg."""
        self.output = 0.0
        """The PID output u* asked last, firmware units (> 0 nose toward the wall)."""

    def reset(self) -> None:
        self.i_hat = self.j_int = self.output = 0.0

    def sync(self, loop: RateLoopState | None) -> None:
        """Start where the firmware's integral is (the logged ``pitch_i_out``), else at 0,
        with no tracking integral of its own yet: a couple wound in free flight and assumed
        zero is one nobody asked for."""
        self.i_hat = 0.0
        if loop is not None and _isfinite(loop.pitch_i_out):
            lim = FW_PITCH_RATE_ILIMIT
            self.i_hat = min(lim, max(-lim, loop.pitch_i_out / FW_PITCH_RATE_KI))
        self.j_int = 0.0

    def error_dps(self, q_ref_dps: float, q_dps: float, couple: float, couple_max: float,
                  dt_s: float, share: float = 1.0) -> float:
        """The rate error e (deg/s) to send (q_cmd = q + e) for the reference ``q_ref_dps``
        at the measured ``q_dps``, adding ``couple`` (firmware units) and keeping the output
        within ±``couple_max``; ``share`` scales the PID's own tracking (1: the firmware's
        gains)."""
        kp, ki, lim = FW_PITCH_RATE_KP, FW_PITCH_RATE_KI, FW_PITCH_RATE_ILIMIT
        track = share * (q_ref_dps - q_dps)
        u = couple + kp * track + ki * self.j_int
        saturated = u > couple_max or u < -couple_max
        u = couple_max if u > couple_max else (-couple_max if u < -couple_max else u)
        self.output = u
        e = (u - ki * self.i_hat) / kp
        e_max = RATE_ERROR_MAX_DPS
        e = e_max if e > e_max else (-e_max if e < -e_max else e)
        if not saturated or (track > 0.0) != (u > 0.0):  # no wind-up into the limit
            j = self.j_int + track * dt_s
            self.j_int = lim if j > lim else (-lim if j < -lim else j)
        i = self.i_hat + e * dt_s
        self.i_hat = lim if i > lim else (-lim if i < -lim else i)
        return e


class HostRateLoop:
    """What is left of the firmware's roll-rate integral from before the rate-mode stages."""

    __slots__ = ("i_roll_hat",)

    def __init__(self) -> None:
        self.i_roll_hat = 0.0
        """What is left of the firmware's roll-rate integral from before the rate-mode
        stages (:meth:`roll_unwind`), deg."""

    def reset(self) -> None:
        self.i_roll_hat = 0.0

    def sync(self, loop: RateLoopState | None) -> None:
        """Start the copy where the firmware's integrator is (the logged loop state,
        ``VehicleState.rate_loop``), else at zero."""
        self.i_roll_hat = 0.0
        if loop is None:
            return
        lim = FW_ROLL_RATE_ILIMIT
        if _isfinite(loop.roll_i_out):
            self.i_roll_hat = min(lim, max(-lim, loop.roll_i_out / FW_ROLL_RATE_KI))

    def roll_unwind(self, dt_s: float) -> float:
        """The roll-rate command (deg/s) that takes out what free flight left in the
        firmware's roll-rate integral, and nothing else.

        With the integral I = D + J, J the integral of this stage's own rate error, the
        command δ = −(ki/kp)·D cancels ki·D in the output (kp·δ + ki·D = 0) and D decays with
        kp/ki (0.5 s), while J keeps the roll-rate loop's hold of the roll the vehicle touched
        with. D starts at the logged integral (:meth:`sync`; 0 if none was logged: then the
        command is 0)."""
        if not _isfinite(dt_s) or dt_s < 0.0:
            return 0.0
        cmd = -FW_ROLL_RATE_KI / FW_ROLL_RATE_KP * self.i_roll_hat
        self.i_roll_hat += cmd * dt_s
        return cmd
