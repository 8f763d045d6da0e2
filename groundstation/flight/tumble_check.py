"""The firmware's tumble check: masked for the wall phase, on everywhere else.

**Why.** The firmware's supervisor calls the vehicle tumbled, and stops the motors, when the
accelerometer's body-z specific force stays under 0.5 g for 1 s (the tilt rule) or under
−0.2 g for 0.1 s (upside down). In free flight the accelerometer reads the thrust over the
weight whatever the attitude, so the rule only sees a vehicle that something holds tilted: the
floor, or the wall. Perched and still, acc.z = cos φ · cos θ: 0.54 g at θ = 1 rad, 2.7° from
the rule's 60°, and about 22° of roll at that pitch crosses it as well. There the wall holds
the airframe at that tilt; it is not a tumble, and the rule would cut a perch that is fine.
The host's own tumble rule (:class:`~groundstation.flight.safety.FailsafeMonitor`: the
estimate's tilt beyond 70° for 0.3 s, policy cut) reads the attitude itself, in flight and on
the wall, and covers what the masked rules covered: upside down (acc.z < −0.2 g still) is a
tilt beyond 101.5°. The switch (``supervisor.tmblChckEn``, firmware 2024.10 and later) masks
the tilt and upside-down rules and, where the firmware has it, the optional crash-g check (off
by default); the e-stop, its watchdog and the setpoint watchdog are not affected.

**When.** The *wall phase* runs from the first tick whose reference stage is on the wall
(:attr:`controllers.stages.Stage.on_wall`: contact-pitch, contact-hold, wall-leave, wall-settle,
wall-climb) to the first tick whose stage is not. Its first tick writes 0 before its command
leaves, beside the stabilisation switch to rate mode, as that switch does
(:mod:`~groundstation.flight.stabilisation`: a param write confirmed by the Crazyflie's echo,
blocking the tick for the round trip). A disable that is not confirmed leaves the perch with
the firmware's check on (an event says so); the flight goes on. Without the param (older
firmware) nothing is switched: the perch relies on staying under 60° (the preflight warns).

**Restore, on every way out** (1, never a persistent store):

- leaving the wall (the release, a retry that flies free, the landing of a failsafe or an
  abort: each leaves through a stage that is not on the wall): on the first tick off the wall
  once the accelerometer has read ≥ ``RESTORE_ACC_Z_MIN_G`` for ``RESTORE_CLEAR_S``. The
  firmware's tilt timer runs while the check is masked, so a restore while it reads under
  0.5 g would cut the motors at once if that had lasted 1 s; level beside the wall (after
  wall-settle) it reads ≈ 1 g and the restore is immediate. A restore that is not confirmed is
  tried again every ``RESTORE_RETRY_S``, ``RESTORE_ATTEMPTS`` times in flight;
- the stop tail (the mission's end, an e-stop or a cut after the stop went out, a crash of
  the control loop) and the session's close (teardown, exceptions): :meth:`restore_now`;
- a dead link cannot be written to: the next connection's preflight reads the param and puts
  1 back if it finds 0 (:meth:`preflight`).

Each switch is a ``/mission/event`` ``tumble_check`` and a log line (:class:`TumbleSwitch`).
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from enum import StrEnum
from typing import Any

from groundstation.errors import EXIT_FAILED, FlightError
from groundstation.flight.link import Link
from groundstation.flight.stabilisation import StabilisationMode, echo_timeout_s
from groundstation.flight.state import Measured
from groundstation.flight.telemetry_out import FlightRecording
from groundstation.flight.telemetry_store import TelemetryStore
from groundstation.link.firmware import (
    TUMBLE_CHECK_OFF,
    TUMBLE_CHECK_ON,
    TUMBLE_SWITCH_PARAM,
    FirmwareInfo,
    read_tumble_check,
)

log = logging.getLogger("groundstation.flight")

EVENT = "tumble_check"
"""The ``/mission/event`` name of every switch."""
RESTORE_ACC_Z_MIN_G = 0.6
"""The accelerometer's body z (g) above which a restore cannot trip the firmware's tilt rule
(its 0.5 g, with a margin for vibration)."""
RESTORE_CLEAR_S = 0.05
"""… held this long: more than the firmware supervisor's period (25 Hz, 40 ms), so that it has
seen a sample over 0.5 g and restarted its tilt timer."""
RESTORE_RETRY_S = 1.0
"""Between two in-flight attempts of a restore that was not confirmed."""
RESTORE_ATTEMPTS = 3
"""In-flight attempts of a restore; then the stop tail's, the close's, the next preflight's."""
FRESH_STATE_MS = 50.0
"""A state sample older than this says the link may be down: no write is attempted (its wait
would block the tick for nothing), the switch waits for the link."""


