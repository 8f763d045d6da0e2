"""The supervisor state machine (supervisor.c, supervisor_state_machine.c), reduced to the
states a ground station can observe, with the firmware's bitfield (docs/fake-crazyflie.md,
the supervisor)."""

from __future__ import annotations

from enum import StrEnum


class SupervisorState(StrEnum):
    """The supervisor's states (supervisor_state_machine.c), as far as a host can tell them."""

    READY_TO_FLY = "ready_to_fly"
    FLYING = "flying"
    WARNING_LEVEL_OUT = "warning_level_out"
    """No setpoint for 0.5 s: levelling out before the 2 s shutdown."""
    LANDED = "landed"
    LOCKED = "locked"
    """Motors off until a reboot (e-stop, watchdog, tumble while flying)."""
    CRASHED = "crashed"
    """Tumbled on the ground; crash recovery brings it back once upright."""


READY_TO_FLY, FLYING = SupervisorState.READY_TO_FLY, SupervisorState.FLYING
WARNING_LEVEL_OUT, LANDED = SupervisorState.WARNING_LEVEL_OUT, SupervisorState.LANDED
LOCKED, CRASHED = SupervisorState.LOCKED, SupervisorState.CRASHED
"""The states as module constants: the 100 Hz loop compares against them, and an enum
member looked up on its class costs a descriptor call each time."""
NO_MOTORS = frozenset({LOCKED, CRASHED})
"""The states in which the motors must stay off (``Supervisor.motors_allowed``)."""

BIT_CAN_BE_ARMED = 0x0001
BIT_ARMED = 0x0002
BIT_AUTO_ARM = 0x0004
BIT_CAN_FLY = 0x0008
BIT_FLYING = 0x0010
BIT_TUMBLED = 0x0020
BIT_LOCKED = 0x0040
BIT_CRASHED = 0x0080
BIT_HL_ACTIVE = 0x0100
BIT_HL_FINISHED = 0x0200
BIT_HL_DISABLED = 0x0400

WDT_WARNING_MS = 500
WDT_SHUTDOWN_MS = 2000
IS_FLYING_HYSTERESIS_MS = 2000
LANDED_TIMEOUT_MS = 3000
TUMBLE_MS = 1000
UPSIDE_DOWN_MS = 100
ESTOP_WATCHDOG_MS = 1000
FLYING_THRESHOLD_CMD = 1000.0


_ARMED_STATES = frozenset({READY_TO_FLY, FLYING, WARNING_LEVEL_OUT, LANDED})
"""The states in which the firmware reports itself armed and able to fly."""


