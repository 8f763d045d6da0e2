"""When a setpoint goes out: every tick (``periodic``) or the paper's event-triggered rule.

Event mode sends when any channel changed by more than ``threshold`` since the last *sent*
setpoint (degrees for the angles and the yaw rate, per cent of the thrust range for the
thrust), and at least every ``max_interval_s`` so the firmware's 0.5 s setpoint watchdog never
levels the vehicle out. Failsafe, hold and stop commands are always sent (``force``).
"""

from __future__ import annotations

from groundstation.flight.safety import Setpoint
from groundstation.mission.model import Transmission

THRUST_RANGE = 65535.0


class Transmitter:
    """The send-or-skip decision (module docstring) and its counters."""

    def __init__(self, config: Transmission) -> None:
        self.config = config
        self._event = config.mode == "event"
        """The config's mode, read once (a mission's records are frozen)."""
        self.last_sent: Setpoint | None = None
        self.last_sent_s = -1e9
        self.sent = 0
        self.skipped = 0

    def should_send(self, sp: Setpoint, t_s: float, force: bool = False) -> bool:
        """Whether ``sp`` goes out at mission time ``t_s`` (s); ``force``: it does."""
        if force or not self._event:
            return True
        cfg = self.config
        last = self.last_sent
        if last is None:
            return True
        if t_s - self.last_sent_s >= cfg.max_interval_s - 1e-9:
            return True
        th = cfg.threshold
        return (
            abs(sp.roll_deg - last.roll_deg) > th
            or abs(sp.pitch_deg - last.pitch_deg) > th
            or abs(sp.yawrate_dps - last.yawrate_dps) > th
            or abs(sp.thrust - last.thrust) * 100.0 / THRUST_RANGE > th
        )

    def mark_sent(self, sp: Setpoint, t_s: float) -> None:
        self.last_sent = sp
        self.last_sent_s = t_s
        self.sent += 1

    def mark_skipped(self) -> None:
        self.skipped += 1
