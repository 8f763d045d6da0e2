"""The rate-mode perch stages on the wall: the pitch-up about the bumper and the hold.

``contact-pitch`` and ``contact-hold`` (:attr:`controllers.stages.Stage.rate_mode`) fly the
firmware's RATE mode: in angle mode the wall's moment eats the int16-saturated attitude loop
and the pitch stalls at ≈ 0.18 rad (docs/perch-physics.md, why not in angle mode). Each tick:

- pitch: :class:`~controllers.perch.pivot.PivotLaw` gives the thrust and the pitch-rate
  reference that the firmware's rate PID tracks;
- roll: the rate that unwinds what free flight left in the firmware's roll-rate integral, plus
  the roll hold toward level (:mod:`controllers.perch.wall_attitude`);
- yaw: the rate that moves the firmware's yaw setpoint onto the measured yaw.

The height estimate is never used here: the down ranger looks at the wall.
"""

from __future__ import annotations

import math

from controllers.base import FLAG_CONTACT_FREEZE, FLAG_NONFINITE, FLAG_RATE_MODE, OutputStage
from controllers.config import PerchConfig
from controllers.perch.pivot import PivotLaw
from controllers.perch.rate_loop import HostRateLoop
from controllers.perch.wall_attitude import WallYaw, roll_hold
from controllers.stages import Stage
from controllers.types import Command, Reference, VehicleModel, VehicleState

_isfinite = math.isfinite
_CONTACT_HOLD = Stage.CONTACT_HOLD
_RATE_FLAGS = frozenset((FLAG_RATE_MODE, FLAG_CONTACT_FREEZE))
"""The flags of every rate-mode command."""
_RATE_FLAGS_NONFINITE = _RATE_FLAGS | {FLAG_NONFINITE}
"""... and of one from an unusable state."""


class ContactLaw:
    """The rate-mode command on the wall; keeps the host's copies of the firmware's loops."""

    __slots__ = ("active", "model", "pivot", "rate_loop", "stage", "wall_yaw")

    def __init__(self, model: VehicleModel, stage: OutputStage, wall_yaw: WallYaw,
                 config: PerchConfig) -> None:
        self.model = model
        self.stage = stage
        self.wall_yaw = wall_yaw
        self.rate_loop = HostRateLoop()
        self.pivot = PivotLaw(model, config)
        self.reset()

    def reset(self) -> None:
        self.active = False
        """The last tick was a rate-mode one: the loop copies are current."""
        self.rate_loop.reset()

    def leave(self) -> None:
        """An angle-mode tick: the firmware's attitude loop makes the torque again."""
        self.active = False

    @property
    def pitch_rate_ref_radps(self) -> float:
        """The pitch-rate reference sent last, rad/s."""
        return self.pivot.q_ref

    @property
    def pivot_couple_nm(self) -> float:
        """The pitch couple asked of the firmware's rate PID last (its tracking and the
        couple fed forward), N m; 0 in angle mode."""
        if not self.active:
            return 0.0
        return self.pivot.pitch_loop.output * self.pivot.pivot.couple_per_unit

    def _enter(self, state: VehicleState, yaw: float, theta_d: float,
               q_radps: float, weight_n: float) -> None:
        """Start the copies where the firmware's loops are (the yaw setpoint's copy is already
        current if an angle-mode stage on the wall came first) and plan the pitch for this
        weight from the rate the vehicle has."""
        self.active = True
        if not self.wall_yaw.following:
            self.wall_yaw.sync(state.rate_loop, yaw)
        self.rate_loop.sync(state.rate_loop)
        self.pivot.plan(weight_n, theta_d, q_radps, state.rate_loop)

    def command(self, state: VehicleState, reference: Reference, dt_s: float,
                weight_n: float) -> tuple[Command, float]:
        """The rate-mode command and the θ_d it aimed at (rad), carrying ``weight_n``.

        An unusable state (non-finite attitude or dt) asks no pitch rate and keeps the last
        thrust: levelling on the wall drops the vehicle. The output stage is left where the
        vehicle is, so that the angle-mode stages that follow start from there.
        """
        stage = self.stage
        roll, pitch, yaw = state.rpy_rad.tolist()
        q_radps = state.rates_radps.tolist()[1]
        if not _isfinite(q_radps):
            q_radps = 0.0
        theta_d = reference.theta_d_rad if _isfinite(reference.theta_d_rad) else pitch
        if not self.active:
            self._enter(state, yaw, theta_d, q_radps, weight_n)
        yaw_rate = self.wall_yaw.follow(yaw, dt_s)
        roll_rate_dps = self.rate_loop.roll_unwind(dt_s) + roll_hold(roll)
        ok = (_isfinite(pitch) and _isfinite(roll) and _isfinite(theta_d) and _isfinite(dt_s)
              and dt_s >= 0.0)
        if not ok:
            flags = _RATE_FLAGS_NONFINITE
            q_cmd = 0.0
            thrust = int(stage.last_thrust)
        else:
            flags = _RATE_FLAGS
            hold = reference.stage is _CONTACT_HOLD
            if hold:
                self.pivot.track_tilt(state.acc_z_g, roll, pitch, q_radps, dt_s)
            thrust, q_cmd = self.pivot.command(pitch + self.pivot.tilt_offset_rad, q_radps,
                                               theta_d, dt_s, hold)
        stage.last_phi = roll if _isfinite(roll) else 0.0
        stage.last_theta = pitch if _isfinite(pitch) else 0.0
        stage.last_thrust = thrust
        stage.last_u1 = self.model.u1_from_cmd(thrust)
        stage.rate_limited = False
        stage.thrust_saturated = False
        cmd = Command(roll_rate_dps, q_cmd, -math.degrees(yaw_rate), int(thrust), flags,
                      rate_mode=True)
        return cmd, theta_d