class TumbleSwitch(StrEnum):
    """What a ``tumble_check`` event says happened (the start of its detail)."""

    OFF = "off for the wall phase"
    NOT_OFF = "stays on"
    NOT_SWITCHED = "not switched"
    RESTORED = "restored"
    RESTORE_FAILED = "restore failed"
    RESTORED_AT_PREFLIGHT = "restored at preflight"


class TumbleCheck:
    """The switch of the module docstring. The tick calls :meth:`update` on the wall
    phase's edges and while a restore is owed; the session calls :meth:`preflight`,
    :meth:`restore_now`."""

    def __init__(self, link: Link, recording: FlightRecording,
                 log_line: Callable[[str, str], None], stabilisation: StabilisationMode,
                 mission_t_s: Callable[[], float],
                 store: Callable[[], TelemetryStore | None]) -> None:
        """``stabilisation``: the flight's other param switch, whose phase and lockstep views
        this one shares; ``store``: the flight's telemetry store (None before the preflight),
        whose state age says whether the link is alive."""
        self._link = link
        self._recording = recording
        self._log_line = log_line
        self._phase = stabilisation.phase_of
        self._lockstep = stabilisation.lockstep_of
        self._mission_t_s = mission_t_s
        self._store = store
        self.available = False
        """The firmware has the switch (set by :meth:`preflight`)."""
        self.wall = False
        """In the wall phase, as the last tick's reference stage said."""
        self.owed = False
        """A 0 was written (confirmed or not): a restore is owed."""
        self.history: list[tuple[float, TumbleSwitch, str]] = []
        """(mission time s, what, detail) of every switch, in order."""
        self._clear_since_s: float | None = None
        self._attempts = 0
        self._next_try_s = -math.inf
        self._given_up = False
        self._noted_missing = False
        self._lock = threading.Lock()

    # -- the preflight ---------------------------------------------------------------------
    def preflight(self, info: FirmwareInfo | None) -> None:
        """Learn whether the firmware has the switch; if it reads 0 (left by a flight whose
        link died on the wall, or stored so by someone), put 1 back and say so. FlightError
        if that restore is not confirmed: the flight does not start with the check off."""
        self.available = bool(info is not None and info.tumble_switch)
        cf = self._link.cf
        if not self.available or cf is None:
            return
        if read_tumble_check(cf) != 0:
            return
        if not self._write(TUMBLE_CHECK_ON):
            raise FlightError(
                f"preflight: the firmware's tumble check is off ({TUMBLE_SWITCH_PARAM} = 0) "
                f"and the Crazyflie did not confirm setting it back to 1; power-cycle it (the "
                f"param is not stored unless someone stored it)", EXIT_FAILED)
        self._note(TumbleSwitch.RESTORED_AT_PREFLIGHT,
                   f"{TUMBLE_SWITCH_PARAM} was 0, from a flight that could not restore it or "
                   f"a stored 0; now 1", "warning")

    # -- the ticks -------------------------------------------------------------------------
    def update(self, on_wall: bool, m: Measured, usable: bool, t_s: float) -> None:
        """One tick at mission time ``t_s`` (s) whose reference stage is ``on_wall`` or not;
        ``usable``: the tick has a fresh state (not blind), so the link can carry a write."""
        if on_wall != self.wall:
            self.wall = on_wall
            if on_wall:
                self._enter(usable)
        if not self.owed:
            return
        if _clear(m):
            if self._clear_since_s is None:
                self._clear_since_s = t_s
        else:
            self._clear_since_s = None
        since = self._clear_since_s
        if (on_wall or not usable or since is None or t_s - since < RESTORE_CLEAR_S - 1e-9
                or self._attempts >= RESTORE_ATTEMPTS or t_s < self._next_try_s):
            return
        self._attempts += 1
        self._next_try_s = t_s + RESTORE_RETRY_S
        self._restore("left the wall", f"tried again in {RESTORE_RETRY_S:g} s" if
                      self._attempts < RESTORE_ATTEMPTS else "tried again at the end")

    def _enter(self, usable: bool) -> None:
        if not self.available:
            if not self._noted_missing:
                self._noted_missing = True
                self._note(TumbleSwitch.NOT_SWITCHED,
                           f"the firmware has no {TUMBLE_SWITCH_PARAM}: the perch relies on "
                           f"staying under its 60°")
            return
        if not usable:
            self._note(TumbleSwitch.NOT_OFF, "no fresh state, the link may be down: the "
                                             "firmware's check governs the wall phase", "warning")
            return
        self.owed = True  # whatever the echo says: the 0 may have arrived
        self._attempts, self._next_try_s, self._given_up = 0, -math.inf, False
        if self._write(TUMBLE_CHECK_OFF):
            self._note(TumbleSwitch.OFF, "the host's tumble rule governs")
        else:
            self._note(TumbleSwitch.NOT_OFF, "the Crazyflie did not confirm the switch: the "
                                             "perch goes on with the firmware's check on",
                       "warning")

    # -- the session's ways out ------------------------------------------------------------
    def restore_now(self, why: str, final: bool = False) -> None:
        """Restore now if one is owed (the stop tail; ``final``: the session's close, the last
        chance on this link), whatever the attitude: the motors are off or about to be.
        Without a link it says that the next preflight will, once."""
        if not self.owed or self._given_up:
            return
        if not self._link_ok():
            self._given_up = True
            self._note(TumbleSwitch.RESTORE_FAILED,
                       f"{why}: no link; the next connection's preflight restores it", "warning")
            return
        later = "the next connection's preflight restores it" if final else "tried again"
        if not self._restore(why, later) and final:
            self._given_up = True

    def _restore(self, why: str, later: str) -> bool:
        if self._write(TUMBLE_CHECK_ON):
            self.owed = False
            self._note(TumbleSwitch.RESTORED, why)
            return True
        self._note(TumbleSwitch.RESTORE_FAILED,
                   f"{why}: the Crazyflie did not confirm; {later}", "warning")
        return False

    def _link_ok(self) -> bool:
        """The link can carry a write now: connected, and the state telemetry fresh."""
        store = self._store()
        return (self._link.cf is not None and self._link.stats.get("connected", 1.0) != 0.0
                and store is not None
                and store.snapshot().age_of_ms("stateEstimate.x") <= FRESH_STATE_MS)

    # -- the write and the record ----------------------------------------------------------
    def _write(self, value: str) -> bool:
        """``TUMBLE_SWITCH_PARAM`` = ``value`` (RAM only: never a persistent store), True once
        the Crazyflie echoed it; a dead link's exception is a False."""
        with self._lock:
            if self._link.cf is None:
                return False
            try:
                return self._link.set_params_sync({TUMBLE_SWITCH_PARAM: value},
                                                  echo_timeout_s(self._lockstep()))
            except Exception as exc:  # a dead link raises anything from cflib's driver
                log.debug("tumble check write: %r", exc)
                return False

    def _note(self, what: TumbleSwitch, why: str, level: str = "info") -> None:
        if what in (TumbleSwitch.RESTORE_FAILED, TumbleSwitch.NOT_OFF):
            detail = f"{what}: {why}"
        else:
            detail = f"{what} ({why})" if why else str(what)
        self.history.append((self._mission_t_s(), what, detail))
        self._recording.event({"event": EVENT, "detail": detail, "phase": self._phase()})
        self._log_line(level, f"tumble check: {detail}")


def _clear(m: Measured) -> bool:
    """Whether this tick's accelerometer (else the estimate's tilt) says the firmware's tilt
    rule is clear: body-z specific force ≥ ``RESTORE_ACC_Z_MIN_G``."""
    tel: Any = m.telemetry
    if tel is None:
        return False
    acc = tel.acc_g
    if acc is not None:
        z = float(acc[2])
    else:
        z = math.cos(float(tel.rpy_rad[0])) * math.cos(float(tel.rpy_rad[1]))
    return z >= RESTORE_ACC_Z_MIN_G