class Supervisor:
    """Tracks flying, the setpoint watchdog, tumble, e-stop; decides when motors must stop."""

    def __init__(self) -> None:
        self.state: SupervisorState = READY_TO_FLY
        self.last_flying_ms = -(10**9)
        self.landed_since_ms = 0
        self.tilted_since_ms: int | None = None
        """Start of the current run of samples under 0.5 g: the firmware's one tumble timer,
        shared by its tilt and upside-down rules, which runs whether the check is on or not."""
        self.tumble_condition = False
        """The tumble rules' verdict before the switch (the firmware's ``isTumbledCheck``)."""
        self.tumbled = False
        """The verdict the supervisor acts on and reports (``supervisor.info`` bit 5,
        ``sys.isTumbled``, crash recovery): :attr:`tumble_condition` masked by the switch."""
        self.estop_requested = False
        self.estop_watchdog_deadline_ms: int | None = None
        self.tumble_check_enabled = True
        """``supervisor.tmblChckEn``: False masks the tumble rules (supervisor.c: the condition
        bit is not set; e-stop and watchdogs unaffected)."""
        self.lock_reason = ""

    # -- requests from the link ----------------------------------------------------------
    def emergency_stop(self, reason: str = "emergency stop") -> None:
        self.estop_requested = True
        self._lock(reason)

    def feed_estop_watchdog(self, now_ms: int) -> None:
        self.estop_watchdog_deadline_ms = now_ms + ESTOP_WATCHDOG_MS

    def crash_recovery(self) -> bool:
        if self.state == CRASHED and not self.tumbled:
            self.state = READY_TO_FLY
            return True
        return False

    def _lock(self, reason: str) -> None:
        if self.state != LOCKED:
            self.state = LOCKED
            self.lock_reason = reason

    # -- periodic update -----------------------------------------------------------------
    @property
    def motors_allowed(self) -> bool:
        return self.state not in NO_MOTORS

    @property
    def level_out(self) -> bool:
        return self.state == WARNING_LEVEL_OUT

    def update(
        self,
        now_ms: int,
        setpoint_age_ms: int,
        max_motor_cmd: float,
        acc_z_g: float,
        acc_norm_g: float,
    ) -> None:
        if self.estop_watchdog_deadline_ms is not None and now_ms > self.estop_watchdog_deadline_ms:
            self.estop_watchdog_deadline_ms = None
            self.emergency_stop("emergency-stop watchdog expired")
        if max_motor_cmd > FLYING_THRESHOLD_CMD:
            self.last_flying_ms = now_ms
        is_flying = now_ms - self.last_flying_ms < IS_FLYING_HYSTERESIS_MS
        self._update_tumble(now_ms, acc_z_g, acc_norm_g)
        if self.state == LOCKED:
            return
        if self.state == CRASHED:
            return
        if self.tumbled:
            self.state = CRASHED
            return
        if self.state in (READY_TO_FLY, LANDED):
            if is_flying:
                self.state = FLYING
            elif (self.state == LANDED
                  and now_ms - self.landed_since_ms > LANDED_TIMEOUT_MS):
                self.state = READY_TO_FLY
            return
        # FLYING or WARNING_LEVEL_OUT
        if not is_flying:
            self.state = LANDED
            self.landed_since_ms = now_ms
            return
        if setpoint_age_ms > WDT_SHUTDOWN_MS:
            self._lock("setpoint watchdog: no setpoint for 2 s")
        elif setpoint_age_ms > WDT_WARNING_MS:
            self.state = WARNING_LEVEL_OUT
        else:
            self.state = FLYING

    def _update_tumble(self, now_ms: int, acc_z_g: float, acc_norm_g: float) -> None:
        """The firmware's ``isTumbledCheck``: one timer from the first sample under 0.5 g
        (restarted by free fall and by any sample at or over 0.5 g); tumbled once it has run
        over ``TUMBLE_MS``, or over ``UPSIDE_DOWN_MS`` with this sample under −0.2 g."""
        if acc_norm_g < 0.1:  # free fall is a valid flight mode: the timer restarts
            self.tilted_since_ms = None
        if acc_z_g < 0.5:
            if self.tilted_since_ms is None:
                self.tilted_since_ms = now_ms
            held = now_ms - self.tilted_since_ms
            self.tumble_condition = held > TUMBLE_MS or (acc_z_g < -0.2 and held > UPSIDE_DOWN_MS)
        else:
            self.tilted_since_ms = None
            self.tumble_condition = False
        self.tumbled = self.tumble_condition and self.tumble_check_enabled

    def bitfield(self, hl_active: bool, hl_finished: bool, hl_disabled: bool) -> int:
        bits = BIT_AUTO_ARM
        s = self.state
        if s in _ARMED_STATES:
            bits |= BIT_ARMED | BIT_CAN_FLY
        if s in (FLYING, WARNING_LEVEL_OUT):
            bits |= BIT_FLYING
        if self.tumbled:
            bits |= BIT_TUMBLED
        if s == LOCKED:
            bits |= BIT_LOCKED
        if s == CRASHED:
            bits |= BIT_CRASHED
        if hl_active:
            bits |= BIT_HL_ACTIVE
        if hl_finished:
            bits |= BIT_HL_FINISHED
        if hl_disabled:
            bits |= BIT_HL_DISABLED
        return bits
