"""What the flight sends while it does not know the state: the blind policy.

While the link-loss or the NaN failsafe is latched the state is stale or meaningless, so the
controllers are not run (they would only learn from it). In rate mode (on the wall) the
attitude is held still and the thrust kept: pressed on the wall, that is the perch. In angle
mode the mission's policy for the cause decides: ``hold`` (and anything in the perch phase)
keeps the last setpoint; otherwise (``land``) the vehicle goes level with a thrust that starts
just under hover and falls slowly, so that it sinks to the floor instead of dropping
(docs/perch-physics.md, the vehicle dynamics).
"""

from __future__ import annotations

from collections.abc import Mapping

from controllers import Command, VehicleModel
from groundstation.flight.safety import Failsafe, Setpoint
from groundstation.mission.model import FailurePolicy
from groundstation.mission.phases import MissionPhase

BLIND_CAUSES = ("link_loss", "nan")
"""The failsafes whose cause leaves the flight without a usable state."""
BLIND_LAND_START_FRACTION = 0.9
"""A blind landing starts at this fraction of the hover thrust (or of the last thrust, if
lower): the vehicle starts sinking at once, gently."""
BLIND_LAND_DECAY_PER_S = 0.1
"""… and the fraction falls by this much per second (from 0.9: zero after 9 s), so the
vehicle sinks ever faster until it is on the floor, where no thrust is wanted."""


class BlindPolicy:
    """The commands of the module docstring; :meth:`clear` once the state is back."""

    def __init__(self, model: VehicleModel) -> None:
        self.model = model
        self.since_s: float | None = None
        """Mission time the state was lost (None: it is known)."""

    @staticmethod
    def is_blind(active: Mapping[str, Failsafe]) -> bool:
        """Whether a latched failsafe leaves the flight without a state."""
        return bool(active) and any(cause in active for cause in BLIND_CAUSES)

    def clear(self) -> None:
        self.since_s = None

    def command(self, phase: str, t_s: float, last: Setpoint, rate_mode: bool,
                active: Mapping[str, Failsafe]) -> Command:
        """This tick's command without a state (``last``: the last setpoint out)."""
        if self.since_s is None:
            self.since_s = t_s
        if rate_mode:  # rates: hold the attitude still, keep pressing
            return Command(0.0, 0.0, 0.0, last.thrust, rate_mode=True)
        policy = next((fs.policy for fs in active.values() if fs.cause in BLIND_CAUSES),
                      FailurePolicy.HOLD)
        if policy == FailurePolicy.HOLD or phase == MissionPhase.PERCH:
            return Command(last.roll_deg, last.pitch_deg, 0.0, last.thrust)
        hover = self.model.thrust_cmd(self.model.hover_thrust_n)
        fraction = BLIND_LAND_START_FRACTION - BLIND_LAND_DECAY_PER_S * (t_s - self.since_s)
        thrust = max(0.0, min(last.thrust, hover) * fraction)
        return Command(0.0, 0.0, 0.0, int(thrust))
